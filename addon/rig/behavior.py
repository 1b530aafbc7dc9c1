"""Passive perception on a rig (section 5.2): what the eye sees decides which target it servos.

The state machine is ``behavior.passive`` (pure Python); this module is its Blender side:
its parameters and its state live on the armature (``Object.eye_servo.behavior``: the
thresholds as properties, the state as a small JSON text, so a saved file resumes where it
stopped), and ``Perception`` turns the targets read from the scene into what the machine
needs -- which targets are in the field of view, and each one's image error.

A target is *in view* when its first point (a point target's position, a sphere's centre, a
polygon's first corner) is in front of the eye and inside the image (view fractions in
[0, 1]); its error is the distance, in view fractions, between where its points are seen and
where they are wanted (the largest over its points; a sphere's apparent size is not counted).
"""

import json
import math

import numpy as np

from ..behavior import PassiveParams, PassiveState, step
from .errors import RigError
from .targets import tasks_for_camera


def params_of(behavior):
    try:
        return PassiveParams(behavior.threshold, behavior.dwell_time, behavior.release_time, behavior.rearm_time)
    except ValueError as exc:
        raise RigError(f"passive perception: {exc}") from None


STATE_RESET = "the stored passive-perception state could not be read, so it starts again from Idle"


def read_state(behavior, count):
    """(state, warning): the machine's state stored on the rig, or a fresh one when none is stored or
    the targets changed (warning ""), or when what is stored cannot be a state of ``count`` targets
    (damaged, edited by hand, nested too deep to read: ``STATE_RESET``). Never raises."""
    text = behavior.state
    if not text:
        return PassiveState.initial(count), ""
    try:
        state = PassiveState.from_dict(json.loads(text))
    except (ValueError, TypeError, KeyError, AttributeError, IndexError, RecursionError, MemoryError):
        return PassiveState.initial(count), STATE_RESET
    if state.count != count:                               # another set of targets: start afresh
        return PassiveState.initial(count), ""
    if not _plausible(state, count):
        return PassiveState.initial(count), STATE_RESET
    return state, ""


def _plausible(state, count):
    """True when a state read back could have been written by the machine for ``count`` targets (the
    state checks its modes, stack and lengths itself; its clocks must be finite times)."""
    return state.count == count and 0.0 <= state.timer < math.inf and all(0.0 <= a < math.inf for a in state.away)


def write_state(behavior, state, active):
    """Store the machine on the rig; only what changed is written (every write tags the armature)."""
    values = {"state": json.dumps(state.to_dict(), separators=(",", ":")), "active": -1 if active is None else active,
              "mode": state.mode, "sub": state.sub or "NONE"}
    for name, value in values.items():
        if getattr(behavior, name) != value:
            setattr(behavior, name, value)


def reset(behavior):
    """Back to IDLE with nothing seen (the next step starts afresh)."""
    behavior.state = ""
    behavior.active = -1
    behavior.mode, behavior.sub = "IDLE", "NONE"


def perceive(primitives, count, camera_rotation, camera_origin, intrinsics):
    """(visible, errors) per target index (``count`` targets; ``primitives`` the enabled ones)."""
    visible, errors = [False] * count, [None] * count
    for p in primitives:
        seen = (p.points[0] - camera_origin) @ camera_rotation
        if seen[2] <= 1e-6:
            continue                                   # behind the eye: neither seen nor measurable
        try:
            reading = tasks_for_camera([p], camera_rotation, camera_origin, intrinsics, True).targets[0]
        except RigError:
            continue
        centre = reading.current[0]
        visible[p.index] = bool(np.all(centre >= 0.0) and np.all(centre <= 1.0))
        errors[p.index] = float(np.max(np.linalg.norm(reading.current - reading.desired, axis=1)))
    return visible, errors


class Perception:
    """The ``select`` of ``RigSession.step``: steps the machine and keeps only the active target.

    ``history`` records (active, events) per step, for the bake's report and the tests;
    ``errors`` the last step's error of each target (view fractions, None if not measurable).
    """

    def __init__(self, settings, intrinsics, dt, fresh=False):
        self.behavior = settings.behavior
        self.params = params_of(self.behavior)
        self.count = len(settings.targets)
        self.intrinsics = intrinsics
        self.dt = dt
        if fresh:
            self.state, self.warning = PassiveState.initial(self.count), ""
        else:
            self.state, self.warning = read_state(self.behavior, self.count)   # warning: "" or STATE_RESET
        self.active = None
        self.errors = [None] * self.count        # the last step's error per target (view fractions)
        self.history = []

    def __call__(self, primitives, camera_rotation, camera_origin):
        visible, errors = perceive(primitives, self.count, camera_rotation, camera_origin, self.intrinsics)
        decision = step(self.state, self.params, visible, errors, self.dt)
        self.errors = errors
        self.state, self.active = decision.state, decision.active
        self.history.append((decision.active, decision.events))
        return [p for p in primitives if p.index == decision.active]

    def save(self):
        write_state(self.behavior, self.state, self.active)
