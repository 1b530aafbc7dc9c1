"""Bake: step the servo over a frame range and key every chain channel each frame.

With ``layer`` the chain moves over the motion it already has (a walk, a BVH clip): the
servo integrates offsets on top of the base pose of every frame, and the keys go to the gaze
layer (``layer.py``: an NLA track above the base action), never into the base action.

The chain's state stays in arrays during the bake; where the servo may use its own
forward kinematics (``RigSession.model_blocker``), only the scene's other animation is
evaluated per frame (the armature is not re-evaluated), otherwise the pose is written
and the depsgraph updated each frame. When moreover the targets move only by their own
F-Curves and the chain's root and eye camera are not animated, the bake does not change
frame at all: the targets' world matrices over the range come from ``trajectory.py``
(``frame_reason`` says why not, when it does change frame). Every frame, whatever the
targets, is one general step (``RigSession.step``, ``servo.law.servo_step``). Keys are written once at the
end, in bulk, and only replace the chain's keys inside the range
(``keys.replace_channel_keys``); they are marked as generated keys. The image error is keyed
as custom properties (``live.py``).
"""

import weakref

import numpy as np
from mathutils import Matrix

from .chain import build_chain
from ..servo import convergence
from .errors import RigError
from .keys import remove_keys, replace_channel_keys, replace_keys
from .layer import key_totals, layer_keys_target, remove_layer_keys
from .live import ERROR_PROPERTY, baking, write_error_properties
from .paths import bone_path, property_path
from .pose import PoseSnapshot, channel_table, rotation_data_path
from .session import RigSession, frame_time_step
from .trajectory import CHECK_TOLERANCE, Trajectory
from .walk import MIN_REACH, leg_bones, leg_reach, step_feet, user_leg_keys, walk_bones

#: Passive perception: keyed each frame with the index of the target looked at (-1: at rest).
ACTIVE_PROPERTY = "eye_servo_active"


class Bake:
    """A bake in progress: ``advance`` until ``done``, then ``finish`` (or ``cancel``).

    ``exact`` takes the depsgraph path even where the chain's own kinematics would do. ``frame_set(frame)``
    changes the scene to a frame of the range (default ``scene.frame_set``; the operator's skips the
    add-on's own live handler when no other rig is live: ``handlers.frame_set_unserved``).
    """

    def __init__(self, scene, armature, frame_start, frame_end, depsgraph_of, exact=False, layer=False, frame_set=None):
        if frame_end < frame_start:
            raise RigError(f"the bake range is empty (start {frame_start} is after end {frame_end})")
        self.scene = scene
        self.armature = armature
        self._frame_set = frame_set or scene.frame_set     # how a frame of the range is changed to
        self._unmute = None
        baking.add(armature.as_pointer())    # the live handler keeps off this rig from now (the checks change frame)
        # a bake dropped unfinished (a script's) gives the rig back to the live handler when it goes
        self._finalizer = weakref.finalize(self, baking.discard, armature.as_pointer())
        try:
            self._prepare(frame_start, frame_end, depsgraph_of, exact, layer)
        except BaseException:
            self._release()
            raise

    def _prepare(self, frame_start, frame_end, depsgraph_of, exact, layer):
        scene, armature = self.scene, self.armature
        self.depsgraph_of = depsgraph_of          # () -> the evaluated depsgraph
        self.session = RigSession(armature, scene)
        self.pose_before = PoseSnapshot(armature, self.session.chain.bones)   # what a cancel puts back
        self.frames = list(range(frame_start, frame_end + 1))
        self.original_frame = scene.frame_current
        self.blocker = "asked for the exact path" if exact else self.session.model_blocker()
        self.trajectory = None            # the targets' world matrices over the range (no frame changes)
        self.placed = None                # with it, the targets placed at each frame (``TargetReader.along``)
        self._set_frame = None            # the frame the last guard's frame changes came back to
        self.frame_reason = None          # why the bake changes frame every frame, if it does
        if self.use_model:
            self.session.freeze_targets()
            if not layer:
                self._plan_without_frame_changes(depsgraph_of())
        self.dt = frame_time_step(scene) / max(1, scene.frame_step)
        self.position = 0
        self.eulers, self.locations = [], []    # the chain's q at every baked frame
        self.prior = None                        # the chain's channels before the bake (continuity)
        self.errors = []
        self.labels = None
        self.state = None
        self.layer = layer
        self.walk = None
        if armature.eye_servo.use_root_translation and not layer:
            # a leg set wrong, or legs with keys of their own in the range, are refused before anything changes
            conflict = user_leg_keys(armature, armature.eye_servo, frame_start, frame_end)
            legs = leg_bones(armature, armature.eye_servo)
            if legs is not None and leg_reach(armature, legs) < MIN_REACH:
                raise RigError(f"the legs are straight at rest (a foot reaches {leg_reach(armature, legs) * 100:.1f} cm "
                               "forward): bend the knees a little in the rest pose so the feet can step, or clear the legs")
            if conflict:
                raise RigError(f"the walk would replace the leg keys of {conflict}: clear the leg bones in the "
                               "Walk panel, or move those keys out of the bake range")
        self.offsets = None            # layer mode: q minus the base q of the frame
        self.perception = None         # passive perception: which target the eye servos now
        self.rest_q = None
        self.active_rows = []
        if armature.eye_servo.behavior.enabled:
            from .behavior import Perception
            # a bake starts the behaviour afresh; the rig's stored state changes only when it finishes
            self.perception = Perception(armature.eye_servo, self.session.intrinsics, self.dt, fresh=True)
        if layer:
            from .layer import gaze_muted
            self._unmute = gaze_muted(armature)      # the bake reads the base motion alone
            self._unmute.__enter__()

    def _plan_without_frame_changes(self, depsgraph):
        """On the own kinematics, the frame changes only move the targets: when their motion (and
        the chain's root) follows from their own F-Curves, compute it for the whole range now."""
        self.frame_reason = self.session.frame_free_blocker(self.scene)
        if self.frame_reason:
            return
        trajectory, self.frame_reason = Trajectory.build(self.session.reader.objects, self.frames, depsgraph)
        # the chain's root (and the trajectory, if any) against Blender's own evaluation at two frames
        root_reason, trajectory_reason = self._disagreement(trajectory)
        if root_reason:
            self.frame_reason = root_reason
            return
        self.session.static_root = True        # the root's frame is read once, even when the frame changes
        if trajectory is None:
            return
        self.frame_reason = trajectory_reason
        if trajectory_reason is None:
            self.trajectory = trajectory
            self.placed = self.session.reader.along(trajectory.worlds)     # the targets at every frame, read once

    def _disagreement(self, trajectory):
        """Blender's own evaluation at the range's middle and last frames against the root's frame and the
        eye camera's offset at the current frame, and against the trajectory (None: none): the last guard
        against a motion the rules of ``trajectory.unsupported`` and ``RigSession.root_motion`` do not
        foresee. (why the root moves, why the trajectory is wrong): each None when they agree."""
        scene, chain = self.scene, self.session.chain

        def frame_of_chain():
            depsgraph = self.depsgraph_of()
            armature = chain.armature.evaluated_get(depsgraph)
            bones = armature.pose.bones
            parent = bones[chain.bones[0]].parent
            offsets = []
            for eye, camera in zip(chain.eyes, chain.cameras):
                eye_world = armature.matrix_world @ bones[chain.bones[eye]].matrix
                offsets.extend(eye_world.inverted_safe() @ camera.evaluated_get(depsgraph).matrix_world)
            return np.array([*armature.matrix_world, *(parent.matrix if parent is not None else Matrix.Identity(4)),
                             *offsets])

        def differs(ours, theirs):
            return float(np.abs(ours - theirs).max()) > CHECK_TOLERANCE * (1.0 + float(np.abs(theirs).max()))

        start = frame_of_chain()
        frame_now = scene.frame_current
        moved = None
        try:
            for frame in sorted({self.frames[len(self.frames) // 2], self.frames[-1]} - {frame_now}):
                scene.frame_set(frame)
                if differs(start, frame_of_chain()):
                    return f"the chain's root or the eye camera moves with the frame (at frame {frame})", None
                if trajectory is None or moved is not None:
                    continue
                depsgraph = self.depsgraph_of()
                for obj in self.session.reader.objects:
                    if differs(trajectory.world(obj, frame), np.array(obj.evaluated_get(depsgraph).matrix_world)):
                        moved = f"'{obj.name}' moves otherwise than its F-Curves say (at frame {frame})"
                        break
        finally:
            scene.frame_set(frame_now)
            self._set_frame = frame_now
        return None, moved

    @property
    def use_model(self):
        return self.blocker is None

    @property
    def done(self):
        return self.position >= len(self.frames)

    @property
    def progress(self):
        return self.position / len(self.frames)

    def _check_labels(self, frame, labels):
        if self.perception is not None:
            self.labels = ("gaze",)                        # the active target changes: one row, its error
        elif self.labels is None:
            self.labels = labels
        elif labels != self.labels:
            raise RigError(f"the targets changed during the bake at frame {frame}")

    def _behavior_error(self, error):
        """Passive perception keys the error the behaviour sees (view fractions, the target looked at,
        before the frame's step; 0 at rest) and which target it is."""
        if self.perception is None:
            return error
        active = self.perception.active if self.position > 0 else None
        self.active_rows.append(-1 if active is None else active)
        seen = self.perception.errors[active] if active is not None else None
        return np.array([seen if seen is not None else 0.0])

    def _measure_after(self, state, primitives):
        """The error seen at this frame with ``state`` (what the frame will show)."""
        if not primitives:
            return np.zeros(0)                             # resting (passive perception): nothing to see
        if self.use_model:
            return self.session.measure_with_model(state, primitives)
        state.write()
        self.depsgraph_of().update()
        return self.session.step(state, self.depsgraph_of(), 0.0).error

    def advance(self):
        """Servo one frame of the range.

        Over a base motion (``layer``) the pose is the base pose of this frame plus the
        offsets integrated so far, and the moving-target estimate sees only the offsets.
        """
        frame = self.frames[self.position]
        # without a trajectory every frame is changed to; with one only the first (the servo then
        # reads nothing from the depsgraph: the targets come from the trajectory, the root is fixed)
        changes_frame = self.trajectory is None or self.position == 0
        if changes_frame and not (self.position == 0 and self._set_frame == frame == self.scene.frame_current):
            self._frame_set(frame)             # (not again when the last guard has just come back to it)
        self._set_frame = None
        depsgraph = self.depsgraph_of() if changes_frame else None
        placed = self.placed[self.position] if self.trajectory is not None else None
        base = self.session.read_state() if self.layer else None      # the base motion's pose here
        if self.state is None:                                         # the first frame only measures
            state = base.copy() if self.layer else self.session.read_state()
            self.rest_q = state.q.copy()           # passive perception rests in the starting pose
            self.offsets = np.zeros(state.q.size)
            outcome = self.session.step(state, depsgraph, 0.0, use_model=self.use_model)
            error = outcome.error
        else:
            if self.layer:
                state = base.copy()
                state.q = base.q + self.offsets
                rest_q, motion_q = base.q, self.offsets
            else:
                state, rest_q, motion_q = self.state, self.rest_q, None
            if not self.use_model:
                state.write()
                depsgraph.update()
            outcome = self.session.step(state, depsgraph, self.dt, use_model=self.use_model, motion_q=motion_q,
                                        select=self.perception, rest_q=rest_q, primitives=placed, measure_after=True)
            state = outcome.state
            if self.layer:
                self.offsets = state.q - base.q
            error = outcome.after if outcome.after is not None else self._measure_after(state, outcome.primitives)
        self._check_labels(frame, outcome.labels)
        self.errors.append(self._behavior_error(error))
        self.state = state
        self._record(state)
        self.position += 1

    def _record(self, state):
        if self.prior is None:
            self.prior = state.channels()
        self.eulers.append(state.euler.copy())
        self.locations.append(state.location.copy())

    def _channels(self):
        """(paths, values (frames, columns), group names) of every chain channel over the baked frames."""
        paths, columns = channel_table(self.session.chain, np.array(self.eulers), np.array(self.locations), self.prior)
        names = (self.session.chain.bones + [self.session.chain.bones[0]])[:len(paths)]
        return paths, columns, names

    def _finish_layered(self, frames):
        self._unmute_layer()
        paths, columns, names = self._channels()
        layer, _ = key_totals(self.armature, paths, frames, np.hstack(columns), group_names=names)
        write_error_properties(layer_keys_target(layer), frames, np.array(self.errors), self.labels, owner=self.armature)
        self._key_active(layer_keys_target(layer), frames)

    def _key_active(self, target, frames):
        """Passive perception: save the machine's state on the rig, key which target was looked at."""
        if self.perception is None:
            return
        self.perception.save()
        self.armature[ACTIVE_PROPERTY] = int(self.active_rows[-1])
        replace_keys(target, property_path(ACTIVE_PROPERTY), 0, frames, np.array(self.active_rows, dtype=float),
                     group_name="Eye Servo error", interpolation="CONSTANT")

    def _unmute_layer(self):
        if self._unmute is not None:
            self._unmute.__exit__(None, None, None)
            self._unmute = None

    def _release(self):
        """Undo what the bake holds while it runs (the muted gaze track, the live handler's exclusion)."""
        self._unmute_layer()
        self._finalizer.detach()
        baking.discard(self.armature.as_pointer())

    def verdict(self):
        """``servo.convergence.verdict`` of the frames baked so far: (kind, plain message). Passive
        perception looks from target to target by design: always OK."""
        if self.perception is not None:
            return convergence.OK, ""
        return convergence.verdict(self._error_norms())

    def _error_norms(self):
        """The image error's norm at every baked frame (one numpy call when, as the labels check
        ensures, every frame has the same rows)."""
        if len({e.size for e in self.errors}) == 1:
            return np.sqrt(np.einsum("ij,ij->i", *(np.array(self.errors),) * 2)).tolist()
        return [float(np.linalg.norm(e)) for e in self.errors]

    def finish(self):
        """Write the keys of the whole range and go back to the frame the bake started from."""
        try:
            self._finish()
            if self.errors:                          # the Status shows the last baked frame's error
                self.armature.eye_servo.error_norm = float(np.linalg.norm(self.errors[-1]))
        finally:
            self._release()
            self.scene.frame_set(self.original_frame)

    def _finish(self):
        frames = np.array(self.frames[:self.position], dtype=float)
        if self.layer:
            self._finish_layered(frames)
            return
        replace_channel_keys(self.armature, [(path, index, values[:, index], name) for path, values, name
                                             in zip(*self._channels()) for index in range(values.shape[1])], frames)
        write_error_properties(self.armature, frames, np.array(self.errors), self.labels)
        self._key_active(self.armature, frames)
        self.state.write()
        if self.session.translation_columns.size and self.armature.eye_servo.use_root_translation:
            # (not over a base motion: there the feet are the base motion's)
            self.walk = step_feet(self.scene, self.armature, frames)     # None when no legs are set

    def cancel(self):
        """Give everything back as it was: no key changed, the pose the bake wrote undone."""
        self._release()
        self.pose_before.restore()
        self.scene.frame_set(self.original_frame)


def clear_baked_keys(armature, frame_start, frame_end):
    """Remove the generated keys of the chain's channels and of the error properties in the range,
    in the armature's action and in its gaze layer (which goes when it is left empty)."""
    chain = build_chain(armature, armature.eye_servo)
    removed = 0
    paths = []
    for name, mode in zip(chain.bones, chain.rotation_modes):
        path = bone_path(name, rotation_data_path(mode))
        paths.append(path)
        for index in range(4 if mode in ("QUATERNION", "AXIS_ANGLE") else 3):
            removed += remove_keys(armature, path, index, frame_start, frame_end)
        paths.append(bone_path(name, "location"))
        for index in range(3):
            removed += remove_keys(armature, bone_path(name, "location"), index, frame_start, frame_end)
    properties = [property_path(k) for k in armature.keys() if k.startswith(ERROR_PROPERTY) or k == ACTIVE_PROPERTY]
    for prop in properties:
        removed += remove_keys(armature, prop, 0, frame_start, frame_end)
    removed += remove_layer_keys(armature, paths + properties, frame_start, frame_end)
    try:
        legs = leg_bones(armature, armature.eye_servo) or ()
    except RigError:
        legs = ()
    for name in walk_bones(armature, legs):
        mode = armature.pose.bones[name].rotation_mode
        for index in range(4 if mode in ("QUATERNION", "AXIS_ANGLE") else 3):
            removed += remove_keys(armature, bone_path(name, rotation_data_path(mode)), index, frame_start, frame_end)
    return removed
