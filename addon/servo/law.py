"""The visual-servo control law in joint space (eq. 1, 2, 6, 9-11).

Given H = L J(q) (l x n), the feature error e = s - s* (l,), the joints q and their
limits, ``servo_step`` returns the joint velocity q' for one step of length dt so that
the task error decreases as exp(-lambda t):

    e1 = C e,  J1 = C H          (eq. 6; C = U_m^T, m = rank H; ``split.py``)
    q'1 = J1^# (-lambda e1 - (1 - lambda dt) C ds/dt)   main task (eq. 1-2)
    q'2 = (I - J1^+ J1) z         a secondary task z of the caller (eq. 1's second term), e.g.
                                  walking toward a target (``approach.py``)
    q'  = q'1 + q'2 + avoidance   NONE, GRADIENT (eq. 7-8) or REDUNDANCY (eq. 9-12)

J1^# is J1^+ wherever the chain can make the image motion (singular values of H D at least
``conditioning`` x the largest); along a weak direction (an eye translation a spine's rotations
make only with lever arms of centimetres) it is exact while the step it asks for stays within
``weak_reach`` (radians a step), and damped just enough beyond (``split.py``). Without it, the
four corners of a painting on Rigify's spine asked for 0.5 rad a frame, the speed limits
saturated, and the error jumped from 0.21 to 0.81 (tests/blender/test_convergence.py).

then the final guarantee of ``saturation.py`` (joint and speed limits never crossed).

Feed-forward: ds/dt is the feature motion not caused by the eye (a moving target,
see ``feedforward.py``). Over one discrete step, the error seen after the step is
e+ = e + dt (H q' + ds/dt); the factor (1 - lambda dt) makes e+ = (1 - lambda dt) e+_prev
exactly for a target at constant velocity, where the plain term would leave one frame of
target motion as lag.

Per-joint ``weights`` (>= 0) give the weighted pseudo-inverse D (H D)^+ with D = diag
(sqrt(w)): a joint of weight 4 moves about twice as readily as one of weight 1, and a
joint of weight 0 does not move at all.

One general step for every task, the bake's and the live handler's alike: one eigendecomposition
a step (``split.py``).
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import ServoError
from .limits import JointLimits, check_step, gradient_velocity, redundancy_velocity
from .saturation import BOUND_MARGIN, bounded_least_squares, scale_into_box, velocity_bounds
from .split import split_task

METHODS = ("NONE", "GRADIENT", "REDUNDANCY")

_add = np.add.reduce


@dataclass(frozen=True)
class ServoSettings:
    """Parameters of the law.

    gain: lambda (1/s); method: joint-limit avoidance, one of ``METHODS``;
    rho: activation threshold, fraction of each joint's range (eq. 7);
    rho1: REDUNDANCY's stop threshold (eq. 12), 0 < rho1 < rho;
    alpha: GRADIENT's amplitude (eq. 8); rank_tolerance: relative singular-value cut (the rank m);
    conditioning: the fraction of the largest singular value below which a direction of the
    task is weak; weak_reach: the joint step (scaled radians a step) a weak direction may ask
    for before it is damped (``split.py``).
    """

    gain: float = 3.0
    method: str = "REDUNDANCY"
    rho: float = 0.1
    rho1: float = 0.03
    alpha: float = 1.0
    rank_tolerance: float = 1e-6
    conditioning: float = 1e-1
    weak_reach: float = 0.01

    def __post_init__(self):
        if self.method not in METHODS:
            raise ServoError(f"joint-limit method must be one of {METHODS}, got {self.method!r}")
        if not (np.isfinite(self.gain) and self.gain > 0.0):
            raise ServoError(f"the gain must be a positive number (1/s), got {self.gain}")
        if not 0.0 < self.rho < 0.5:
            raise ServoError(f"rho must be between 0 and 0.5, got {self.rho}")
        if not 0.0 <= self.rho1 < self.rho:
            raise ServoError(f"rho1 must be between 0 and rho ({self.rho}), got {self.rho1}")
        if not 0.0 < self.rank_tolerance <= self.conditioning < 1.0:
            raise ServoError(f"conditioning must be between the rank tolerance and 1, got {self.conditioning}")
        if not (np.isfinite(self.alpha) and self.alpha >= 0.0):
            raise ServoError(f"alpha must be a non-negative number, got {self.alpha}")


#: The largest lambda dt a step takes. The discrete step e+ = (1 - lambda dt) e falls monotonically only
#: while lambda dt <= 1 and is stable only below 2: gain 48 at 24 fps oscillated, gain 1e6 flipped between
#: two poses every frame, gain 3 at 1 fps diverged. Above it the step uses lambda = 1 / dt (the whole
#: error in one step, as far as H is valid), and says so (``StepResult.gain``).
MAX_GAIN_STEP = 1.0


def effective_gain(gain, dt):
    """The gain a step of length ``dt`` uses: ``gain``, bounded by MAX_GAIN_STEP / dt."""
    return min(gain, MAX_GAIN_STEP / dt)


class StepResult(NamedTuple):
    """One step of the law.

    velocity: q' (n,); task_scale: 1 when the whole task was done, less when the
    limits forced it down (0: the task could not move at all); rank: m;
    critical: axes braked by the avoidance method; saturated: axes held at a bound
    by the final guarantee; bent: the limits left no scaled step (task_scale below
    ``BEND_BELOW``) and the step reduces the error along another direction instead
    (bounded least squares); weak: how many directions of the task are weak (``split.py``);
    gain: the lambda the step used (the settings' gain unless it exceeded MAX_GAIN_STEP / dt);
    held_back: the share of the task's image motion the weak directions' trust region held back this
    step (0: none; ``split.TaskSplit.solve``).
    """

    velocity: np.ndarray
    task_scale: float
    rank: int
    critical: np.ndarray
    saturated: np.ndarray
    bent: bool = False
    weak: int = 0
    gain: float = 0.0
    held_back: float = 0.0


def _check(H, error, q, dt, limits, weights, feature_velocity):
    """The inputs as float arrays, their shapes checked. Their values are checked where they meet: NaN
    and inf in H reach its Gram's diagonal (``split_task``), those in the error, q and the feature
    velocity the step's sum (``_non_finite``), so no reduction is spent on inputs that are fine."""
    H = np.asarray(H, dtype=float)
    error = np.asarray(error, dtype=float)
    q = np.asarray(q, dtype=float)
    if H.ndim != 2 or H.shape[1] == 0:
        raise ServoError(f"H must be an l x n matrix with n >= 1, got shape {H.shape}")
    l, n = H.shape
    if l == 0:
        raise ServoError("the task has no feature")
    if error.shape != (l,):
        raise ServoError(f"the error has {error.size} values but H has {l} rows")
    if q.shape != (n,):
        raise ServoError(f"q has {q.size} values but H has {n} columns")
    if limits.size != n:
        raise ServoError(f"the limits are for {limits.size} joints but H has {n} columns")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ServoError(f"the time step must be a positive number, got {dt}")
    scale, inverse = (None, None) if weights is None else _weight_scale(weights, n)
    if feature_velocity is not None:
        feature_velocity = np.asarray(feature_velocity, dtype=float)
        if feature_velocity.shape != (l,):
            raise ServoError(f"the feature velocity must be {l} finite numbers")
    return H, error, q, scale, inverse, feature_velocity


def _non_finite(error, q, feature_velocity):
    """The ServoError for a step whose velocity or joints are not finite: which input was."""
    if not (np.isfinite(error).all() and np.isfinite(q).all()):
        return ServoError("the error or q contains NaN or infinite values")
    if feature_velocity is not None and not np.isfinite(feature_velocity).all():
        return ServoError(f"the feature velocity must be {feature_velocity.size} finite numbers")
    return ServoError("the step's joint velocity is not a finite number: H is too ill-conditioned to invert")


_known_weights = {}      # the weights' bytes -> (D = sqrt(w), D^-1 with 0 where D is 0): rigs pass the same few


def _weight_scale(weights, n):
    """D = sqrt(w) of checked joint weights, and its inverse (0 where D is 0); kept per weights (a crowd of
    rigs alternates a few: each rig's whole-chain and eye-leading weights)."""
    weights = np.asarray(weights, dtype=float)
    if weights.shape != (n,):
        raise ServoError(f"joint weights must be {n} non-negative numbers")
    key = weights.tobytes()
    found = _known_weights.get(key)
    if found is not None:
        return found
    total = float(_add(weights))
    if not math.isfinite(total) or float(weights.min()) < 0.0:
        raise ServoError(f"joint weights must be {n} non-negative numbers")
    if total == 0.0:
        raise ServoError("every joint has weight 0, so nothing can move")
    scale = np.sqrt(weights)
    inverse = np.divide(1.0, scale, out=np.zeros(n), where=scale > 0.0)
    scale.flags.writeable = inverse.flags.writeable = False      # shared between steps
    if len(_known_weights) >= 256:
        _known_weights.clear()
    found = _known_weights[key] = (scale, inverse)
    return found


#: ``servo_step``'s ``secondary_joints``: the most the projected secondary task is scaled up by
MAX_SECONDARY_BOOST = 20.0


def servo_step(H, error, q, dt, limits=None, settings=ServoSettings(), weights=None, feature_velocity=None,
               secondary_velocity=None, reach_weights=None, boosted_velocity=None, boosted_joints=None):
    """Joint velocity q' for one step of length dt (see the module docstring).

    ``secondary_velocity`` z (n,): a joint velocity wanted by a secondary task; only its
    projection on the (weighted) null space of J1 is done, so the main task is unaffected.
    ``reach_weights`` (n,): how much each joint's motion counts toward ``weak_reach`` (None: all 1).
    The rig layer gives 0 to the root's translations: a weak direction that walks the eye (a sphere's
    size seen from far) stays linear over metres and is bounded by the walk speed alone.
    ``boosted_velocity`` z_b (n,), about the joints ``boosted_joints`` (n,) bool (the eyes that
    recentre): one more secondary task. The weighted projection keeps only part of z_b on those
    joints (the rest of the chain moves instead, in proportion to its weights); its projection is
    scaled up (at most ``MAX_SECONDARY_BOOST`` times) so that its part on them goes at the rate z_b
    asked for.
    """
    if limits is None:
        limits = JointLimits.unlimited(np.shape(H)[1] if np.ndim(H) == 2 else 0)
    H, error, q, scale, inverse, feature_velocity = _check(H, error, q, dt, limits, weights, feature_velocity)
    n = q.size
    gain = effective_gain(settings.gain, dt)                # lambda dt <= 1
    Hs = H if scale is None else H * scale
    rate = error * -gain
    if feature_velocity is not None:
        rate -= (1.0 - gain * dt) * feature_velocity
    split = split_task(Hs, settings.rank_tolerance, settings.conditioning)
    m = split.rank
    if reach_weights is not None:
        reach_weights = np.asarray(reach_weights, dtype=float)
        if reach_weights.shape != (n,) or not math.isfinite(_add(reach_weights)) or reach_weights.min() < 0.0:
            raise ServoError(f"the reach weights must be {n} non-negative numbers")
    primary, _, held_back = split.solve(rate, settings.weak_reach / dt, reach_weights)   # (J1 D)^# d e1/dt, scaled coordinates
    if scale is not None:
        primary *= scale

    wanted = None                                          # the caller's secondary tasks, in Ker J1
    for z, joints in ((secondary_velocity, None), (boosted_velocity, boosted_joints)):
        if z is None:
            continue
        z = np.asarray(z, dtype=float)
        if z.shape != (n,) or not math.isfinite(float(z.sum())):
            raise ServoError(f"the secondary task's velocity must be {n} finite numbers")
        if m < n:                                          # weighted projector D P D^-1 on Ker J1
            unscaled = z if scale is None else z * inverse
            projected = split.project(unscaled)
            if scale is not None:
                projected *= scale
            if joints is not None:
                projected *= _secondary_boost(z, projected, joints)
            wanted = projected if wanted is None else wanted + projected

    candidate = primary if wanted is None else primary + wanted
    x = q.tolist()
    v = candidate.tolist()
    if not math.isfinite(sum(v) + sum(x)):                  # NaN and inf in the error, q or ds/dt end up here
        raise _non_finite(error, q, feature_velocity)
    method = settings.method
    rows = limits.check_rows(settings.rho, BOUND_MARGIN)
    speeds = limits.speeds_only
    if speeds is None:
        within, critical_axes = check_step(v, dt, x, rows)
    else:                                                   # no position limit: only the speeds can bind
        within, critical_axes = all(-top <= vk <= top for vk, top in zip(v, speeds)), []
    if method == "GRADIENT":                                # the axes past a threshold (eq. 8: elsewhere dh_s/dq = 0)
        critical_axes = [k for k, (xk, (low, high, *_)) in enumerate(zip(x, rows)) if xk > high or xk < low]
    elif method != "REDUNDANCY":
        critical_axes = []
    if within and not critical_axes:                        # nothing braked, nothing past a limit: done
        none = np.zeros(n, dtype=bool)
        return StepResult(candidate, 1.0, m, none, none, False, split.weak, gain, held_back)

    secondary = None
    critical = None
    null_space = split if m < n else None
    tested = None                                          # whether primary + secondary is within, when known
    if method == "REDUNDANCY":
        secondary, critical, tested = redundancy_velocity(q, candidate, null_space, limits, settings.rho, settings.rho1,
                                                          dt, scale, critical_axes, rows=rows, lists=(x, v))
    elif method == "GRADIENT" and null_space is not None:
        secondary = gradient_velocity(q, limits, settings.rho, settings.alpha, gain, null_space, scale)
    if wanted is not None:
        secondary = wanted if secondary is None else wanted + secondary
    if critical is None:
        critical = np.zeros(n, dtype=bool)
    if secondary is None:
        velocity = primary
    else:
        velocity = primary + secondary
        within = tested if tested is not None else check_step(velocity.tolist(), dt, x, rows)[0]
    if within:
        return StepResult(velocity, 1.0, m, critical, np.zeros(n, dtype=bool), False, split.weak, gain, held_back)
    lower, upper = velocity_bounds(q, limits, dt)
    velocity, s, saturated = scale_into_box(primary, secondary, null_space, lower, upper, scale)
    bent = False
    if s < BEND_BELOW and _held_by_a_range(primary, velocity, saturated, lower, upper, limits):
        velocity, s, saturated, bent = _unless_bent(Hs, primary, scale, lower, upper, 1e-9 * split.top,
                                                    velocity, s, saturated)
    return StepResult(velocity, s, m, critical, saturated, bent, split.weak, gain, held_back)


def _secondary_boost(z, wanted, joints):
    """The factor (1 to MAX_SECONDARY_BOOST) that brings the projected z's part on ``joints`` nearest to
    z's (least squares along the projection): only the part of z that the null space can do counts, so
    two eyes whose vergence the task holds are not driven past their centre by the part it cannot do
    (which a factor of |z|^2 / z.p did: a two-frame oscillation of the eyes against the head)."""
    done = wanted * joints                                 # (the mask as 0 and 1: no indexing)
    along = float(z.dot(done))
    size = float(done.dot(done))
    if along <= 0.0 or size <= 0.0:
        return 1.0
    return min(max(along / size, 1.0), MAX_SECONDARY_BOOST)


#: Below this task scale a joint's range has all but stopped the task along its direction: a step that
#: reduces the error along another one is taken instead, when it does more (``StepResult.bent``). A task
#: that only the speed limits cut is slowed, not stopped: it keeps its direction at any scale.
BEND_BELOW = 0.1


def _held_by_a_range(primary, velocity, saturated, lower, upper, limits):
    """Whether the main task ``primary`` pushes a joint the scaled step holds at a bound into a bound its range
    sets (the step would take it past its limit: a bound tighter than its speed limit), not only into its
    speed limit. A joint resting at its limit that the task does not push does not count. Measured on
    Rigify with the human gaze and a slow trunk (0.04 rad/s), the one-frame tracking of a gaze shift scaled
    below 0.1 by the speeds alone was bent into another direction of the image
    (tests/blender/test_convergence.py)."""
    if not saturated.any():
        return True
    tolerance = 1e-9 * (1.0 + np.abs(velocity))
    push = 1e-12 * (1.0 + float(np.abs(primary).max()))
    by_range = ((velocity <= lower + tolerance) & (lower > limits.min_velocity) & (primary < -push)) | \
               ((velocity >= upper - tolerance) & (upper < limits.max_velocity) & (primary > push))
    return bool((by_range & saturated).any())


def _unless_bent(Hs, primary, scale, lower, upper, damping, velocity, s, saturated):
    """The scaled step, or the bounded least-squares one when its image motion is nearer the task's.

    Both are measured by the distance of their image motion from the law's t = H p: (1 - s) |t| for
    the scaled step. The bounded least-squares step is never farther from t than standing still.
    """
    d = np.ones(primary.size) if scale is None else scale
    safe = np.where(d > 0.0, d, 1.0)
    wanted = Hs @ (primary / safe)
    size = float(np.sqrt(wanted @ wanted))
    if size == 0.0:
        return velocity, s, saturated, False
    other = bounded_least_squares(Hs, wanted, lower, upper, d, damping)
    achieved = Hs @ (other / safe)
    miss = achieved - wanted
    if float(np.sqrt(miss @ miss)) >= (1.0 - s) * size * (1.0 - 1e-9):
        return velocity, s, saturated, False
    tolerance = 1e-9 * (1.0 + np.abs(other))
    held = ((other <= lower + tolerance) | (other >= upper - tolerance)) & (d > 0.0)
    share = min(max(float(achieved @ wanted) / (size * size), 0.0), 1.0)
    return other, share, held, True
