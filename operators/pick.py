"""Pick in the eye-camera view: where the active target must be seen, or which object it follows.

``eye_servo.pick_desired`` looks through the rig's eye camera (restoring the previous view
on exit); a left click sets the active target's desired position at the clicked point of the
camera frame as drawn (any zoom, pan or aspect); a polygon takes its four corners one click
each; for a sphere the mouse wheel sets the desired apparent size. A line (a LINE target, or a point
On a Line) takes two clicks: the first sets one end, the line then follows the mouse to the second,
and holding the second click down drags it until released; a cylinder takes two such lines (its
outlines). A circle's ellipse: press at its centre and drag out its long semi-axis (length and
angle), the wheel sets the short one. Right click or Esc restores the old values. ``eye_servo.pick_object`` makes the clicked object the active
target's object.
"""

import math

import bpy
from bpy_extras import view3d_utils

from ..addon.rig.view import camera_frame_in_region, main_region
from ..addon.viewport import fraction_from_region
from .common import active_armature

SIZE_STEP = 1.1


def _active_target(context):
    armature = active_armature(context)
    if armature is None:
        return None, None
    settings = armature.eye_servo
    if not 0 <= settings.active_target < len(settings.targets):
        return armature, None
    return armature, settings.targets[settings.active_target]


def _view_area(context):
    """The 3D viewport to pick in: the context's, else the window's largest."""
    if context.area is not None and context.area.type == "VIEW_3D":
        return context.area
    areas = [a for a in context.window.screen.areas if a.type == "VIEW_3D"] if context.window else []
    return max(areas, key=lambda a: a.width * a.height) if areas else None


class _ViewThroughEye:
    """Switches a viewport to look through the eye camera and back."""

    def __init__(self, area, camera):
        self.space = area.spaces.active
        self.region_3d = self.space.region_3d
        overlay = self.space.overlay
        self.saved = (self.space.use_local_camera, self.space.camera, self.region_3d.view_perspective, overlay.show_bones)
        self.space.use_local_camera = True
        self.space.camera = camera
        self.region_3d.view_perspective = "CAMERA"
        overlay.show_bones = False        # the eye's own bones would sit in the middle of its view

    def restore(self):
        use_local, camera, perspective, show_bones = self.saved
        self.space.use_local_camera = use_local
        self.space.camera = camera
        self.region_3d.view_perspective = perspective
        self.space.overlay.show_bones = show_bones


def _set_line_point(target, index, fraction):
    """Point ``index`` (0-3 of a cylinder's two outlines, 0-1 of a line) of the target's desired line(s)."""
    if target.kind == "CYLINDER":
        values = list(target.desired_lines)
        values[2 * index:2 * index + 2] = fraction
        target.desired_lines = values
    else:
        values = list(target.desired_line)
        values[2 * index:2 * index + 2] = fraction
        target.desired_line = values


def _line_points(target):
    return list(target.desired_lines if target.kind == "CYLINDER" else target.desired_line)


class EYE_SERVO_OT_pick_desired(bpy.types.Operator):
    """Click in the eye-camera view where the active target must be seen (a polygon: its four corners; a sphere: wheel sets its size; a line: two clicks; an ellipse: press at its centre and drag)"""

    bl_idname = "eye_servo.pick_desired"
    bl_label = "Pick Desired Position"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        armature, target = _active_target(context)
        if armature is None:
            cls.poll_message_set("Select the armature first")
            return False
        if armature.eye_servo.camera is None:
            cls.poll_message_set("The armature has no eye camera: Set Up Eye first")
            return False
        if target is None:
            cls.poll_message_set("Add a target first")
            return False
        if _view_area(context) is None:
            cls.poll_message_set("Needs a 3D viewport")
            return False
        return True

    def _mode(self):
        """What a click sets: CORNERS, LINES (``self.lines`` of them), ELLIPSE or POINT."""
        target = self.target
        if target.kind == "POLYGON":
            return "CORNERS"
        if target.kind in ("LINE", "CYLINDER") or (target.kind in ("POINT", "SPHERE_CENTRE") and target.relation == "ON_LINE"):
            return "LINES"
        return "ELLIPSE" if target.kind == "CIRCLE" else "POINT"

    def _help(self):
        kind = self.target.kind
        mode = self._mode()
        if mode == "LINES":
            which = f" of outline {self.corner // 2 + 1} of 2" if kind == "CYLINDER" else ""
            what = f"Click the {'first' if self.corner % 2 == 0 else 'second'} point of the line{which} (hold and drag to adjust)"
        elif mode == "ELLIPSE":
            what = "Press at the ellipse's centre and drag out its long semi-axis; wheel: its short semi-axis"
        elif kind == "POLYGON":
            what = f"Click corner {self.corner + 1} of 4"
        elif kind == "SPHERE":
            what = "Click where the sphere's centre must be seen; wheel: apparent size"
        else:
            what = "Click where the target must be seen"
        return f"{what} in the eye camera's frame   Right click / Esc: cancel"

    def invoke(self, context, event):
        self.armature, self.target = _active_target(context)
        self.area = _view_area(context)
        self.region = main_region(self.area)
        self.saved = (tuple(self.target.desired), tuple(self.target.desired_corners), self.target.desired_radius,
                      tuple(self.target.desired_line), tuple(self.target.desired_lines), tuple(self.target.desired_ellipse))
        self.corner = 0                 # the corner, or the line's point (two a line), picked next
        self.dragging = False           # a line's second point or an ellipse's axis follows the mouse
        self.view = _ViewThroughEye(self.area, self.armature.eye_servo.camera)
        self.area.header_text_set(self._help())
        context.workspace.status_text_set(self._help())
        context.window_manager.modal_handler_add(self)
        self.area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _end(self, context):
        self.view.restore()
        self.area.header_text_set(None)
        context.workspace.status_text_set(None)
        self.area.tag_redraw()

    def _cancel(self, context):
        desired, corners, radius, line, lines, ellipse = self.saved
        self.target.desired = desired
        self.target.desired_corners = corners
        self.target.desired_radius = radius
        self.target.desired_line = line
        self.target.desired_lines = lines
        self.target.desired_ellipse = ellipse
        self._end(context)
        return {"CANCELLED"}

    def clicked_fraction(self, context, event):
        """Camera-view fractions of the mouse, or None outside the viewport or the frame's region."""
        region = self.region
        x, y = event.mouse_x - region.x, event.mouse_y - region.y
        if not (0 <= x < region.width and 0 <= y < region.height):
            return None
        rectangle = camera_frame_in_region(region, self.view.region_3d, self.armature.eye_servo.camera, context.scene)
        return None if rectangle is None else fraction_from_region((x, y), rectangle)

    def modal(self, context, event):
        try:
            return self._modal(context, event)
        except Exception as exc:        # never leave the view switched on an error
            self._cancel(context)
            self.report({"ERROR"}, f"Picking stopped: {exc}")
            return {"CANCELLED"}

    def _modal(self, context, event):
        if event.type in {"RIGHTMOUSE", "ESC"} and event.value == "PRESS":
            return self._cancel(context)
        if event.type in {"WHEELUPMOUSE", "WHEELDOWNMOUSE"} and self.target.kind in ("SPHERE", "CIRCLE"):
            factor = SIZE_STEP if event.type == "WHEELUPMOUSE" else 1.0 / SIZE_STEP
            if self.target.kind == "SPHERE":
                self.target.desired_radius = min(0.5, max(0.001, self.target.desired_radius * factor))
            else:
                major, minor, angle = self.target.desired_ellipse
                self.target.desired_ellipse = (major, min(major, max(0.001, minor * factor)), angle)
            self.area.tag_redraw()
            return {"RUNNING_MODAL"}
        mode = self._mode()
        if mode in ("LINES", "ELLIPSE"):
            return self._shape_event(context, event, mode)
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            fraction = self.clicked_fraction(context, event)
            if fraction is None:
                self.report({"WARNING"}, "Click inside the 3D viewport, in the eye camera's view")
                return {"RUNNING_MODAL"}
            if self.target.kind == "POLYGON":
                corners = list(self.target.desired_corners)
                corners[2 * self.corner:2 * self.corner + 2] = [float(fraction[0]), float(fraction[1])]
                self.target.desired_corners = corners
                self.corner += 1
                if self.corner < 4:
                    self.area.header_text_set(self._help())
                    context.workspace.status_text_set(self._help())
                    self.area.tag_redraw()
                    return {"RUNNING_MODAL"}
            else:
                self.target.desired = (float(fraction[0]), float(fraction[1]))
            self._end(context)
            return {"FINISHED"}
        if event.type == "MOUSEMOVE":
            self.area.tag_redraw()
        return {"PASS_THROUGH"} if event.type in {"MIDDLEMOUSE", "TRACKPADPAN", "TRACKPADZOOM"} else {"RUNNING_MODAL"}



    def _shape_event(self, context, event, mode):
        """Picking a line (two clicks, the second dragged until released) or an ellipse (press at the
        centre, drag out the long semi-axis)."""
        target = self.target
        fraction = None
        if event.type in {"LEFTMOUSE", "MOUSEMOVE"}:
            fraction = self.clicked_fraction(context, event)
        if event.type == "MOUSEMOVE":
            if fraction is not None and (self.dragging or (mode == "LINES" and self.corner % 2 == 1)):
                point = (float(fraction[0]), float(fraction[1]))
                if mode == "LINES":
                    _set_line_point(target, self.corner, point)
                else:
                    self._drag_ellipse(context, point)
                self.area.tag_redraw()
            return {"RUNNING_MODAL"}
        if event.type != "LEFTMOUSE":
            return {"PASS_THROUGH"} if event.type in {"MIDDLEMOUSE", "TRACKPADPAN", "TRACKPADZOOM"} else {"RUNNING_MODAL"}
        if fraction is None:
            if event.value == "PRESS":
                self.report({"WARNING"}, "Click inside the 3D viewport, in the eye camera's view")
            return {"RUNNING_MODAL"}
        point = (float(fraction[0]), float(fraction[1]))
        if mode == "ELLIPSE":
            if event.value == "PRESS":
                target.desired = point
                self.dragging = True
            elif event.value == "RELEASE" and self.dragging:
                self._drag_ellipse(context, point)
                self._end(context)
                return {"FINISHED"}
            return {"RUNNING_MODAL"}
        if event.value == "PRESS":
            _set_line_point(target, self.corner, point)
            if self.corner % 2 == 0:                            # the first point: the second follows the mouse
                _set_line_point(target, self.corner + 1, point)
                self.corner += 1
            else:
                self.dragging = True                            # the second: dragged until released
        elif event.value == "RELEASE" and self.dragging:
            _set_line_point(target, self.corner, point)
            self.dragging = False
            values = _line_points(target)
            a, b = values[2 * self.corner - 2:2 * self.corner], values[2 * self.corner:2 * self.corner + 2]
            if abs(a[0] - b[0]) + abs(a[1] - b[1]) < 1e-4:    # one point twice: the second is picked again
                self.report({"WARNING"}, "The line's two points are the same: click its second point elsewhere")
            else:
                self.corner += 1
                if self.corner >= (4 if target.kind == "CYLINDER" else 2):
                    self._end(context)
                    return {"FINISHED"}
            self.area.header_text_set(self._help())
            context.workspace.status_text_set(self._help())
        self.area.tag_redraw()
        return {"RUNNING_MODAL"}


    def _drag_ellipse(self, context, point):
        """The ellipse's long semi-axis from its centre (``desired``) to ``point``: its length (a fraction
        of the image width) and angle as seen; the short one keeps its share of the long."""
        region, scene = self.region, context.scene
        rectangle = camera_frame_in_region(region, self.view.region_3d, self.armature.eye_servo.camera, scene)
        if rectangle is None:
            return
        left, bottom, right, top = rectangle
        centre = self.target.desired
        dx, dy = (point[0] - centre[0]) * (right - left), (point[1] - centre[1]) * (top - bottom)    # pixels
        length = math.hypot(dx, dy) / (right - left)
        if length < 1e-4:
            return
        major, minor, _ = self.target.desired_ellipse
        share = minor / major if major > 0.0 else 0.5
        self.target.desired_ellipse = (length, length * min(1.0, share), math.atan2(dy, dx))


class EYE_SERVO_OT_pick_object(bpy.types.Operator):
    """Click an object in the viewport to make it the object the active target follows"""

    bl_idname = "eye_servo.pick_object"
    bl_label = "Pick Target Object"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        armature, target = _active_target(context)
        if target is None:
            cls.poll_message_set("Select the armature and add a target first")
            return False
        return _view_area(context) is not None

    def invoke(self, context, event):
        self.armature, self.target = _active_target(context)
        self.area = _view_area(context)
        self.region = main_region(self.area)
        self.area.header_text_set("Click the object the target must follow   Right click / Esc: cancel")
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self):
        self.area.header_text_set(None)

    def modal(self, context, event):
        if event.type in {"RIGHTMOUSE", "ESC"} and event.value == "PRESS":
            self._end()
            return {"CANCELLED"}
        if event.type == "LEFTMOUSE" and event.value == "PRESS":
            region = self.region
            point = (event.mouse_x - region.x, event.mouse_y - region.y)
            region_3d = self.area.spaces.active.region_3d
            origin = view3d_utils.region_2d_to_origin_3d(region, region_3d, point)
            direction = view3d_utils.region_2d_to_vector_3d(region, region_3d, point)
            hit, _, _, _, obj, _ = context.scene.ray_cast(context.evaluated_depsgraph_get(), origin, direction)
            if not hit or obj is None:
                self.report({"WARNING"}, "No object under the mouse: click an object, or Esc")
                return {"RUNNING_MODAL"}
            obj = bpy.data.objects.get(obj.name, obj)
            if obj in (self.armature, self.armature.eye_servo.camera, self.armature.eye_servo.right_camera):
                self.report({"WARNING"}, "The target cannot be the armature or its eye camera")
                return {"RUNNING_MODAL"}
            self.target.object = obj
            self._end()
            return {"FINISHED"}
        return {"PASS_THROUGH"} if event.type in {"MIDDLEMOUSE", "WHEELUPMOUSE", "WHEELDOWNMOUSE", "MOUSEMOVE"} else {"RUNNING_MODAL"}


CLASSES = (EYE_SERVO_OT_pick_desired, EYE_SERVO_OT_pick_object)
