"""Looking closely at a distant object: the paper's two-phase strategy (section 5.1, Figure 6).

A sphere must be seen centred *and* big (the complete task: centre and apparent size). The
size row alone would let the chain lean toward the ball, which looks wrong. So:

* phase ``FOCUS``: the main task is the centre only (2 rows); walking toward the ball is a
  secondary task in the null space of that task (eq. 1's second term): the root's
  translation degrees of freedom carry the eye horizontally toward the ball, at most at
  the walk speed, slowing down as it nears the distance at which the ball looks as big as
  wanted;
* phase ``COMPLETE``: once that close (within ``switch_margin``), the complete task
  (centre and size) finishes the job; the approach stops.

Numpy only. Distances are in the world (metres), the ground is the plane normal to ``up``.
"""

import math
from typing import NamedTuple

import numpy as np

from .errors import ServoError

PHASES = ("FOCUS", "COMPLETE")


def viewing_distance(radius, apparent_radius):
    """Distance at which a sphere of ``radius`` is seen with normalized apparent radius ``apparent_radius``.

    A sphere centred at distance d projects to a circle of radius R / sqrt(d^2 - R^2).
    """
    if not (radius > 0.0 and apparent_radius > 0.0 and math.isfinite(radius) and math.isfinite(apparent_radius)):
        raise ServoError(f"a viewing distance needs a positive radius and apparent size (got {radius}, {apparent_radius})")
    return radius * math.sqrt(1.0 + 1.0 / apparent_radius ** 2)


class Approach(NamedTuple):
    """One step's decision: the phase, the distance left to walk and the wanted joint velocity."""

    phase: str
    distance: float            # eye to sphere centre now (m)
    goal: float                # viewing distance of the complete task (m)
    velocity: np.ndarray       # (n,) secondary joint velocity (zero in COMPLETE)


def approach_step(phase, camera_jacobian, camera_rotation, eye, centre, goal, translation_columns, speed,
                  gain, switch_margin=0.15, up=(0.0, 0.0, 1.0)):
    """The phase and the secondary velocity that walks the eye toward ``centre``.

    ``camera_jacobian`` J (6 x n, camera-frame twist of the eye), ``camera_rotation`` R_wc
    (columns: camera axes in the world), ``eye`` and ``centre`` world points, ``goal`` the
    viewing distance (``viewing_distance``), ``translation_columns`` the joints that
    translate the root, ``speed`` the walk speed (m/s), ``gain`` the approach rate (1/s).
    The phase goes FOCUS -> COMPLETE when within goal * (1 + switch_margin), and back to
    FOCUS if the ball gets farther than goal * (1 + 3 * switch_margin) (hysteresis).
    """
    if phase not in PHASES:
        raise ServoError(f"the approach phase must be one of {PHASES}, got {phase!r}")
    J = np.asarray(camera_jacobian, dtype=float)
    n = J.shape[1]
    columns = np.asarray(translation_columns, dtype=int)
    offset = np.asarray(centre, dtype=float) - np.asarray(eye, dtype=float)
    distance = float(np.linalg.norm(offset))
    zero = np.zeros(n)
    if phase == "FOCUS" and distance <= goal * (1.0 + switch_margin):
        phase = "COMPLETE"
    elif phase == "COMPLETE" and distance > goal * (1.0 + 3.0 * switch_margin):
        phase = "FOCUS"
    if phase == "COMPLETE" or columns.size == 0:
        return Approach(phase, distance, goal, zero)
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    ground = offset - (offset @ up) * up
    length = float(np.linalg.norm(ground))
    if length < 1e-9:
        return Approach(phase, distance, goal, zero)
    rate = min(speed, gain * max(0.0, distance - goal))
    wanted = ground / length * rate                      # eye velocity in the world
    moves = np.asarray(camera_rotation, dtype=float) @ J[:3][:, columns]   # eye velocity per unit joint
    velocity = zero.copy()
    velocity[columns] = np.linalg.lstsq(moves, wanted, rcond=None)[0]
    return Approach(phase, distance, goal, velocity)
