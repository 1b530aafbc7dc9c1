"""One rig being servoed: reads the scene, runs the core's law, integrates q.

A ``RigSession`` is built from an armature's Eye Servo settings (the chain, its limits,
the law's settings) and steps the servo: task from the targets, H = L J, q' from
``servo_step`` (eq. 1-12), q += q' dt. Two ways to get J and the camera pose:

* ``evaluated``: from the depsgraph's pose matrices (exact: whatever Blender shows);
* ``model``: from ``ChainModel``'s own forward kinematics (no armature re-evaluation),
  valid when nothing the servo reads depends on the chain's own pose (``model_blocker``).

Two eyes (issue 13; ``servo/binocular.py``): each eye camera's task is read with its own J (the
other eye's columns zero) and both are stacked in one H over the tree's joints, so each eye fixates
and their vergence follows from the geometry. While a target is out of view of either eye, the
first eye alone turns the chain round to it (two equidistant tasks seen from eyes 6 cm apart could
pull the eyes apart on a target behind); the other eye's rows keep it parallel to the first
(``binocular.parallel_task``).
"""

import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..servo import JointLimits, ServoError, ServoSettings, TargetMotion, effective_gain, servo_step
from ..servo.approach import approach_step, viewing_distance
from ..servo.batch import servo_steps
from ..servo.binocular import parallel_task
from ..servo.corrector import corrected_velocity, drift, needs_correction, next_reach_growth
from ..servo.saturation import velocity_bounds
from ..servo.features.torsion import torsion
from ..servo.gaze_shift import GazeShift
from ..servo.recentre import recentre_velocity
from .chain import build_chain, carriers, check_even_scale
from .errors import RigError
from .keys import fcurves_of
from .kinematics import ChainModel, JacobianRequest, chain_jacobian, stacked_jacobians
from .layer import track_channels
from .numbers import check_settings
from .paths import bone_path
from .pose import ChainState
from .targets import SphereCache, TargetReader, evaluated_world, intrinsics_of, tasks_for_camera
from .trajectory import TRANSFORM_PATHS, animation_reason, foreign_frame_handlers, moving_parent, unsupported


class StepOutcome(NamedTuple):
    state: ChainState          # the pose after the step
    error: np.ndarray          # feature error before the step (stacked, weighted)
    labels: tuple              # one per error row
    readings: list             # per-target TargetReading (before the step)
    result: object             # the core's StepResult (None for a step of length 0)
    primitives: list           # the targets as read from the scene at this frame
    after: object = None       # the error with ``state`` (measured when asked: ``measure_after``), else None


_largest = np.maximum.reduce          # ndarray.max without its Python wrapper (every frame)


def run_step(stepping):
    """The ``StepOutcome`` of one ``RigSession.stepping``, each step of the law it asks for taken by
    ``servo_step`` (its ``ServoError`` thrown back in, where the session says it as a ``RigError``) and each
    ``JacobianRequest`` answered by its model."""
    try:
        request = next(stepping)
        while True:
            if type(request) is JacobianRequest:
                try:
                    views = request.alone()
                except Exception as exc:
                    request = stepping.throw(exc)
                else:
                    request = stepping.send(views)
                continue
            try:
                result = servo_step(*request)
            except ServoError as exc:
                request = stepping.throw(exc)
            else:
                request = stepping.send(result)
    except StopIteration as stop:
        return stop.value


def run_steps(steppings):
    """``run_step`` of many generators at once (``RigSession.stepping``, or one that delegates to it):
    the law's steps they ask for together taken in batched numpy calls (``servo.batch.servo_steps``:
    the same steps as ``servo_step``'s), their J in stacked ones (``kinematics.stacked_jacobians``). A
    list, in order, of what each returned, or the exception it raised (one rig's error leaves the others'
    steps as they are)."""
    outcomes = [None] * len(steppings)
    asked = []
    try:
        for index, stepping in enumerate(steppings):
            try:
                asked.append((index, next(stepping)))
            except StopIteration as stop:
                outcomes[index] = stop.value
            except Exception as exc:          # (said by the caller, rig by rig)
                outcomes[index] = exc
        while asked:
            results = _answers([request for _, request in asked])      # (never raises: an exception is a result)
            again = []
            for (index, _), result in zip(asked, results):
                stepping = steppings[index]
                try:
                    again.append((index, stepping.throw(result) if isinstance(result, Exception) else stepping.send(result)))
                except StopIteration as stop:
                    outcomes[index] = stop.value
                except Exception as exc:
                    outcomes[index] = exc
            asked = again
    finally:
        for index, _ in asked:               # (left unfinished only by an error of this loop's own: closed)
            steppings[index].close()
    return outcomes


def frame_time_step(scene):
    """Seconds per frame step of the scene (frame_step / fps)."""
    fps = scene.render.fps / scene.render.fps_base
    return max(1, scene.frame_step) / fps


def gain_note(gain, dt):
    """What the Status says when ``gain`` is more than a frame of ``dt`` seconds can do ("" otherwise):
    the law then uses 1 / dt (``servo.law.MAX_GAIN_STEP``)."""
    used = effective_gain(gain, dt)
    if used >= gain:
        return ""
    return (f"the gain {gain:g}/s is more than one frame can do at {1.0 / dt:g} frames a second: "
            f"the servo uses {used:g}/s (a higher gain would overshoot and oscillate)")


def evaluated_chain(chain, depsgraph):
    """(armature world, chain pose matrices, camera world, locations, scales, root's parent matrix) from the depsgraph."""
    armature = chain.armature.evaluated_get(depsgraph)
    bones = armature.pose.bones
    matrices = [np.array(bones[name].matrix) for name in chain.bones]
    locations = [np.array(bones[name].location) for name in chain.bones]
    scales = [np.array(bones[name].scale) for name in chain.bones]
    parent = bones[chain.bones[0]].parent
    parent_matrix = np.array(parent.matrix) if parent is not None else np.eye(4)
    camera_world = np.array(chain.camera.evaluated_get(depsgraph).matrix_world)
    return np.array(armature.matrix_world), matrices, camera_world, locations, scales, parent_matrix


def evaluated_cameras(chain, depsgraph):
    """The world matrices of the chain's eye cameras (one or two), from the depsgraph."""
    return [np.array(camera.evaluated_get(depsgraph).matrix_world) for camera in chain.cameras]


def evaluated_root(chain, depsgraph):
    """(armature world, pose matrix of the chain root's parent): all the own-kinematics path reads."""
    armature = chain.armature.evaluated_get(depsgraph)
    parent = armature.pose.bones[chain.bones[0]].parent
    return np.array(armature.matrix_world), (np.array(parent.matrix) if parent is not None else np.eye(4))


def _depends_on(obj, armature, chain_bones, seen=None):
    seen = seen if seen is not None else set()
    if obj is None or obj.name in seen:
        return False
    seen.add(obj.name)
    if obj == armature:
        return False
    for constraint in getattr(obj, "constraints", ()):
        if getattr(constraint, "target", None) == armature:
            return True
    parent = obj.parent
    if parent == armature and obj.parent_type == "BONE":
        bone = armature.data.bones.get(obj.parent_bone)
        while bone is not None:
            if bone.name in chain_bones:
                return True
            bone = bone.parent
    return _depends_on(parent, armature, chain_bones, seen)


def animated_paths(armature):
    """Data paths the armature's animation drives: its action, its enabled NLA strips, its drivers."""
    paths = {fcurve.data_path for fcurve in fcurves_of(armature) or ()}
    anim_data = armature.animation_data
    if anim_data is not None:
        paths.update(track_channels(anim_data))
        paths.update(driver.data_path for driver in anim_data.drivers)
    return paths


def camera_moves(camera):
    """True when the eye camera's own transform is animated (its action, NLA strips or drivers)."""
    if camera.animation_data is None:
        return False
    return animation_reason(camera) is not None or any(f.data_path in TRANSFORM_PATHS for f in fcurves_of(camera) or ())


def _ik_reach(armature, names):
    """The first of ``names`` that an enabled IK or Spline IK constraint of the armature moves, or None
    (such a constraint moves its bone and up to ``chain_count`` parents, all of them for 0)."""
    for pose_bone in armature.pose.bones:
        for constraint in pose_bone.constraints:
            if constraint.mute or constraint.type not in ("IK", "SPLINE_IK"):
                continue
            count = constraint.chain_count or len(armature.pose.bones)
            bone = pose_bone.bone if constraint.type == "SPLINE_IK" or getattr(constraint, "use_tail", True) \
                else pose_bone.bone.parent
            while bone is not None and count > 0:
                if bone.name in names:
                    return bone.name
                bone, count = bone.parent, count - 1
    return None


#: Two eyes leading a gaze shift: the weight of the joints both eyes hang from, times this (see ``shared_weights``)
SHARED_WEIGHT = 0.7


def shared_weights(chain):
    """The chain's weights, those of the joints both eyes hang from times SHARED_WEIGHT: each eye's task
    pulls on the shared trunk, so in the weighted least-norm step the trunk counts more against each
    eye's own joints than in a one-eyed chain, and the eyes lead less. Measured (bench/motion.py, a 40
    degree shift): untouched, Rigify's two eyes lead at 320 deg/s (its one eye: 381); halved, the
    humanoid's eyes reach their 40 degree limit and its gaze settles in 0.25 s; times 0.7: 360 and
    465 deg/s, the eyes at 28 degrees at most."""
    if not chain.binocular:
        return chain.weights
    shared = chain.moves_eye(0) & chain.moves_eye(1)
    return np.where(shared, SHARED_WEIGHT, 1.0) * chain.weights


def _with_torsion(error, H, velocity, R_wc, J):
    """The law's task with the eye's torsion row under it (``servo/features/torsion.py``): one point
    or sphere leaves the eye's roll free, so Listing's law holds it at 0 with the gaze (a polygon or
    several targets fix the roll themselves: ``ROLL_FREE``)."""
    tau = torsion(R_wc)
    if tau is None:
        return error, H, velocity
    error = np.concatenate((error, (min(max(tau, -TORSION_STEP), TORSION_STEP),)))   # a large roll: undone over frames
    H = np.concatenate((H, J[5:6]))               # TORSION_ROW @ J: d tau / dt = w_z
    if velocity is not None:
        velocity = np.concatenate((velocity, (0.0,)))
    return error, H, velocity


def _bounded_out_of_view(error, rows, primitives, wide):
    """The paper's law asks for lambda e: the rows of a target out of view (angles up to pi) bounded
    to WIDE_ERROR_MAX, so the chain turns round to it at lambda WIDE_ERROR_MAX at most."""
    error = error.copy()
    for p, rows_of in zip(primitives, rows):
        if p.index in wide:
            part = error[rows_of]
            size = float(np.sqrt(part @ part))
            if size > WIDE_ERROR_MAX:
                error[rows_of] = part * (WIDE_ERROR_MAX / size)
    return error


def _without_size_row(task, rows):
    """(error, interaction, None) of ``task`` without the size row of the sphere at ``rows`` (x, y,
    size): it waits while the eye walks toward the sphere (``servo/approach.py``)."""
    keep = np.ones(task.error.size, dtype=bool)
    keep[rows.stop - 1] = False
    return task.error[keep], task.interaction[keep], None


#: the largest error of a target out of view the paper's law servoes on (radians)
WIDE_ERROR_MAX = 0.5
#: the most torsion (radians) one step undoes: a large roll (a camera set up rolled) comes back over
#: frames, not in one jump that would shake the image
TORSION_STEP = 0.02
#: the targets that leave the eye's roll free when they are the only one
ROLL_FREE = ("POINT", "SPHERE_CENTRE", "SPHERE")
#: the most any bone turns in one step (radians: 20 degrees), whatever its axes' speed limits allow
MAX_BONE_TURN = math.radians(20.0)
#: Human gaze: frames longer than this (seconds; below 10 frames a second) cannot show a saccade, whose
#: linear steps would then be too large: the paper's plain law servoes them
HUMAN_LONGEST_FRAME = 0.1
#: Human gaze: how readily the head and trunk move against the eye during a shift (their weights times
#: this): the eye lands first and takes most of the shift (bench/motion.py), then recentres.
HEAD_PROPENSITY = 0.15


def _read_only(array):
    """A read-only copy of ``array``: a session's joint weights, which a crowd's batched law knows by identity
    (``servo.batch``)."""
    array = np.array(array, dtype=float)
    array.flags.writeable = False
    return array


def _answers(requests):
    """What each request of ``run_steps``' round gets: its J (``JacobianRequest``) or its step of the law,
    each kind together; an exception as a value."""
    asking_views = [index for index, request in enumerate(requests) if type(request) is JacobianRequest]
    if not asking_views:
        return servo_steps(requests)
    answers = [None] * len(requests)
    for index, views in zip(asking_views, stacked_jacobians([requests[i] for i in asking_views])):
        answers[index] = views
    if len(asking_views) < len(requests):
        laws = [index for index, request in enumerate(requests) if type(request) is not JacobianRequest]
        for index, result in zip(laws, servo_steps([requests[i] for i in laws])):
            answers[index] = result
    return answers


class RigSession:
    """The servo of one armature: chain, limits, law settings and the moving-target estimate."""

    def __init__(self, armature, scene):
        settings = getattr(armature, "eye_servo", None)
        if settings is None:
            raise RigError("Eye Servo is not registered")
        self.armature = armature
        self.scene = scene
        self.settings = settings
        self.chain = build_chain(armature, settings)
        check_settings(settings)
        self.limits = JointLimits.make(self.chain.lower, self.chain.upper, self.chain.max_velocity)
        if settings.rho1 >= settings.rho:
            raise RigError(f"the stop zone ({settings.rho1:.2f}) must be narrower than the zone ({settings.rho:.2f})")
        try:
            self.law = ServoSettings(gain=settings.gain, method=settings.limit_method, rho=settings.rho, rho1=settings.rho1)
        except ServoError as exc:
            raise RigError(str(exc)) from None
        self.intrinsics = intrinsics_of(self.chain.camera, scene)
        self.eye_intrinsics = [intrinsics_of(camera, scene) for camera in self.chain.cameras]
        self.sides = ("left_", "right_") if self.chain.binocular else ("",)
        self.motion = TargetMotion() if settings.feedforward else None
        # the weak directions' reach, grown while the steps it held back moved the image as predicted
        # (measured after each step: a bake's; ``corrector.next_reach_growth``)
        self.reach_growth = 1.0
        self._reaching = {}
        self.human = settings.gaze_style == "HUMAN"
        self.shift = GazeShift()                  # the human gaze shift under way (its reference)
        self._tracking = {}                       # dt -> the law that tracks the shift's reference in one frame
        self.weights = self.leading_weights = _read_only(self.chain.weights)
        if self.human and self.chain.eye_joint:   # the eye leads: the rest of the chain is slower to move
            self.leading_weights = _read_only(np.where(self.chain.eye_mask, 1.0, HEAD_PROPENSITY) * shared_weights(self.chain))
        self.recentre_rate = settings.recentre_rate
        self.wides = [set() for _ in self.chain.cameras]    # per eye: the targets out of its view (equidistant)
        self.wide = self.wides[0]
        self._bone_turns = np.zeros((len(self.chain.dofs), max(1, len(self.chain.bones))))   # DoF -> its bone (rotations)
        for index, dof in enumerate(self.chain.dofs):
            if dof.kind == "ROTATION":
                self._bone_turns[index, dof.bone] = 1.0
        self.eye_mask = self.chain.eye_mask                  # (read once: properties that build arrays)
        self.eye_centre = self.chain.eye_centre
        self._recentres = self.human and self.chain.eye_joint and self.recentre_rate > 0.0
        self.spheres = SphereCache()
        self.model = None
        # Walking toward a sphere target: the two-phase strategy (servo/approach.py)
        self.translation_columns = np.array([i for i, d in enumerate(self.chain.dofs) if d.kind == "LOCATION"], dtype=int)
        # the trust region on weak directions counts rotations only (``servo_step``'s reach_weights)
        self.reach_weights = None
        if self.translation_columns.size:
            self.reach_weights = np.ones(len(self.chain.dofs))
            self.reach_weights[self.translation_columns] = 0.0
        self.phase = "FOCUS"
        self.approach = None                  # the last step's Approach (phase, distance, goal)
        self._chosen = None                   # the targets a behaviour chose last step
        self.reader = None                    # the targets read once (``freeze_targets``), else every step
        self.static_root = False              # the root's frame is fixed (``root_motion``): read it once
        self._root_seen = None                # (armature world, root's parent pose) the model was last given

    def freeze_targets(self):
        """Read the targets' settings once from now on (a bake: they cannot change meanwhile)."""
        self.reader = TargetReader(self.settings, self.intrinsics, self.spheres)
        return self.reader

    def frame_free_blocker(self, scene):
        """None when, but for the targets, nothing this rig's step reads changes with the frame other than
        by rules the add-on reproduces (no other add-on's frame handlers, no time remapping, a fixed root:
        ``root_motion``), else why: the bake that need not change frame and the live step taken before
        the evaluation (``prediction.py``) both start from it."""
        foreign = foreign_frame_handlers()
        if foreign:
            return f"other frame-change handlers may move things ({', '.join(foreign)})"
        if scene.render.frame_map_old != scene.render.frame_map_new:
            return "the scene remaps time (Time Stretching)"
        return self.root_motion()

    def root_motion(self):
        """None when the frame the chain hangs from and the eye camera's offset never change with
        the frame (the armature, the root's parent bones and the camera are not animated), else why."""
        armature, chain = self.armature, self.chain
        reason = unsupported(armature)
        if reason:
            return reason
        if moving_parent(armature) is not None:      # (a target may ride such a parent: the chain's root may not)
            return f"the parent of the armature '{armature.name}' moves"
        bones = armature.data.bones
        ancestors = []
        bone = bones[chain.bones[0]].parent
        while bone is not None:
            ancestors.append(bone.name)
            bone = bone.parent
        animated = animated_paths(armature)
        if any(path in TRANSFORM_PATHS for path in animated):
            return f"the armature '{armature.name}' is animated"
        for name in ancestors:
            if any(path.startswith(bone_path(name)) for path in animated):
                return f"bone '{name}', a parent of the chain, is animated"
            if any(not c.mute for c in armature.pose.bones[name].constraints):
                return f"bone '{name}', a parent of the chain, has constraints"
        reached = _ik_reach(armature, set(ancestors))
        if reached:
            return f"an IK constraint moves bone '{reached}', a parent of the chain"
        for between in carriers(armature, chain):
            for name in between:
                if any(path.startswith(bone_path(name)) for path in animated):
                    return f"bone '{name}', which carries an eye, is animated"
        for camera in chain.cameras:
            data_anim = camera.data.animation_data
            if data_anim is not None and (data_anim.action is not None or len(data_anim.drivers)):
                return f"the eye camera's lens '{camera.data.name}' is animated"
        return None

    def model_blocker(self):
        """None if ``ChainModel`` may replace the depsgraph for this rig, else why not."""
        reason = ChainModel.exact(self.chain)
        if reason:
            return reason
        chain_bones = set(self.chain.bones)
        for target in self.settings.targets:
            for obj in (target.object, getattr(target, "second_object", None)):
                if target.enabled and obj is not None and _depends_on(obj, self.armature, chain_bones):
                    return f"target '{obj.name}' moves with the chain"
        if _depends_on(self.chain.camera.parent, self.armature, set()):
            return "the eye camera's parent depends on the chain"
        for camera in self.chain.cameras:
            if any(not c.mute for c in camera.constraints) or camera_moves(camera):
                return f"the eye camera '{camera.name}' moves on its bone"     # the model keeps its offset fixed
        animated = animated_paths(self.armature)
        for between in carriers(self.armature, self.chain):
            for name in between:
                if any(path.startswith(bone_path(name)) for path in animated) \
                        or any(not c.mute for c in self.armature.pose.bones[name].constraints):
                    return f"bone '{name}', which carries an eye, moves"      # the model keeps its pose
        moves_root = any(d.kind == "LOCATION" for d in self.chain.dofs)
        for index, name in enumerate(self.chain.bones):
            for channel in ("location", "scale"):
                if bone_path(name, channel) in animated and not (channel == "location" and index == 0 and moves_root):
                    return f"the {channel} of bone '{name}' is animated"     # the model keeps them fixed
        return None

    def read_state(self):
        return ChainState.read(self.chain)

    def reset_motion(self):
        """Forget the target's motion, the gaze shift under way and the reach the steps grew (another
        target, a jump in time)."""
        if self.motion is not None:
            self.motion.reset()
        self.shift.reset()
        self.reach_growth = 1.0

    def _human_gaze(self, error, q, dt):
        """(error, law, recentring velocity) of the human gaze: the error against the shift's reference,
        tracked in one frame while the shift is under way (``servo/gaze_shift.py``); the eye's
        recentring once it has landed (``servo/recentre.py``). The paper's gaze: (error, law, None)."""
        law, centring = self.law, None
        if self.human and dt <= HUMAN_LONGEST_FRAME:
            under_way = self.shift.start_error is None or self.shift.active
            error = self.shift.reference(error, dt, max(1, error.size // 2))
            if under_way:
                law = self._tracking.get(dt)
                if law is None:                 # in one frame; GRADIENT's term (eq. 8) scales with the gain: not with this one
                    tracking = max(self.law.gain, 1.0 / dt)
                    law = self._tracking[dt] = replace(self.law, gain=tracking,
                                                       alpha=self.law.alpha * effective_gain(self.law.gain, dt) / tracking)
            if self._recentres and not under_way:                        # once the eye has landed
                centring = recentre_velocity(q, self.eye_centre, self.eye_mask, effective_gain(self.recentre_rate, dt))
        return error, law, centring

    def check_frames(self, depsgraph):
        """``chain.check_even_scale`` on the depsgraph's chain (the own kinematics call it once, when
        they are made: they keep the bones' scales; the depsgraph path every step)."""
        check_even_scale(self.chain, self.chain.armature.evaluated_get(depsgraph),
                         [camera.evaluated_get(depsgraph) for camera in self.chain.cameras])

    def ensure_model(self, depsgraph):
        """The ``ChainModel`` (built from the depsgraph on first use), its root's frame read from the
        depsgraph unless it is fixed (``static_root``)."""
        if self.model is None:
            self.check_frames(depsgraph)
            armature_world, matrices, _, locations, scales, parent_matrix = evaluated_chain(self.chain, depsgraph)
            self.model = ChainModel(self.chain, armature_world, parent_matrix, matrices,
                                    evaluated_cameras(self.chain, depsgraph), locations, scales)
        if not self.static_root:
            seen = self.root_seen(depsgraph)
            if seen is not None:
                self._root_seen = tuple(None if m is None else m.copy() for m in seen)
                self.model.update_root(*evaluated_root(self.chain, depsgraph))
        return self.model

    def root_seen(self, depsgraph):
        """None when the depsgraph shows the chain's root (the armature's world matrix, the root's parent
        pose) as the model was last given it, else what it shows (mathutils matrices)."""
        armature = self.chain.armature.evaluated_get(depsgraph)
        parent = armature.pose.bones[self.chain.bones[0]].parent
        seen = (armature.matrix_world, parent.matrix if parent is not None else None)
        last = self._root_seen
        if last is None or seen[0] != last[0] or seen[1] != last[1]:     # (mathutils: no arrays when unchanged)
            return seen
        return None

    def _viewing(self, state, depsgraph, use_model):
        """``_views`` as a generator: on the own kinematics, it asks its driver for them (``JacobianRequest``:
        a crowd's, stacked; so every rig of a crowd asks for its law's step in the same round) and returns
        what it is sent."""
        if use_model:
            return (yield JacobianRequest(self.ensure_model(depsgraph), state))
        return self._views(state, depsgraph)

    def _views(self, state, depsgraph):
        """Per eye camera: (J, R_wc, origin), through the depsgraph (which shows ``state``); on the own
        kinematics they come from ``JacobianRequest.alone`` or a crowd's stacked calls."""
        self.check_frames(depsgraph)
        armature_world, matrices, _, locations, scales, _ = evaluated_chain(self.chain, depsgraph)
        return [chain_jacobian(self.chain, state, armature_world, matrices, world, locations, scales, eye)
                for eye, world in enumerate(evaluated_cameras(self.chain, depsgraph))]

    def _seen(self, primitives, views, with_readings, update_wide=True):
        """Per eye: the ``TaskReading`` of ``primitives`` from that eye (its out-of-view set kept up to
        date unless ``update_wide`` is False: a measure)."""
        return [tasks_for_camera(primitives, R_wc, origin, intrinsics, with_readings and eye == 0, wide=wide,
                                 update_wide=update_wide)
                for eye, ((_, R_wc, origin), intrinsics, wide) in enumerate(zip(views, self.eye_intrinsics, self.wides))]

    def _reported(self, readings):
        """(error, labels) of every eye's task stacked (one eye: its task's)."""
        if len(readings) == 1:
            return readings[0].task.error, readings[0].task.labels
        return (np.concatenate([r.task.error for r in readings]),
                tuple(side + label for side, r in zip(self.sides, readings) for label in r.task.labels))

    def step(self, state, depsgraph, dt, use_model=False, with_readings=False, motion_q=None, select=None, rest_q=None,
             primitives=None, measure_after=False, measuring=False):
        """One servo step from ``state`` at the scene's current (evaluated) frame (``stepping``, its law's
        steps taken by ``servo_step`` as it asks for them): a ``StepOutcome``."""
        return run_step(self.stepping(state, depsgraph, dt, use_model, with_readings, motion_q, select, rest_q,
                                      primitives, measure_after, measuring))

    def stepping(self, state, depsgraph, dt, use_model=False, with_readings=False, motion_q=None, select=None,
                 rest_q=None, primitives=None, measure_after=False, measuring=False):
        """One servo step from ``state`` at the scene's current (evaluated) frame, as a generator: it
        yields each step of the law it needs (``servo_step``'s positional arguments), is sent its
        ``StepResult`` (or thrown its ``ServoError``) and returns the ``StepOutcome``. ``run_step`` takes
        one rig's steps of the law as they come, ``run_steps`` many rigs' at once (a crowd: ``servo/batch.py``).

        With ``use_model`` the chain's matrices come from ``ChainModel`` (built on first
        use from the depsgraph); otherwise the depsgraph must already show ``state``.
        ``dt`` 0 measures only (no motion). ``with_readings`` adds per-target view fractions.
        ``motion_q``: the joint coordinates the moving-target estimate sees as the servo's own
        motion (over a base motion: the layer's offsets, so the base counts as a disturbance).
        ``select(primitives, R_wc, origin)``: the targets to servo on now (a behaviour, e.g.
        ``behavior.Perception``); when it returns none the chain goes back toward ``rest_q``.
        ``primitives``: the targets already placed at this frame (``TargetReader.along``), else they
        are placed from the depsgraph's evaluated matrices.
        ``measure_after``: measure the error with the new state (``StepOutcome.after``; without
        ``use_model`` the new pose is written and the depsgraph updated) and correct the step's
        second-order drift by it (``servo/corrector.py``). ``measuring`` (with ``dt`` 0): a measure
        that leaves the out-of-view sets as they are.
        """
        views = yield from self._viewing(state, depsgraph, use_model)
        J, R_wc, origin = views[0]
        if primitives is None:
            reader = self.reader or TargetReader(self.settings, self.intrinsics, self.spheres)
            primitives = reader.at(evaluated_world(depsgraph))
        if select is not None and dt > 0.0:
            primitives = select(primitives, R_wc, origin)
            chosen = tuple(p.index for p in primitives)
            if chosen != self._chosen:                # another target: its motion is not the last one's
                self._chosen = chosen
                self.reset_motion()
            if not primitives:
                return self._rest_step(state, dt, rest_q)
        readings = self._seen(primitives, views, with_readings, update_wide=not measuring)
        reading = readings[0]
        reported, labels = self._reported(readings)
        if dt <= 0.0:
            return StepOutcome(state, reported, labels, reading.targets, None, primitives)
        q = state.q
        wide = any(self.wides)
        # while a target is out of either eye's view, the first eye alone turns the chain round to it
        used = range(1 if wide else len(readings))
        errors, rows = [], []
        walk = None
        for eye in used:
            J_eye, R_eye, origin_eye = views[eye]
            error, interaction, moved = self._two_phase(readings[eye], primitives, J_eye, R_eye, origin_eye, eye == 0)
            if eye == 0:
                walk = moved
            errors.append(error)
            rows.append(interaction.dot(J_eye))
        error, H = (errors[0], rows[0]) if len(errors) == 1 else (np.concatenate(errors), np.vstack(rows))
        # the task as measured, for the drift's correction: its rows all in the law (no walk, no eye out of view)
        task_rows = (error, H) if walk is None and not wide and error.size == reported.size else None
        own = q if motion_q is None else motion_q
        velocity = self.motion.update(error, H, own, dt) if self.motion is not None else None
        human = self.human and dt <= HUMAN_LONGEST_FRAME
        if wide:        # a target out of view: turn round to it by the plain law; the human shift once it is in view
            error = _bounded_out_of_view(errors[0], readings[0].rows, primitives, self.wides[0])
            self.shift.reset()
            law, centring, human = self.law, None, False
            if len(readings) > 1:          # the other eye looks where the first looks meanwhile
                try:
                    parallel, rows_parallel = parallel_task(views[0][1], views[0][0], views[1][1], views[1][0])
                except ServoError as exc:
                    raise RigError(str(exc)) from None
                error, H = np.concatenate((error, parallel)), np.vstack((H, rows_parallel))
                if velocity is not None:
                    velocity = np.concatenate((velocity, np.zeros(2)))
        else:
            error, law, centring = self._human_gaze(error, q, dt)
        # the eye leads while a shift is under way; then the whole chain's weights hold the gaze (an eye
        # that landed at its limit leaves the trunk to finish, which the leading weights hold back)
        weights = self.leading_weights if human and self.shift.active else self.weights
        if human and len(primitives) == 1 and primitives[0].kind in ROLL_FREE:
            for eye in used:
                error, H, velocity = _with_torsion(error, H, velocity, views[eye][1], views[eye][0])
        if self.reach_growth != 1.0:
            law = self._reach_grown(law)
        try:
            result = yield (H, error, q, dt, self.limits, law, weights, velocity, walk, self.reach_weights, centring,
                            self.eye_mask)
            if centring is not None and result.task_scale < 1.0:    # the limits leave no room to recentre:
                result = yield (H, error, q, dt, self.limits, law, weights, velocity, walk, self.reach_weights)   # the gaze first
        except ServoError as exc:
            raise RigError(str(exc)) from None
        result = self._within_bone_turn(result, dt)
        new_state = state.copy()
        new_state.q = q + result.velocity * dt
        after = None
        if measure_after:
            measure = self._measurer(depsgraph, use_model, primitives)
            after = measure(new_state)
            if task_rows is not None:
                result, new_state, after = self._corrected(task_rows, result, state, new_state, after, measure, dt, weights,
                                                           writes_pose=not use_model)
            else:                        # (a walk, an eye out of view: a step not weighed grows nothing)
                self.reach_growth = 1.0
        return StepOutcome(new_state, reported, labels, reading.targets, result, primitives, after)

    def _measurer(self, depsgraph, use_model, primitives):
        """f(state) -> the error seen with ``state``: by the own kinematics, the targets as read; else
        through Blender (the pose written, the depsgraph updated, the targets read again)."""
        if use_model:
            return lambda state: self.measure_with_model(state, primitives)

        chosen = {p.index for p in primitives}

        def through_blender(state):
            state.write()
            depsgraph.update()
            reader = self.reader or TargetReader(self.settings, self.intrinsics, self.spheres)
            placed = [p for p in reader.at(evaluated_world(depsgraph)) if p.index in chosen]   # (those servoed on)
            return self.step(state, depsgraph, 0.0, primitives=placed, measuring=True).error
        return through_blender

    def _corrected(self, task_rows, result, state, new_state, after, measure, dt, weights, writes_pose=False):
        """(result, state, error after) of the step, its second-order drift corrected when it is more
        than ``corrector.DRIFT_SHARE`` of the error (``servo/corrector.py``), if that brings the error
        after it down."""
        error, H = task_rows
        if after.size != error.size:
            self.reach_growth = 1.0
            return result, new_state, after
        residual = drift(error, H, result.velocity, dt, after)
        # (a step the limits scaled gains nothing from a longer reach: its weak part would only scale it more)
        self.reach_growth = next_reach_growth(self.reach_growth, result.held_back if result.task_scale == 1.0 else 0.0,
                                              error, after, residual)
        if not needs_correction(error, residual):
            return result, new_state, after
        q = state.q
        lower, upper = velocity_bounds(q, self.limits, dt)
        velocity = corrected_velocity(H, residual, result.velocity, dt, lower, upper, np.sqrt(weights))
        corrected_result = self._within_bone_turn(result._replace(velocity=velocity), dt)
        corrected = state.copy()
        corrected.q = q + corrected_result.velocity * dt
        measured = measure(corrected)
        if float(measured.dot(measured)) >= float(after.dot(after)):
            if writes_pose:                     # through Blender: the pose it shows is the step's again
                measure(new_state)
            return result, new_state, after
        return corrected_result, corrected, measured

    def _reach_grown(self, law):
        """``law`` with its ``weak_reach`` times ``reach_growth`` (made once per law and growth)."""
        key = (id(law), self.reach_growth)
        grown = self._reaching.get(key)
        if grown is None:
            if len(self._reaching) > 32:
                self._reaching.clear()
            grown = self._reaching[key] = (law, replace(law, weak_reach=law.weak_reach * self.reach_growth))
        return grown[1]

    def _within_bone_turn(self, result, dt):
        """The step scaled as a whole (its direction kept; inside the limits, since q is) so that no
        bone turns more than MAX_BONE_TURN in it: each axis keeps its own speed limit, but two or
        three axes of one bone at theirs turned a head 34 degrees in a frame (a target behind)."""
        velocity = result.velocity
        speeds = np.abs(velocity)
        fastest = float(_largest(speeds))
        if fastest * dt * 3.0 <= MAX_BONE_TURN:
            return result
        # a bone's turn is at most the sum of its axes' angles (each axis a rotation composed after the other)
        largest = float(_largest(speeds.dot(self._bone_turns))) * dt     # each bone's axes' angles summed
        if largest <= MAX_BONE_TURN:
            return result
        scale = MAX_BONE_TURN / largest
        return result._replace(velocity=velocity * scale, task_scale=result.task_scale * scale)

    def _rest_step(self, state, dt, rest_q):
        """No target to look at: back toward ``rest_q`` as exp(-gain t), within the speed limits."""
        new_state = state.copy()
        if rest_q is not None:
            q = state.q
            move = (np.asarray(rest_q) - q) * min(1.0, self.law.gain * dt)
            bound = self.limits.max_velocity * dt
            new_state.q = q + np.clip(move, -bound, bound)
        self.reset_motion()
        return StepOutcome(new_state, np.zeros(0), (), [], None, [])

    def _two_phase(self, reading, primitives, J, R_wc, origin, update=True):
        """The rows the law uses and the approach velocity (``servo/approach.py``).

        With the root's translations free and a sphere target, the sphere's size row is left
        out while the eye walks toward it (FOCUS); the error reported stays the complete one.
        ``update`` False (the second eye): the rows of the phase the first eye's approach is in.
        """
        task = reading.task
        if self.translation_columns.size == 0 or self.settings.approach != "TWO_PHASE":
            return task.error, task.interaction, None
        sphere = next((i for i, p in enumerate(primitives) if p.kind == "SPHERE"), None)
        if sphere is None:
            return task.error, task.interaction, None
        p = primitives[sphere]
        if not update:                  # the second eye: the first eye's phase
            return _without_size_row(task, reading.rows[sphere]) if self.phase != "COMPLETE" else \
                (task.error, task.interaction, None)
        try:
            goal = viewing_distance(p.radius, p.desired_size)
            self.approach = approach_step(self.phase, J, R_wc, origin, p.points[0], goal, self.translation_columns,
                                          self.settings.walk_speed, self.settings.gain)
        except ServoError as exc:
            raise RigError(f"{p.label}: {exc}") from None
        self.phase = self.approach.phase
        if self.phase == "COMPLETE":
            return task.error, task.interaction, None
        error, interaction, _ = _without_size_row(task, reading.rows[sphere])
        return error, interaction, self.approach.velocity

    def measure_with_model(self, state, primitives):
        """The error seen with ``state`` by the own kinematics, the targets as already read (every
        eye's, stacked)."""
        errors = []
        for eye, (intrinsics, wide) in enumerate(zip(self.eye_intrinsics, self.wides)):
            R_wc, origin = self.model.camera_pose(state, eye)
            errors.append(tasks_for_camera(primitives, R_wc, origin, intrinsics, False, with_interaction=False,
                                           wide=wide, update_wide=False).task.error)
        return errors[0] if len(errors) == 1 else np.concatenate(errors)
