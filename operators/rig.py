"""Rig operators: set up the eye camera and chain; one servo step."""

import bpy
from mathutils import Matrix

from ..addon.rig.chain import bone_chain, build_chain
from ..addon.rig.errors import RigError
from ..addon.rig.walk import LEG_PROPERTIES, guess_legs, leg_bones
from ..addon.rig.session import RigSession, frame_time_step
from ..addon.rig.setup import camera_basis, eye_camera_world, eye_cameras_world, eye_pair_below, find_chain
from .common import ArmatureOperator, active_armature, armature_poll


def _make_eye_camera(context, armature, bone_name, eyes):
    """A camera on ``bone_name`` at the eye (between the eyes when there are eye bones), looking where
    the face looks at this frame, the image's up the world's up (``addon/rig/setup.py``); and how
    its place and direction were decided, in words."""
    world, how = eye_camera_world(armature, bone_name, eyes)
    return _camera_at(context, armature, bone_name, world, f"{armature.name} Eye"), how


def _camera_at(context, armature, bone_name, world, name):
    """A new perspective camera parented to ``bone_name`` (parent type Bone) at ``world``."""
    data = bpy.data.cameras.new(name)
    data.lens = 35.0
    data.clip_start = 0.01
    camera = bpy.data.objects.new(name, data)
    collection = armature.users_collection[0] if armature.users_collection else context.scene.collection
    collection.objects.link(camera)
    camera.parent = armature
    camera.parent_type = "BONE"
    camera.parent_bone = bone_name
    camera.matrix_parent_inverse = Matrix.Identity(4)
    camera.matrix_basis = camera_basis(armature, bone_name, world)
    return camera


class EYE_SERVO_OT_setup(bpy.types.Operator):
    """Set up the active armature's eye: a camera on the eye bone and the chain from the root bone"""

    bl_idname = "eye_servo.setup"
    bl_label = "Set Up Eye"
    bl_options = {"REGISTER", "UNDO"}

    eye_bone: bpy.props.StringProperty(name="Eye Bone", description="Bone that carries the eye camera "
                                       "(default: the head, found from the bone names or the hierarchy)")
    root_bone: bpy.props.StringProperty(name="Root Bone", description="First bone of the servoed chain "
                                        "(default: the bone above the hips, or the eye bone's root ancestor)")
    two_eyes: bpy.props.BoolProperty(name="Two Eyes", default=False,
                                     description="A camera on each of the left and right eye bones below the head "
                                     "(the Eye Bone), each eye a joint of its own: both eyes fixate and converge on "
                                     "near targets. Off: one camera, on the Eye Bone")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        armature = active_armature(context)
        bones = armature.data.bones
        eye, root, eyes = self.eye_bone, self.root_bone, None
        found = None
        if not eye:
            try:
                found = find_chain(armature)
            except RigError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            eye, eyes = found.eye, found.eyes
            root = found.root = root or found.root
        elif bones.get(eye) is not None:
            eyes = eye_pair_below(armature, eye)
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
        if self.two_eyes and not eyes:
            self.report({"ERROR"}, f"Two Eyes needs a left and a right eye bone below '{eye}' (eye.L / eye.R, "
                        "LeftEye / RightEye ...): none were found, so one camera stays")
            return {"CANCELLED"}
        try:
            cameras, placed = self._cameras(context, armature, eye, eyes)
        except RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        previous = (settings.camera, settings.right_camera, settings.root_bone, settings.eye_bone)
        settings.camera, settings.right_camera = cameras if len(cameras) == 2 else (cameras[0], None)
        settings.root_bone, settings.eye_bone = root, eye
        try:
            chain = build_chain(armature, settings)
        except RigError as exc:
            settings.camera, settings.right_camera, settings.root_bone, settings.eye_bone = previous
            for camera in cameras:
                if camera not in previous:
                    bpy.data.objects.remove(camera)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        what = found.describe() if found is not None else f"eye bone '{eye}', chain from '{root}' (as given)"
        settings.found = f"{what}; {placed}"
        where = f"eyes on '{eyes[0]}' and '{eyes[1]}' below '{eye}'" if chain.binocular else f"Eye on '{eye}'"
        self.report({"INFO"}, f"{where}, chain {root} -> {eye}: {chain.size} degrees of freedom ({settings.found})")
        return {"FINISHED"}

    def _cameras(self, context, armature, eye, eyes):
        """(the eye cameras, how they were placed): the rig's own when they already sit on the right
        bones, else new ones (``addon/rig/setup.py``)."""
        settings = armature.eye_servo
        if not self.two_eyes:
            camera = settings.camera
            if camera is not None and camera.parent == armature and camera.parent_bone == eye:
                return [camera], "the eye camera kept"
            camera, how = _make_eye_camera(context, armature, eye, eyes)
            return [camera], how
        kept = [settings.camera, settings.right_camera]
        if all(c is not None and c.parent == armature and c.parent_bone == bone for c, bone in zip(kept, eyes)):
            return kept, "the eye cameras kept"
        placed = eye_cameras_world(armature, eye, eyes)
        cameras = [_camera_at(context, armature, bone, world, f"{armature.name} Eye {side}")
                   for bone, (world, _), side in zip(eyes, placed, ("L", "R"))]
        return cameras, "; ".join(how for _, how in placed)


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
