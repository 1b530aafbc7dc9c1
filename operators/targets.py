"""Target operators: add targets from the selected objects, remove one."""

import bpy

from ..addon.properties import TARGET_KINDS
from .common import active_armature, armature_poll

#: the kinds read from a mesh's vertices: how many they need at least, and what to ask for
MESH_KINDS = {"POLYGON": (4, "a mesh with 4 corners"), "CIRCLE": (3, "a mesh (a circle or a disc)")}


class EYE_SERVO_OT_target_add(bpy.types.Operator):
    """Add a target for each selected object (not armatures, not the eye camera) to the active armature"""

    bl_idname = "eye_servo.target_add"
    bl_label = "Add Target"
    bl_options = {"REGISTER", "UNDO"}

    kind: bpy.props.EnumProperty(name="Kind", items=TARGET_KINDS, default="POINT",
                                 description="Which image feature of each object to servo on")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        armature = active_armature(context)
        settings = armature.eye_servo
        chosen = [o for o in context.selected_objects if o.type != "ARMATURE" and o not in (settings.camera, settings.right_camera)]
        if not chosen:
            self.report({"ERROR"}, "Select the objects to look at (with the armature active), then Add Target")
            return {"CANCELLED"}
        needs_mesh = MESH_KINDS.get(self.kind)
        if needs_mesh is not None:
            corners, what = needs_mesh
            bad = [o.name for o in chosen if o.type != "MESH" or len(o.data.vertices) < corners]
            if bad:
                self.report({"ERROR"}, f"A {self.kind.lower()} target needs {what}: {', '.join(bad)} is not one")
                return {"CANCELLED"}
        pairs = {}
        if self.kind == "LINE":
            bad = [o for o in chosen if not ((o.type == "MESH" and len(o.data.edges)) or
                                             (o.type == "CURVE" and len(o.data.splines)))]
            if len(bad) == 2 and len(chosen) == 2:           # two objects: the line from one to the other
                first = context.active_object if context.active_object in bad else bad[0]
                second = bad[1] if first is bad[0] else bad[0]
                chosen, pairs = [first], {first.name: second}
            elif bad:
                self.report({"ERROR"}, "A line target needs a mesh with an edge or a curve, or two objects selected "
                            f"(the line between them): {', '.join(o.name for o in bad)} is neither")
                return {"CANCELLED"}
        for obj in chosen:
            target = settings.targets.add()
            target.kind = self.kind
            target.object = obj
            if obj.name in pairs:
                target.second_object = pairs[obj.name]
        settings.active_target = len(settings.targets) - 1
        self.report({"INFO"}, f"Added {len(chosen)} {self.kind.lower()} target(s)")
        return {"FINISHED"}


class EYE_SERVO_OT_target_remove(bpy.types.Operator):
    """Remove the active target of the active armature"""

    bl_idname = "eye_servo.target_remove"
    bl_label = "Remove Target"
    bl_options = {"REGISTER", "UNDO"}

    index: bpy.props.IntProperty(name="Index", default=-1, description="Target to remove (-1: the active one)")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        settings = active_armature(context).eye_servo
        index = settings.active_target if self.index < 0 else self.index
        if not 0 <= index < len(settings.targets):
            self.report({"ERROR"}, "There is no such target to remove")
            return {"CANCELLED"}
        settings.targets.remove(index)
        settings.active_target = max(0, min(index, len(settings.targets) - 1))
        return {"FINISHED"}


class EYE_SERVO_OT_target_move(bpy.types.Operator):
    """Move the active target up or down the list"""

    bl_idname = "eye_servo.target_move"
    bl_label = "Move Target"
    bl_options = {"REGISTER", "UNDO"}

    direction: bpy.props.EnumProperty(name="Direction", items=[("UP", "Up", "Move up"), ("DOWN", "Down", "Move down")],
                                      description="Which way to move the active target")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        settings = active_armature(context).eye_servo
        index = settings.active_target
        other = index - 1 if self.direction == "UP" else index + 1
        if not (0 <= index < len(settings.targets) and 0 <= other < len(settings.targets)):
            return {"CANCELLED"}
        settings.targets.move(index, other)
        settings.active_target = other
        return {"FINISHED"}


CLASSES = (EYE_SERVO_OT_target_add, EYE_SERVO_OT_target_remove, EYE_SERVO_OT_target_move)
