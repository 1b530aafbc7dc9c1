"""Overlay in the eye-camera view: desired features (red, as the paper's Figure 5), current ones
(green), a line from each current to its desired position, a sphere's desired circle; lines and
a cylinder's outlines as segments, a circle's ellipse as its outline, a point kept on a line as
the line and the point.

A ``gpu`` POST_PIXEL draw handler of the 3D viewport; it draws only when the viewport looks
through a rig's eye camera and the rig's overlay is on, and never raises.
"""

import bpy
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from ..addon.rig.kinematics import camera_frame
from ..addon.rig.targets import SphereCache, intrinsics_of, read_tasks
from ..addon.rig.view import camera_frame_in_region, looks_through
from ..addon.viewport import circle_points, region_from_fraction

DESIRED = (1.0, 0.1, 0.1, 1.0)
CURRENT = (0.1, 1.0, 0.2, 1.0)
LINK = (1.0, 1.0, 1.0, 0.8)

_handle = None
_spheres = SphereCache()


def overlay_geometry(settings, camera, scene, rectangle, depsgraph):
    """Per target: (desired px (k, 2), current px (k, 2), desired circle radius px, shape) for drawing
    (``TargetReading.shape``)."""
    rotation, origin = camera_frame(np.array(camera.matrix_world))
    reading = read_tasks(settings, rotation, origin, intrinsics_of(camera, scene), depsgraph, _spheres)
    width = rectangle[2] - rectangle[0]
    return [(region_from_fraction(t.desired, rectangle), region_from_fraction(t.current, rectangle),
             t.desired_radius * width, t.shape) for t in reading.targets]


def _draw(shader, kind, points, color, size):
    if len(points) == 0:
        return
    if kind == "POINTS":
        gpu.state.point_size_set(size)
    else:
        gpu.state.line_width_set(size)
    batch = batch_for_shader(shader, kind, {"pos": [tuple(map(float, p)) for p in points]})
    shader.uniform_float("color", color)
    batch.draw(shader)


def draw_overlay():
    """The draw callback: never raises."""
    try:
        context = bpy.context
        space, region, scene = context.space_data, context.region, context.scene
        if space is None or space.type != "VIEW_3D" or region is None:
            return
        for armature in [o for o in scene.objects if o.type == "ARMATURE"]:
            settings = getattr(armature, "eye_servo", None)
            if settings is None or not settings.show_overlay or settings.camera is None:
                continue
            # each eye's view, with two eyes: the one the viewport looks through
            camera = next((c for c in (settings.camera, settings.right_camera)
                           if c is not None and looks_through(space, scene, c)), None)
            if camera is None:
                continue
            rectangle = camera_frame_in_region(region, space.region_3d, camera, scene)
            if rectangle is None:
                continue
            try:
                geometry = overlay_geometry(settings, camera, scene, rectangle, context.evaluated_depsgraph_get())
            except Exception:
                continue
            shader = gpu.shader.from_builtin("UNIFORM_COLOR")
            gpu.state.blend_set("ALPHA")
            for desired, current, radius, shape in geometry:
                if shape == "LINES":                         # segments: pairs of points
                    _draw(shader, "LINES", desired, DESIRED, 2.0)
                    _draw(shader, "LINES", current, CURRENT, 2.0)
                    continue
                if shape == "LOOP":                          # outlines
                    _draw(shader, "LINE_LOOP", desired, DESIRED, 2.0)
                    _draw(shader, "LINE_LOOP", current, CURRENT, 2.0)
                    continue
                if shape == "POINT_ON_LINE":                 # the desired line, the point on its way to it
                    _draw(shader, "LINES", desired, DESIRED, 2.0)
                    _draw(shader, "POINTS", current, CURRENT, 8.0)
                    continue
                links = [p for pair in zip(current, desired) for p in pair]
                _draw(shader, "LINES", links, LINK, 1.5)
                if radius > 0.0:
                    _draw(shader, "LINE_STRIP", circle_points(desired[0], radius), DESIRED, 2.0)
                _draw(shader, "POINTS", desired, DESIRED, 10.0)
                _draw(shader, "POINTS", current, CURRENT, 8.0)
            gpu.state.blend_set("NONE")
            gpu.state.point_size_set(1.0)
            gpu.state.line_width_set(1.0)
    except Exception:
        return


def register():
    global _handle
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(draw_overlay, (), "WINDOW", "POST_PIXEL")


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
