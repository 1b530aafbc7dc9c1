"""The bake's loop for one image-point target, in plain Python arithmetic (eq. 1-2, 4, 14).

When a bake runs on the chain's own kinematics with its targets' motion known for the whole
range (``trajectory.py``) and its only target is a POINT, every frame after the first is (and
so is every frame the live handler servoes such a rig on the own kinematics):

* the point's rows of H = L J (``ChainModel.point_motion``, ``servo.features.point_rows``);
* the moving-target estimate ds/dt (``TargetMotion.update_plain``);
* the main task's step q' (``servo.law.plain_main_step``), or ``servo_step`` itself on a
  frame it does not take (a joint braked by the avoidance or held at a limit);
* q += q' dt, then the error seen with the new pose (what the frame shows, keyed).

These are the general path's formulas (``RigSession.step``) on Python floats instead of
numpy arrays of 2 x 9, where each numpy call costs about as much as the arithmetic itself.
tests/blender/test_point_servo.py checks that both key the same values.
"""

import numpy as np

from ..servo import ServoError, servo_step
from ..servo.features import point_rows, point_value
from ..servo.law import plain_main_step, plain_weights
from .errors import RigError
from .pose import ChainState


#: The error rows of one point (as ``servo.tasks.point_to_point`` labels them).
LABELS = ("x", "y")


def single_point(reader):
    """(object, target primitive) of a ``TargetReader`` whose only target is a POINT, else None."""
    if reader is None or len(reader.entries) != 1:
        return None
    obj, local, target = reader.entries[0]
    if target.kind != "POINT" or local is not None:
        return None
    return obj, target


class PointServo:
    """The one-point servo in plain arithmetic: ``start`` takes a pose, ``step`` servoes one frame
    toward a world point, ``chain_state`` gives the pose reached. A bake makes it with ``make``
    (the target's positions over the range known) and calls ``advance``; the live handler
    makes it with ``for_target`` and calls ``step`` with the point of each frame."""

    def __init__(self, session, target, weights, points=None, obj=None):
        self.session = session
        self.points = points               # a bake's: the target's world position at each frame of the range
        self.obj = obj                     # a bake's: the target's object (still there every frame?)
        self.weights = weights             # the joint weights as a list (or None)
        self.moves_root = any(d.kind == "LOCATION" for d in session.chain.dofs)
        self.eulers = self.location = self.q = None
        self.recipe = None                 # where each Euler angle and location value comes from
        self.aim(target)

    def aim(self, target):
        """Servo toward ``target`` (a ``TargetPrimitive`` of kind POINT) from now on."""
        self.label = target.label
        self.index = target.index
        self.weight = target.weight
        self.desired = target.desired[0].tolist()

    @classmethod
    def for_target(cls, session, target):
        """A ``PointServo`` toward ``target``, or None when the joint weights need the general path."""
        usable, weights = plain_weights(session.chain.weights, session.chain.size)
        return cls(session, target, weights) if usable else None

    @classmethod
    def make(cls, session, trajectory, frames):
        """A ``PointServo`` for the bake of ``session`` over ``frames``, or None when its targets
        are not one point or its settings need the general path (which then explains them)."""
        found = single_point(session.reader)
        if found is None or trajectory.frames != list(frames):
            return None
        obj, target = found
        points = trajectory.origins(obj)
        servo = cls.for_target(session, target) if np.isfinite(points).all() else None
        if servo is not None:
            servo.points, servo.obj = points.tolist(), obj
        return servo

    def start(self, state):
        """Take the pose ``state`` (a ``ChainState``: the first frame's, measured by the general path)."""
        self.eulers = state.euler.tolist()
        self.location = state.location.tolist()
        self.q = state.q.tolist()
        # the pose from q: each Euler angle and location value is a joint coordinate or keeps its
        # value (a locked axis), so it is read from q followed by the pose's own values
        n = len(self.q)
        own = [n + i for i in range(3 * len(self.eulers) + 3)]
        for i, dof in enumerate(self.session.chain.dofs):
            own[dof.bone * 3 + dof.axis if dof.kind == "ROTATION" else 3 * len(self.eulers) + dof.axis] = i
        self.recipe = [own[3 * b:3 * b + 3] for b in range(len(self.eulers) + 1)]
        self.values = [value for angles in self.eulers for value in angles] + self.location

    def _error(self, x, y):
        """The task's error e = w (s - s*) of the image point (x, y), as the stacked task weights it."""
        weight = self.weight
        return [weight * (x - self.desired[0]), weight * (y - self.desired[1])]

    def _seen(self, X, motions):
        """(error, rows of H) of the point X (camera frame) moving by ``motions`` per joint."""
        try:
            x, y, row_x, row_y = point_rows(X, motions)
        except ServoError as exc:
            raise RigError(f"{self.label}: {exc}") from None
        weight = self.weight
        if weight != 1.0:
            row_x, row_y = [weight * h for h in row_x], [weight * h for h in row_y]
        return self._error(x, y), [row_x, row_y]

    def advance(self, index, dt):
        """Servo frame ``index`` of a bake's range: (Euler angles, root location, error after the step)."""
        try:
            self.obj.name_full
        except ReferenceError:             # as the general path, which reads the object every frame
            raise RigError(f"target {self.index + 1}'s object was deleted") from None
        eulers, location, _, after = self.step(self.points[index], dt)
        return eulers, location, after

    def step(self, point, dt):
        """Servo one frame toward the world ``point``: (Euler angles, root location, error before
        the step, error after it), the pose as lists (bones x 3 in q order, 3)."""
        session = self.session
        model = session.model
        location = self.location if self.moves_root else None
        error, rows = self._seen(*model.point_motion(self.eulers, location, point))
        q = self.q
        motion = session.motion
        velocity = motion.update_plain(error, rows, q, dt) if motion is not None else None
        rates = plain_main_step(rows, error, q, dt, session.limits, session.law, self.weights, velocity)
        if rates is None:
            try:
                result = servo_step(np.array(rows), np.array(error), np.array(q), dt, session.limits, session.law,
                                    session.chain.weights, None if velocity is None else np.array(velocity))
            except ServoError as exc:
                raise RigError(str(exc)) from None
            rates = result.velocity.tolist()
        q = [value + rate * dt for value, rate in zip(q, rates)]
        values = q + self.values
        *eulers, location = [[values[a], values[b], values[c]] for a, b, c in self.recipe]
        self.eulers, self.location, self.q = eulers, location, q
        try:
            x, y = point_value(model.camera_point(eulers, location if self.moves_root else None, point))
        except ServoError as exc:
            raise RigError(f"{self.label}: {exc}") from None
        return eulers, location, error, self._error(x, y)

    def chain_state(self):
        """The pose reached, as a ``ChainState``."""
        return ChainState(self.session.chain, self.eulers, self.location)
