"""Walk and Passive Perception panels: the locomotion settings, the behaviour's thresholds and state."""

import json

import bpy

from ..addon.behavior import PassiveState
from .base import EyeServoPanel


class EYE_SERVO_PT_walk(EyeServoPanel, bpy.types.Panel):
    bl_label = "Walk"
    bl_idname = "EYE_SERVO_PT_walk"
    bl_parent_id = "EYE_SERVO_PT_control"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        armature = self.armature(context)
        if armature is not None:
            self.layout.prop(armature.eye_servo, "use_root_translation", text="")

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.active = settings.use_root_translation
        col = layout.column()
        col.prop(settings, "walk_speed")
        col.prop(settings, "approach")
        col.prop(settings, "step_length")
        sub = col.column(align=True)
        for prop in ("thigh_left", "shin_left", "thigh_right", "shin_right"):
            sub.prop_search(settings, prop, armature.data, "bones")
        col.operator("eye_servo.legs_find", icon="VIEWZOOM")
        if not any(getattr(settings, p) for p in ("thigh_left", "shin_left", "thigh_right", "shin_right")):
            col.label(text="No legs: the root slides, the feet are not stepped", icon="INFO")


def _stack_text(settings):
    """The stack as target names, top first (the machine's JSON state; empty if none; '?' if unreadable)."""
    try:
        stack = PassiveState.from_dict(json.loads(settings.behavior.state)).stack if settings.behavior.state else []
    except Exception:                   # whatever the text holds, the panel shows it, never raises
        return "?"
    names = []
    for index in reversed(stack):
        target = settings.targets[index] if 0 <= index < len(settings.targets) else None
        names.append(target.object.name if target is not None and target.object is not None else f"#{index + 1}")
    return ", ".join(names) or "empty"


class EYE_SERVO_PT_behavior(EyeServoPanel, bpy.types.Panel):
    bl_label = "Passive Perception"
    bl_idname = "EYE_SERVO_PT_behavior"
    bl_order = 3
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        armature = self.armature(context)
        if armature is not None:
            self.layout.prop(armature.eye_servo.behavior, "enabled", text="")

    def draw_rig(self, context, armature, settings):
        behavior = settings.behavior
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        col.active = behavior.enabled
        col.prop(behavior, "threshold")
        col.prop(behavior, "dwell_time")
        col.prop(behavior, "release_time")
        col.prop(behavior, "rearm_time")
        box = layout.box()
        box.active = behavior.enabled
        state = behavior.mode.title() if behavior.sub == "NONE" else f"{behavior.mode.title()} / {behavior.sub.title()}"
        box.label(text=f"State: {state}", icon="OUTLINER_DATA_LIGHTPROBE")
        target = settings.targets[behavior.active] if 0 <= behavior.active < len(settings.targets) else None
        looking = target.object.name if target is not None and target.object is not None else "nothing (rest motion)"
        box.label(text=f"Looking at: {looking}")
        box.label(text=f"Stack (top first): {_stack_text(settings)}")
        box.operator("eye_servo.behavior_reset", icon="LOOP_BACK")


CLASSES = (EYE_SERVO_PT_walk, EYE_SERVO_PT_behavior)
