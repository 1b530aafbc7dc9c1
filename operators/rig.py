"""Rig operators: set up the eye camera and chain; one servo step."""

import bpy
from mathutils import Matrix

from ..addon.rig.chain import bone_chain, build_chain
from ..addon.rig.errors import RigError
from ..addon.rig.walk import LEG_PROPERTIES, guess_legs, leg_bones
from ..addon.rig.session import RigSession, frame_time_step
from .common import ArmatureOperator, active_armature, armature_poll


def _make_eye_camera(context, armature, bone_name):
    """A camera at the middle of the eye bone, looking where the character faces.

    At rest it looks along the armature's -Y (Blender's front view looks at the character's
    face) with the armature's +Z up, whichever way the bone points (an eye bone points
    forward, a head bone up); then it follows the bone.
    """
    bone = armature.data.bones[bone_name]
    data = bpy.data.cameras.new(f"{armature.name} Eye")
    data.lens = 35.0
    data.clip_start = 0.01
    camera = bpy.data.objects.new(f"{armature.name} Eye", data)
    collection = armature.users_collection[0] if armature.users_collection else context.scene.collection
    collection.objects.link(camera)
    camera.parent = armature
    camera.parent_type = "BONE"
    camera.parent_bone = bone_name
    camera.matrix_parent_inverse = Matrix.Identity(4)
    # Armature-space rest orientation of the camera (columns: its x, y, z axes): the
    # character's right (-X), up (+Z), and +Y, since a camera looks down its own -Z.
    rest = Matrix(((-1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0)))
    middle = (bone.head_local + bone.tail_local) / 2.0
    camera_rest = Matrix.Translation(middle) @ rest.to_4x4()
    # a bone child sits in the frame of the bone's tail (rest: matrix_local moved along Y by the length)
    tail_frame = bone.matrix_local @ Matrix.Translation((0.0, bone.length, 0.0))
    camera.matrix_basis = tail_frame.inverted() @ camera_rest
    return camera


class EYE_SERVO_OT_setup(bpy.types.Operator):
    """Set up the active armature's eye: a camera on the eye bone and the chain from the root bone"""

    bl_idname = "eye_servo.setup"
    bl_label = "Set Up Eye"
    bl_options = {"REGISTER", "UNDO"}

    eye_bone: bpy.props.StringProperty(name="Eye Bone", description="Bone that carries the eye camera (default: the active bone)")
    root_bone: bpy.props.StringProperty(name="Root Bone", description="First bone of the servoed chain (default: the eye bone's root ancestor)")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        armature = active_armature(context)
        bones = armature.data.bones
        eye = self.eye_bone or (bones.active.name if bones.active else "")
        if not eye:
            self.report({"ERROR"}, "Choose the eye bone (make it the active bone, or give its name)")
            return {"CANCELLED"}
        root = self.root_bone
        if not root:
            bone = bones.get(eye)
            while bone is not None and bone.parent is not None:
                bone = bone.parent
            root = bone.name if bone is not None else eye
        try:
            bone_chain(armature, root, eye)
        except RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        settings = armature.eye_servo
        camera = settings.camera
        if camera is None or camera.parent != armature or camera.parent_bone != eye:
            camera = _make_eye_camera(context, armature, eye)
        previous = (settings.camera, settings.root_bone, settings.eye_bone)
        settings.camera, settings.root_bone, settings.eye_bone = camera, root, eye
        try:
            chain = build_chain(armature, settings)
        except RigError as exc:
            settings.camera, settings.root_bone, settings.eye_bone = previous
            if camera is not previous[0]:
                bpy.data.objects.remove(camera)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Eye on '{eye}', chain {root} -> {eye}: {chain.size} degrees of freedom")
        return {"FINISHED"}


class EYE_SERVO_OT_step(bpy.types.Operator):
    """Run one servo iteration at the current frame and pose the chain"""

    bl_idname = "eye_servo.step"
    bl_label = "Servo Step"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        armature = active_armature(context)
        try:
            session = RigSession(armature, context.scene)
            state = session.read_state()
            outcome = session.step(state, context.evaluated_depsgraph_get(), frame_time_step(context.scene))
        except RigError as exc:
            armature.eye_servo.status = str(exc)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        outcome.state.write()
        armature.eye_servo.status = ""
        armature.eye_servo.error_norm = float(sum(e * e for e in outcome.error) ** 0.5)
        return {"FINISHED"}


class EYE_SERVO_OT_legs_find(ArmatureOperator, bpy.types.Operator):
    """Fill the Walk's leg bones from the usual names (thigh.L / shin.L, LeftUpLeg / LeftLeg ...)"""

    bl_idname = "eye_servo.legs_find"
    bl_label = "Find Legs"

    def execute(self, context):
        armature = active_armature(context)
        legs = guess_legs(armature)
        if legs is None:
            self.report({"ERROR"}, f"no two-bone legs with the usual names in '{armature.name}': choose the bones in the Walk panel")
            return {"CANCELLED"}
        settings = armature.eye_servo
        previous = [getattr(settings, prop) for prop in LEG_PROPERTIES]
        for prop, name in zip(LEG_PROPERTIES, legs):
            setattr(settings, prop, name)
        try:
            leg_bones(armature, settings)
        except RigError as exc:
            for prop, name in zip(LEG_PROPERTIES, previous):
                setattr(settings, prop, name)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, "Legs: " + ", ".join(legs))
        return {"FINISHED"}


CLASSES = (EYE_SERVO_OT_setup, EYE_SERVO_OT_step, EYE_SERVO_OT_legs_find)
