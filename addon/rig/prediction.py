"""A live rig served before Blender evaluates the frame: one evaluation a played frame, not two.

A live rig servoed in ``frame_change_post`` makes Blender evaluate every played frame twice: once
for the frame, once more for the pose the servo wrote then. When nothing the step reads needs the
first evaluation, the step can run in ``frame_change_pre`` instead and Blender evaluates the frame
once, with the new pose in it. That holds when:

* the chain runs on its own kinematics (``ChainModel``) and its root and eye camera never move
  (``RigSession.root_motion``), and no animation drives the chain's own channels (it would replace
  the pose written before the frame is evaluated);
* every target moves by its own F-Curves alone (``trajectory.py``): its place at the coming frame
  is then computed from them, as a bake computes it, over the scene's frame range once;
* nothing else may move things on a frame change (no other add-on's frame handlers, no time
  remapping), and the rig neither records keys nor runs passive perception (their state is the
  post handler's).

The prediction is checked once the frame is evaluated (``Prediction.holds``, from
``frame_change_post``): every target's world matrix against Blender's, within
``trajectory.CHECK_TOLERANCE`` relative to its distance from the origin, the chain's root and the
eye camera. When they differ (a key edited during playback, a motion the rules did not foresee),
the live handler puts the pose back as it was before the step and serves that rig after the
evaluation from then on.
"""

import itertools

import numpy as np
from mathutils import Matrix, Vector

from .paths import bone_path
from .session import animated_paths
from .trajectory import CHECK_TOLERANCE, Trajectory


def scene_frames(scene):
    """The frames playback loops over: the preview range when it is on, else the scene's."""
    if scene.use_preview_range:
        return range(scene.frame_preview_start, scene.frame_preview_end + 1)
    return range(scene.frame_start, scene.frame_end + 1)


def prediction_blocker(session, scene):
    """None when the rig's inputs at the coming frame follow without evaluating it (but for its
    targets' F-Curves, which ``Prediction.build`` tries), else why not."""
    settings = session.settings
    if settings.record:
        return "it records keys"
    if settings.behavior.enabled:
        return "passive perception is on"
    reason = session.model_blocker()
    if reason:
        return reason
    reason = session.frame_free_blocker(scene)
    if reason:
        return reason
    animated = animated_paths(session.armature)
    for name in session.chain.bones:
        prefix = bone_path(name)
        if any(path.startswith(prefix) for path in animated):
            return f"bone '{name}' of the chain is animated"
    return None


class Prediction:
    """The targets of one live rig at every frame of the scene's range, placed from their F-Curves."""

    def __init__(self, trajectory, placed, objects):
        self.trajectory = trajectory
        self.objects = objects
        self._placed = dict(zip(trajectory.frames, placed))
        self._tolerances = {}

    @classmethod
    def build(cls, session, scene, depsgraph, seen=None):
        """(Prediction, None), or (None, why the rig is served after the evaluation). ``depsgraph``
        shows the scene at its current frame (the check of the computed places). ``seen``: the dict
        ``holds`` takes, kept by the caller for this evaluation: the rigs of a crowd that start
        together, looking at the same targets, share one trajectory (and so one check of it)."""
        reason = prediction_blocker(session, scene)
        if reason:
            return None, reason
        frames = scene_frames(scene)
        if not len(frames):
            return None, "the scene's frame range is empty"
        reader = session.reader
        key = (Trajectory, tuple(obj.name_full for obj in reader.objects), frames.start, frames.stop)
        found = None if seen is None else seen.get(key)
        if found is None:
            found = Trajectory.build(reader.objects, list(frames), depsgraph)
            if seen is not None:
                seen[key] = found
        trajectory, reason = found
        if reason:
            return None, reason
        session.ensure_model(depsgraph)          # the chain's model and its root as seen now (the steps before evaluation)
        return cls(trajectory, reader.along(trajectory.worlds), reader.objects), None

    def placed_at(self, frame):
        """The targets as placed at ``frame`` (``TargetReader.at``'s primitives), or None outside the range."""
        return self._placed.get(frame)

    def holds(self, depsgraph, frame, session, state, seen=None):
        """True when Blender's evaluation of ``frame`` shows the targets where they were predicted, the
        chain's root where the model has it and each eye camera where the model puts it for ``state`` (an
        animation the chain was given while playing would have replaced the pose written before).

        ``seen``: a dict the caller keeps for one evaluation, in which the targets' evaluated matrices
        are kept (a crowd looking at one ball reads it once), and whether they are where a trajectory
        has them (the rigs that share it: checked once); the caller empties it when it has the depsgraph
        evaluated again."""
        for index, obj in enumerate(self.objects):
            verdict_key = (self.trajectory, index)         # (the trajectory's objects, in its order: no name read)
            verdict = None if seen is None else seen.get(verdict_key)
            if verdict is None:
                world = None if seen is None else seen.get(obj.name_full)
                if world is None:
                    world = np.array(obj.evaluated_get(depsgraph).matrix_world)
                    if seen is not None:
                        seen[obj.name_full] = world
                # (relative to the distance from the origin: Blender's matrices are single precision; NaN fails)
                verdict = float(np.abs(world - self.trajectory.world(obj, frame)).max()) <= self._tolerance(obj, frame)
                if seen is not None:
                    seen[verdict_key] = verdict
            if not verdict:
                return False
        if session.root_seen(depsgraph) is not None:
            return False
        # every eye: the origins, then the axes with their scale taken out, as ``camera_frame``; against the
        # camera of the views a crowd's stacked kinematics computed for this pose, or the model's (mathutils)
        stacked = session.model.camera_at(state)
        for eye, camera in enumerate(session.chain.cameras):
            shown = camera.evaluated_get(depsgraph).matrix_world
            if eye == 0 and stacked is not None:
                if not _camera_within(shown, *stacked):
                    return False
                continue
            modelled = session.model.camera_matrix(state, eye)
            if not (_within(shown.translation - modelled.translation) and _within(
                    itertools.chain.from_iterable(shown.to_3x3().normalized() - modelled.to_3x3().normalized()))):
                return False
        return True

    def _tolerance(self, obj, frame):
        """The check's tolerance for ``obj``'s world matrix at ``frame``: ``CHECK_TOLERANCE`` relative to
        its distance from the origin (made once per object over the range)."""
        found = self._tolerances.get(obj.name_full)
        if found is None:
            distances = np.abs(self.trajectory.origins(obj)).max(axis=1)
            found = self._tolerances[obj.name_full] = dict(zip(self.trajectory.frames,
                                                               (CHECK_TOLERANCE * (1.0 + distances)).tolist()))
        return found[frame]


def _camera_within(shown, origin, axes):
    """Whether the camera's world matrix ``shown`` (mathutils) has its origin and its axes, their scale taken out,
    within ``CHECK_TOLERANCE`` of ``origin`` (3 floats) and ``axes`` (3 rows of 3: ``ChainModel.camera_at``)."""
    return _within(shown.translation - Vector(origin)) and _within(
        itertools.chain.from_iterable(shown.to_3x3().normalized() - Matrix(axes)))


def _within(values):
    """Whether every value is within ``CHECK_TOLERANCE`` of 0 (a NaN is not)."""
    return all(abs(value) <= CHECK_TOLERANCE for value in values)
