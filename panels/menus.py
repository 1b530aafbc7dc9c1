"""Menu entries: Add > Armature > Eye Servo Humanoid, and an Eye Servo menu in the Object and Pose
menus, so every operator can also be found by menu search (F3)."""

import bpy


class EYE_SERVO_MT_tools(bpy.types.Menu):
    """Eye Servo's operators on the active armature"""

    bl_idname = "EYE_SERVO_MT_tools"
    bl_label = "Eye Servo"

    def draw(self, context):
        layout = self.layout
        layout.operator("eye_servo.setup", icon="HIDE_OFF")
        layout.operator("eye_servo.target_add", icon="ADD")
        layout.operator("eye_servo.step", icon="FRAME_NEXT")
        layout.separator()
        layout.operator("eye_servo.bake", icon="REC")
        layout.operator("eye_servo.clear", icon="X")
        layout.separator()
        layout.operator("eye_servo.legs_find", icon="VIEWZOOM")
        layout.operator("eye_servo.behavior_reset", icon="LOOP_BACK")


def _draw_add(self, context):
    self.layout.operator("eye_servo.add_humanoid", icon="OUTLINER_OB_ARMATURE")


def _draw_tools(self, context):
    self.layout.menu(EYE_SERVO_MT_tools.bl_idname)


_ENTRIES = (("VIEW3D_MT_armature_add", _draw_add), ("VIEW3D_MT_object", _draw_tools), ("VIEW3D_MT_pose", _draw_tools))

CLASSES = (EYE_SERVO_MT_tools,)


def register():
    for menu, draw in _ENTRIES:
        getattr(bpy.types, menu).append(draw)


def unregister():
    for menu, draw in _ENTRIES:
        getattr(bpy.types, menu).remove(draw)
