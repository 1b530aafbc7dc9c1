"""Passive perception: start the behaviour afresh (nothing stacked, nothing seen)."""

import bpy

from ..addon.rig.behavior import reset
from .common import ArmatureOperator, active_armature


class EYE_SERVO_OT_behavior_reset(ArmatureOperator, bpy.types.Operator):
    """Forget what the character has seen: empty the stack and go back to idle"""

    bl_idname = "eye_servo.behavior_reset"
    bl_label = "Reset Behaviour"

    def execute(self, context):
        reset(active_armature(context).eye_servo.behavior)
        self.report({"INFO"}, "Passive perception reset: idle, nothing seen")
        return {"FINISHED"}


CLASSES = (EYE_SERVO_OT_behavior_reset,)
