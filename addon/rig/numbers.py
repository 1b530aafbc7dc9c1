"""Every number the servo reads from a rig's settings and targets, checked before it is used.

A property may hold NaN or an infinity (set from a script, or a location typed as -inf, which
Blender stores as -3.4e38): the servo refuses it, naming the property, rather than failing
inside the law or keying errors of millions. Target positions are checked where they are read
(``targets.TargetReader``: ``check_position``).
"""

import math

import numpy as np

from .errors import RigError

#: Farther from the world origin than this (metres), a target is refused: Blender's single
#: precision leaves it no position to servo on (a metre's precision at 1e7 m).
FARTHEST = 1e6

#: Blender stores an infinite float property as the largest single-precision float.
FLOAT_MAX = 3.4e38

_SETTINGS = (("gain", "Gain"), ("rho", "Zone"), ("rho1", "Stop Zone"), ("body_weight", "Body Weight"),
             ("eye_weight", "Eye Weight"), ("body_speed", "Body Speed"), ("eye_speed", "Eye Speed"),
             ("walk_speed", "Walk Speed"), ("step_length", "Step Length"))
_TARGET = (("desired", "Desired"), ("desired_radius", "Desired Size"), ("radius", "Radius"),
           ("desired_corners", "Desired Corners"), ("weight", "Weight"))
_BEHAVIOR = (("threshold", "Seen Below"), ("dwell_time", "Dwell"), ("release_time", "Release"),
             ("rearm_time", "Re-arm"))


def _values(value):
    try:
        return [float(v) for v in value]
    except TypeError:
        return [float(value)]


def _check(owner, attribute, label, where):
    value = getattr(owner, attribute, None)
    if value is None:
        return
    for number in _values(value):
        if math.isnan(number):
            raise RigError(f"{where}{label} ({attribute}) is not a number (NaN): set it to a finite value")
        if abs(number) >= FLOAT_MAX:
            raise RigError(f"{where}{label} ({attribute}) is infinite: set it to a finite value")


def check_settings(settings):
    """RigError naming the first setting of the rig, its behaviour or an enabled target that is NaN or infinite."""
    for attribute, label in _SETTINGS:
        _check(settings, attribute, label, "the ")
    behavior = getattr(settings, "behavior", None)
    if behavior is not None and behavior.enabled:
        for attribute, label in _BEHAVIOR:
            _check(behavior, attribute, label, "Passive Perception's ")
    for index, target in enumerate(settings.targets):
        if target.enabled:
            where = f"target {index + 1}" + (f" ('{target.object.name}')" if target.object is not None else "") + ": its "
            for attribute, label in _TARGET:
                _check(target, attribute, label, where)


def check_position(points, label):
    """RigError when a target's world points (an array of any shape, metres) are not finite or are beyond
    FARTHEST."""
    largest = float(np.abs(points).max()) if points.size else 0.0
    if not math.isfinite(largest):
        raise RigError(f"{label} is at an infinite or undefined location: move it to where the eye can see it")
    if largest > FARTHEST:
        raise RigError(f"{label} is {largest:.3g} m from the world origin, too far for a position to be servoed on "
                       f"(at most {FARTHEST:g} m): move it nearer")
