"""Reads a 3D viewport's camera view: where the eye camera's frame is drawn in the region."""

from bpy_extras.view3d_utils import location_3d_to_region_2d

from ..viewport import frame_rectangle


def main_region(area):
    """The WINDOW region of a 3D viewport area (where the scene is drawn)."""
    for region in area.regions:
        if region.type == "WINDOW":
            return region
    return None


def looks_through(space, scene, camera):
    """True when ``space`` shows the view through ``camera``."""
    region_3d = space.region_3d
    if region_3d is None or region_3d.view_perspective != "CAMERA":
        return False
    shown = space.camera if space.use_local_camera and space.camera is not None else scene.camera
    return shown == camera


def camera_frame_in_region(region, region_3d, camera, scene):
    """(left, bottom, right, top) of ``camera``'s frame in ``region`` pixels, or None if off-screen."""
    corners = [camera.matrix_world @ corner for corner in camera.data.view_frame(scene=scene)]
    points = [location_3d_to_region_2d(region, region_3d, corner) for corner in corners]
    if any(p is None for p in points):
        return None
    return frame_rectangle([(p.x, p.y) for p in points])
