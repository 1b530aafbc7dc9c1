"""Camera conventions and image coordinates (the frame in which eq. 3 and 14 hold).

The one convention of the whole core, the one of ViSP's ``vpFeature*`` classes:

* camera frame: x to the right, y down, z forward along the optical axis;
* normalized image coordinates of a point (X, Y, Z) of that frame: x = X/Z, y = Y/Z;
* camera twist v = (vx, vy, vz, wx, wy, wz): linear velocity of the camera origin and
  angular velocity of the camera, both expressed in the camera frame;
* a feature s of a static primitive seen by a moving camera changes as ds/dt = L v (eq. 3).

A Blender camera looks down its local -Z with +Y up, so a vector in Blender's camera
frame becomes one in ours with ``BLENDER_TO_CAMERA`` (x kept, y and z negated).

:class:`Intrinsics` converts between normalized coordinates, pixel coordinates
(origin at the top-left corner of the image, u right, v down, in pixels) and Blender's
camera-view fractions, the output of ``bpy_extras.object_utils.world_to_camera_view``:
(0, 0) bottom-left, (1, 1) top-right, (0.5, 0.5) the centre of an unshifted camera.
It follows Blender's own view-plane computation (sensor fit, pixel aspect, lens shift).
"""

from dataclasses import dataclass

import numpy as np

from .errors import ServoError, finite_array

#: Rotation taking Blender camera-frame vectors (x right, y up, -z forward) to ours.
BLENDER_TO_CAMERA = np.diag([1.0, -1.0, -1.0])

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")


@dataclass(frozen=True)
class Intrinsics:
    """A perspective camera as Blender describes it (lengths in mm, sizes in pixels)."""

    focal_length: float = 50.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    resolution_x: float = 1920.0
    resolution_y: float = 1080.0
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    shift_x: float = 0.0
    shift_y: float = 0.0

    def __post_init__(self):
        for name in ("focal_length", "sensor_width", "sensor_height", "resolution_x",
                     "resolution_y", "pixel_aspect_x", "pixel_aspect_y"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0.0:
                raise ServoError(f"camera {name.replace('_', ' ')} must be a positive number, got {value}")
        for name in ("shift_x", "shift_y"):
            if not np.isfinite(float(getattr(self, name))):
                raise ServoError(f"camera {name.replace('_', ' ')} must be a finite number")
        if self.sensor_fit not in SENSOR_FITS:
            raise ServoError(f"sensor fit must be one of {SENSOR_FITS}, got {self.sensor_fit!r}")

    # -- the view plane at unit distance, as Blender's BKE_camera_params_compute_viewplane
    def view_plane(self):
        """(xmin, xmax, ymin, ymax) of the image at depth 1 in Blender's camera frame (y up)."""
        width = self.resolution_x
        height = self.resolution_y
        fit = self.sensor_fit
        if fit == "AUTO":
            fit = "HORIZONTAL" if self.pixel_aspect_x * width >= self.pixel_aspect_y * height else "VERTICAL"
        y_correction = self.pixel_aspect_y / self.pixel_aspect_x
        view_factor = width if fit == "HORIZONTAL" else y_correction * height
        # AUTO uses the sensor width whichever way the image fits, as Blender does.
        sensor = self.sensor_height if self.sensor_fit == "VERTICAL" else self.sensor_width
        pixel_size = sensor / self.focal_length / view_factor
        dx = self.shift_x * view_factor
        dy = self.shift_y * view_factor
        return (
            (-0.5 * width + dx) * pixel_size,
            (0.5 * width + dx) * pixel_size,
            (-0.5 * y_correction * height + dy) * pixel_size,
            (0.5 * y_correction * height + dy) * pixel_size,
        )

    @property
    def view_width(self):
        """Width of the image in normalized units (at depth 1)."""
        xmin, xmax, _, _ = self.view_plane()
        return xmax - xmin

    # -- conversions; every function takes (..., 2) arrays and returns the same shape
    def view_fraction_from_normalized(self, xy):
        """Camera-view fractions (as ``world_to_camera_view``) of normalized coordinates."""
        xy = finite_array(xy, "normalized coordinates")
        xmin, xmax, ymin, ymax = self.view_plane()
        out = np.empty_like(xy)
        out[..., 0] = (xy[..., 0] - xmin) / (xmax - xmin)
        out[..., 1] = (-xy[..., 1] - ymin) / (ymax - ymin)
        return out

    def normalized_from_view_fraction(self, fraction):
        """Normalized coordinates of camera-view fractions."""
        fraction = finite_array(fraction, "camera-view fractions")
        xmin, xmax, ymin, ymax = self.view_plane()
        out = np.empty_like(fraction)
        out[..., 0] = xmin + fraction[..., 0] * (xmax - xmin)
        out[..., 1] = -(ymin + fraction[..., 1] * (ymax - ymin))
        return out

    def pixel_from_view_fraction(self, fraction):
        """Pixel coordinates (top-left origin, v down) of camera-view fractions."""
        fraction = finite_array(fraction, "camera-view fractions")
        out = np.empty_like(fraction)
        out[..., 0] = fraction[..., 0] * self.resolution_x
        out[..., 1] = (1.0 - fraction[..., 1]) * self.resolution_y
        return out

    def view_fraction_from_pixel(self, uv):
        """Camera-view fractions of pixel coordinates."""
        uv = finite_array(uv, "pixel coordinates")
        out = np.empty_like(uv)
        out[..., 0] = uv[..., 0] / self.resolution_x
        out[..., 1] = 1.0 - uv[..., 1] / self.resolution_y
        return out

    def pixel_from_normalized(self, xy):
        """Pixel coordinates of normalized coordinates."""
        return self.pixel_from_view_fraction(self.view_fraction_from_normalized(xy))

    def normalized_from_pixel(self, uv):
        """Normalized coordinates of pixel coordinates."""
        return self.normalized_from_view_fraction(self.view_fraction_from_pixel(uv))

    def normalized_length_from_width_fraction(self, fraction_of_width):
        """A length given as a fraction of the image width, in normalized units."""
        return float(fraction_of_width) * self.view_width


def project(points):
    """Normalized coordinates (..., 2) of camera-frame points (..., 3) in front of the camera."""
    points = np.asarray(points, dtype=float)
    depth = points[..., 2]
    if np.any(depth <= 1e-9):
        raise ServoError("a target is behind the eye or at the eye's own position (depth <= 0)")
    return points[..., :2] / depth[..., None]
