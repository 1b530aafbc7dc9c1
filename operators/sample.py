"""Add > Armature > Eye Servo Humanoid: the sample humanoid with its eye rig, ready to servo."""

import bpy

from ..addon.rig.chain import build_chain
from ..addon.rig.errors import RigError
from ..addon.sample.humanoid import add_eye_camera, build_humanoid

#: The first bone of each variant's servoed chain (the eye bone is 'eye'; locked bones add no freedom).
CHAIN_ROOTS = {"5DOF": "abdomen", "9DOF": "abdomen", "12DOF": "root"}


class EYE_SERVO_OT_add_humanoid(bpy.types.Operator):
    """Add the Eye Servo sample humanoid at the 3D cursor, its eye camera and chain set up"""

    bl_idname = "eye_servo.add_humanoid"
    bl_label = "Eye Servo Humanoid"
    bl_options = {"REGISTER", "UNDO"}

    chain: bpy.props.EnumProperty(
        name="Chain", default="9DOF",
        items=(("5DOF", "5 DoF", "Neck, head and eye"),
               ("9DOF", "9 DoF", "Abdomen to eye"),
               ("12DOF", "12 DoF", "Abdomen to eye, and the root walks (locomotion)")),
        description="Which joints the servo drives")

    def execute(self, context):
        if context.mode != "OBJECT":
            self.report({"ERROR"}, "Add the humanoid in Object Mode")
            return {"CANCELLED"}
        armature = build_humanoid(context.scene, chain=self.chain, location=tuple(context.scene.cursor.location))
        camera = add_eye_camera(armature, name=f"{armature.name} Eye", scene=context.scene)
        settings = armature.eye_servo
        settings.camera, settings.eye_bone, settings.root_bone = camera, "eye", CHAIN_ROOTS[self.chain]
        if self.chain == "12DOF":
            settings.use_root_translation = True
        try:
            chain = build_chain(armature, settings)
        except RigError as exc:                   # (the sample always builds; said plainly if not)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for obj in context.selected_objects:
            obj.select_set(False)
        armature.select_set(True)
        context.view_layer.objects.active = armature
        self.report({"INFO"}, f"Added '{armature.name}': chain {settings.root_bone} -> eye, {chain.size} degrees "
                              "of freedom; select a target object and Add Target in the Eye Servo sidebar")
        return {"FINISHED"}


CLASSES = (EYE_SERVO_OT_add_humanoid,)
