"""A Gauss-Newton correction of a step's image drift (issue 10): eq. 2's step q' is linear in q, so
the image after it is e + H q' dt only to first order. A large motion in the null space of the task
(a limit scheme's push, eq. 8 or 9-12, or the eyes recentring) moves the image by its second order:
measured, 2.6e-4 a frame on Rigify's four points with GRADIENT, after a human gaze shift had left
joints deep in their zones, while the law took 1.5e-4 off an error of 7e-4 (the error rose for ten
frames). Given the error measured after the step, the difference from the linear prediction is
removed by the least-norm joint velocity that undoes it, weighted as the law weights (D = sqrt(w)),
within the step's velocity box:

    r = e_after - (e + H q' dt),     q'_c = q' - D (H D)^+ r / dt    (clipped to the box)

numpy only, arrays in and out.
"""

import math

import numpy as np

from .errors import ServoError
from .split import split_task

#: the drift, relative to the error before the step, above which the step is corrected (the tests'
#: convergence rule allows a rise of 5 %), plus DRIFT_FLOOR: the bake's own kinematics compute in
#: single precision, as Blender does (a drift below this is their rounding, not the step's curvature)
DRIFT_SHARE, DRIFT_FLOOR = 0.05, 1e-5
#: singular values of H D below this share of the largest are not inverted (the weak directions)
RCOND = 1e-3


def drift(error, H, velocity, dt, after):
    """r: the error measured after the step less its linear prediction."""
    return after - error - H.dot(velocity) * dt


def correction_bound(error):
    """The size of drift above which a step is corrected: DRIFT_SHARE of the error before it plus DRIFT_FLOOR."""
    return DRIFT_SHARE * math.sqrt(float(error.dot(error))) + DRIFT_FLOOR


def needs_correction(error, residual):
    """Whether the drift ``residual`` is more than ``correction_bound`` (a bake's every frame)."""
    bound = correction_bound(error)
    return float(residual.dot(residual)) > bound * bound


#: the weak directions' trust region (``split.py``, ``ServoSettings.weak_reach``) follows what the steps
#: measure, in the manner of a trust region's radius: while it holds back more than HELD_BACK_GROWS of
#: the task's image motion (the error then lags exp(-lambda t)) and the step moved the image as H
#: predicted (its drift below GROW_BELOW of the predicted motion, and a quarter of the drift that needs
#: correcting, ``needs_correction``: a drift grows as the step's square), the next step's reach is
#: doubled, up to MAX_REACH_GROWTH times the settings'; a drift above SHRINK_ABOVE of the motion halves
#: it, and a drift that needs correcting takes it back to the settings'. Unlike More's update, a step it
#: held nothing back also halves it (so it may alternate between held and free steps while the weak
#: part is about the reach): kept instead, the grown reach let the BVH skeleton's four points run 7.1 %
#: ahead of (1 - lambda dt)^k at the suite's goal, its weak steps' small drifts all one way
HELD_BACK_GROWS, GROW_BELOW, SHRINK_ABOVE, MAX_REACH_GROWTH = 0.002, 0.02, 0.05, 16.0


def next_reach_growth(growth, held_back, error, after, residual):
    """The factor on ``weak_reach`` for the next step, from this one's: ``growth`` it had, ``held_back``
    the share of the task's image motion its trust region held back (``StepResult.held_back``), the
    error before and ``after`` it, and its ``residual``: the drift from the linear prediction (``drift``)."""
    if growth == 1.0 and held_back <= HELD_BACK_GROWS:
        return 1.0                                         # (the usual step: nothing to weigh)
    predicted = after - error - residual                  # H q' dt
    drift2 = float(residual.dot(residual))
    moved = float(predicted.dot(predicted))
    # (tracking, the motion is large and the error small: the drift is also held to what needs no correction)
    corrected2 = correction_bound(error) ** 2
    # (a second-order drift grows as the square of the step: twice the reach, up to 4 times the drift)
    if held_back > HELD_BACK_GROWS and drift2 < min(GROW_BELOW * GROW_BELOW * moved, corrected2 / 16.0):
        return min(growth * 2.0, MAX_REACH_GROWTH)
    if drift2 > corrected2:                                # a drift to correct: back to the settings' reach
        return 1.0
    if drift2 > SHRINK_ABOVE * SHRINK_ABOVE * moved or held_back <= HELD_BACK_GROWS:
        return max(growth * 0.5, 1.0)
    return growth


def corrected_velocity(H, residual, velocity, dt, lower, upper, scale=None):
    """q'_c (n,): ``velocity`` less the weighted least-norm velocity whose image motion over ``dt`` is
    the drift ``residual``, clipped to the velocity box [lower, upper]; ``scale``: D = sqrt(weights)
    (None: all 1)."""
    H = np.asarray(H, dtype=float)
    d = np.ones(H.shape[1]) if scale is None else np.asarray(scale, dtype=float)
    # (H D)^+ r / dt by the law's split (one eigendecomposition of the smaller Gram matrix), the
    # directions below RCOND x the largest singular value left out, as lstsq's rcond would
    velocity = np.asarray(velocity, dtype=float)
    try:
        y, _, _ = split_task(H * d, RCOND, RCOND).solve(np.asarray(residual, dtype=float) / dt)
    except ServoError:                      # H D zero (or not finite): no motion undoes the drift
        return np.clip(velocity, lower, upper)
    return np.clip(velocity - d * y, lower, upper)
