"""Rig and Status panels: the armature, its eye camera, the chain root -> eye with each DoF,
its weight and how close it is to its limits; the image error and the last problem."""

import numpy as np

import bpy

from ..addon.rig.chain import build_chain, linked_reason
from ..addon.rig.errors import RigError
from ..addon.rig.pose import ChainState
from .base import EyeServoPanel, wrap


def limit_factor(q, lower, upper):
    """Where q sits in [lower, upper] (0..1), or None for an unlimited axis."""
    if not (np.isfinite(lower) and np.isfinite(upper)) or upper <= lower:
        return None
    return float(min(1.0, max(0.0, (q - lower) / (upper - lower))))


class EYE_SERVO_PT_rig(EyeServoPanel, bpy.types.Panel):
    bl_label = "Eye Servo"
    bl_idname = "EYE_SERVO_PT_rig"

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        layout.label(text=armature.name, icon="ARMATURE_DATA")
        two = settings.right_camera is not None
        row = layout.row(align=True)
        row.prop(settings, "camera", text="Left Eye" if two else "Eye Camera")
        if two:
            layout.prop(settings, "right_camera", text="Right Eye")
        layout.prop_search(settings, "root_bone", armature.data, "bones")
        layout.prop_search(settings, "eye_bone", armature.data, "bones", text="Head" if two else "Eye Bone")
        row = layout.row(align=True)
        for text, icon, both in (("Set Up Eye" if settings.camera is None else "One Eye", "CAMERA_DATA", False),
                                 ("Two Eyes", "HIDE_OFF", True)):
            op = row.operator("eye_servo.setup", icon=icon, text=text, depress=settings.camera is not None and two == both)
            op.eye_bone = settings.eye_bone
            op.root_bone = settings.root_bone
            op.two_eyes = both
        if settings.found:
            box = layout.box()
            for number, line in enumerate(wrap("Found: " + settings.found, 40)):
                box.label(text=line, icon="VIEWZOOM" if number == 0 else "BLANK1")


class EYE_SERVO_PT_chain(EyeServoPanel, bpy.types.Panel):
    bl_label = "Chain"
    bl_idname = "EYE_SERVO_PT_chain"
    bl_parent_id = "EYE_SERVO_PT_rig"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        if settings.camera is None:
            layout.label(text="No eye camera yet: Set Up Eye", icon="INFO")
            return
        try:
            chain = build_chain(armature, settings)
        except RigError as exc:
            layout.label(text=str(exc), icon="ERROR")
            return
        q = ChainState.read(chain).q
        col = layout.column(align=True)
        for i, dof in enumerate(chain.dofs):
            row = col.row(align=True)
            row.label(text=dof.label(chain))
            row.label(text=f"w {chain.weights[i]:.2f}")
            factor = limit_factor(q[i], chain.lower[i], chain.upper[i])
            if factor is None:
                row.label(text="no limit")
            else:
                row.progress(factor=factor, type="BAR", text=f"{np.degrees(q[i]):.0f} deg" if dof.kind == "ROTATION" else f"{q[i]:.2f} m")


class EYE_SERVO_PT_status(EyeServoPanel, bpy.types.Panel):
    bl_label = "Status"
    bl_idname = "EYE_SERVO_PT_status"
    bl_order = 10

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        layout.label(text=f"Image error: {settings.error_norm:.5f}")
        near = []
        if settings.camera is not None:
            try:
                chain = build_chain(armature, settings)
                q = ChainState.read(chain).q
                for i, dof in enumerate(chain.dofs):
                    factor = limit_factor(q[i], chain.lower[i], chain.upper[i])
                    if factor is not None and (factor < settings.rho or factor > 1.0 - settings.rho):
                        near.append(dof.label(chain))
            except RigError:
                pass
        layout.label(text="Near a limit: " + (", ".join(near) if near else "none"),
                     icon="ERROR" if near else "CHECKMARK")
        message = linked_reason(armature) or settings.status      # a linked rig cannot store its status
        if message:
            box = layout.box()
            for number, line in enumerate(wrap(message, 40)):
                box.label(text=line, icon="ERROR" if number == 0 else "BLANK1")


CLASSES = (EYE_SERVO_PT_rig, EYE_SERVO_PT_chain, EYE_SERVO_PT_status)
