"""Control and Bake panels: the law's parameters, live and record; the bake range and buttons."""

import bpy

from ..addon.rig.session import frame_time_step, gain_note
from .base import EyeServoPanel, wrap


class EYE_SERVO_PT_control(EyeServoPanel, bpy.types.Panel):
    bl_label = "Control"
    bl_idname = "EYE_SERVO_PT_control"
    bl_order = 2

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        col.prop(settings, "gaze_style")
        if settings.gaze_style == "HUMAN":
            col.prop(settings, "recentre_rate")
        col.prop(settings, "gain")
        note = gain_note(settings.gain, frame_time_step(context.scene))
        if note:                                           # more than a frame can do: say what is used
            box = col.box()
            for number, line in enumerate(wrap(note[0].upper() + note[1:], 40)):
                box.label(text=line, icon="ERROR" if number == 0 else "BLANK1")
        col.prop(settings, "limit_method")
        sub = col.column(align=True)
        sub.active = settings.limit_method != "NONE"
        sub.prop(settings, "rho")
        if settings.limit_method == "REDUNDANCY":
            sub.prop(settings, "rho1")
        col.prop(settings, "feedforward")
        sub = col.column(align=True)
        sub.prop(settings, "eye_weight")
        sub.prop(settings, "body_weight")
        sub = col.column(align=True)
        sub.prop(settings, "eye_speed")
        sub.prop(settings, "body_speed")
        col.prop(settings, "show_overlay")
        row = layout.row(align=True)
        row.prop(settings, "live", toggle=True, icon="PLAY")
        row.prop(settings, "record", toggle=True, icon="REC")


class EYE_SERVO_PT_bake(EyeServoPanel, bpy.types.Panel):
    bl_label = "Bake"
    bl_idname = "EYE_SERVO_PT_bake"
    bl_order = 4

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        scene = context.scene
        layout.prop(settings, "use_scene_range")
        if settings.use_scene_range:
            if scene.use_preview_range:
                start, end = scene.frame_preview_start, scene.frame_preview_end
                layout.label(text=f"Frames {start} - {end} (preview range)")
            else:
                start, end = scene.frame_start, scene.frame_end
                layout.label(text=f"Frames {start} - {end}")
        else:
            row = layout.row(align=True)
            row.prop(settings, "bake_start")
            row.prop(settings, "bake_end")
            start, end = settings.bake_start, settings.bake_end
        layout.prop(settings, "use_layer")
        row = layout.row(align=True)
        bake = row.operator("eye_servo.bake", icon="REC")
        bake.frame_start, bake.frame_end = start, end
        clear = row.operator("eye_servo.clear", icon="X")
        clear.frame_start, clear.frame_end = start, end


CLASSES = (EYE_SERVO_PT_control, EYE_SERVO_PT_bake)
