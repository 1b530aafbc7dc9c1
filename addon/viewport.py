"""Where the camera frame is drawn in a viewport, and mouse <-> camera-view fractions (numpy only).

In a 3D viewport looking through a camera, the camera's frame is a rectangle in region
pixels that moves and scales with the view's zoom and pan (and depends on the region's and
the render's aspect). Given that rectangle (the region positions of the frame's corners,
as ``view3d_utils.location_3d_to_region_2d`` gives them for the camera's ``view_frame``),
a mouse position maps to the camera-view fractions of ``world_to_camera_view``: (0, 0) the
frame's bottom-left corner, (1, 1) its top-right, whatever the zoom, pan or aspect.
"""

import numpy as np


def frame_rectangle(corners):
    """(left, bottom, right, top) in region pixels of the frame's four corners (4, 2)."""
    corners = np.asarray(corners, dtype=float).reshape(-1, 2)
    return corners[:, 0].min(), corners[:, 1].min(), corners[:, 0].max(), corners[:, 1].max()


def fraction_from_region(point, rectangle):
    """Camera-view fractions of a region point (pixels, origin bottom-left as Blender's mouse_region)."""
    left, bottom, right, top = rectangle
    x, y = point
    return np.array([(x - left) / (right - left), (y - bottom) / (top - bottom)])


def region_from_fraction(fraction, rectangle):
    """Region pixels of camera-view fractions (the inverse of ``fraction_from_region``)."""
    left, bottom, right, top = rectangle
    fraction = np.asarray(fraction, dtype=float)
    return np.stack([left + fraction[..., 0] * (right - left), bottom + fraction[..., 1] * (top - bottom)], axis=-1)


def circle_points(centre, radius, count=48):
    """A closed polyline (count + 1, 2) of a circle in pixels."""
    angles = np.linspace(0.0, 2.0 * np.pi, count + 1)
    return np.column_stack([centre[0] + radius * np.cos(angles), centre[1] + radius * np.sin(angles)])
