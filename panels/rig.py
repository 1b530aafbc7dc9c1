"""The Eye Servo sidebar tab: rig, targets, control and bake (thin: operators do the work)."""

import bpy


class EYE_SERVO_PT_rig(bpy.types.Panel):
    bl_label = "Eye Servo"
    bl_idname = "EYE_SERVO_PT_rig"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Eye Servo"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE" or getattr(obj, "eye_servo", None) is None:
            layout.label(text="Select an armature", icon="INFO")
            return
        settings = obj.eye_servo
        col = layout.column()
        col.prop(settings, "camera")
        col.prop_search(settings, "root_bone", obj.data, "bones")
        col.prop_search(settings, "eye_bone", obj.data, "bones")
        col.operator("eye_servo.setup", icon="CAMERA_DATA")
        box = layout.box()
        box.label(text="Targets")
        for target in settings.targets:
            row = box.row(align=True)
            row.prop(target, "enabled", text="")
            row.prop(target, "kind", text="")
            row.prop(target, "object", text="")
        row = box.row(align=True)
        row.operator("eye_servo.target_add", icon="ADD")
        row.operator("eye_servo.target_remove", icon="REMOVE")
        col = layout.column()
        col.prop(settings, "gain")
        col.prop(settings, "limit_method")
        col.prop(settings, "feedforward")
        row = col.row(align=True)
        row.prop(settings, "live", toggle=True)
        row.prop(settings, "record", toggle=True)
        row = col.row(align=True)
        row.operator("eye_servo.bake", icon="REC")
        row.operator("eye_servo.clear", icon="X")
        col.label(text=f"Image error: {settings.error_norm:.4f}")
        if settings.status:
            col.label(text=settings.status, icon="ERROR")


CLASSES = (EYE_SERVO_PT_rig,)
