"""The visual-servo control law in joint space (eq. 1, 2, 6, 9-11).

Given H = L J(q) (l x n), the feature error e = s - s* (l,), the joints q and their
limits, ``servo_step`` returns the joint velocity q' for one step of length dt so that
the task error decreases as exp(-lambda t):

    e1 = C e,  J1 = C H          (eq. 6; C = U_m^T from the SVD of H, m = rank H)
    q'1 = J1^+ (-lambda e1 - (1 - lambda dt) C ds/dt)   main task (eq. 1-2)
    q'2 = (I - J1^+ J1) z         a secondary task z of the caller (eq. 1's second term), e.g.
                                  walking toward a target (``approach.py``)
    q'  = q'1 + q'2 + avoidance   NONE, GRADIENT (eq. 7-8) or REDUNDANCY (eq. 9-12)

then the final guarantee of ``saturation.py`` (joint and speed limits never crossed).

Feed-forward: ds/dt is the feature motion not caused by the eye (a moving target,
see ``feedforward.py``). Over one discrete step, the error seen after the step is
e+ = e + dt (H q' + ds/dt); the factor (1 - lambda dt) makes e+ = (1 - lambda dt) e+_prev
exactly for a target at constant velocity, where the plain term would leave one frame of
target motion as lag.

Per-joint ``weights`` (>= 0) give the weighted pseudo-inverse D (H D)^+ with D = diag
(sqrt(w)): a joint of weight 4 moves about twice as readily as one of weight 1, and a
joint of weight 0 does not move at all.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import ServoError
from .limits import JointLimits, gradient_velocity, redundancy_velocity
from .saturation import saturate_in_null_space, step_is_within_limits, velocity_bounds

METHODS = ("NONE", "GRADIENT", "REDUNDANCY")


@dataclass(frozen=True)
class ServoSettings:
    """Parameters of the law.

    gain: lambda (1/s); method: joint-limit avoidance, one of ``METHODS``;
    rho: activation threshold, fraction of each joint's range (eq. 7);
    rho1: REDUNDANCY's stop threshold (eq. 12), 0 < rho1 < rho;
    alpha: GRADIENT's amplitude (eq. 8); rank_tolerance: relative singular-value cut.
    """

    gain: float = 3.0
    method: str = "REDUNDANCY"
    rho: float = 0.1
    rho1: float = 0.03
    alpha: float = 1.0
    rank_tolerance: float = 1e-6

    def __post_init__(self):
        if self.method not in METHODS:
            raise ServoError(f"joint-limit method must be one of {METHODS}, got {self.method!r}")
        if not (np.isfinite(self.gain) and self.gain > 0.0):
            raise ServoError(f"the gain must be a positive number (1/s), got {self.gain}")
        if not 0.0 < self.rho < 0.5:
            raise ServoError(f"rho must be between 0 and 0.5, got {self.rho}")
        if not 0.0 <= self.rho1 < self.rho:
            raise ServoError(f"rho1 must be between 0 and rho ({self.rho}), got {self.rho1}")
        if not (np.isfinite(self.alpha) and self.alpha >= 0.0):
            raise ServoError(f"alpha must be a non-negative number, got {self.alpha}")


class StepResult(NamedTuple):
    """One step of the law.

    velocity: q' (n,); task_scale: 1 when the whole task was done, less when the
    limits forced it down (0: the task could not move at all); rank: m;
    critical: axes braked by the avoidance method; saturated: axes held at a bound
    by the final guarantee.
    """

    velocity: np.ndarray
    task_scale: float
    rank: int
    critical: np.ndarray
    saturated: np.ndarray


def _check(H, error, q, dt, limits, weights, feature_velocity):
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
    # One finite sum stands for all finite entries (NaN and inf propagate through it);
    # H is checked through its singular values in servo_step.
    if not math.isfinite(error.sum() + q.sum()):
        raise ServoError("the error or q contains NaN or infinite values")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ServoError(f"the time step must be a positive number, got {dt}")
    scale = None
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (n,) or not np.isfinite(weights).all() or (weights < 0).any():
            raise ServoError(f"joint weights must be {n} non-negative numbers")
        if not weights.any():
            raise ServoError("every joint has weight 0, so nothing can move")
        scale = np.sqrt(weights)
    if feature_velocity is not None:
        feature_velocity = np.asarray(feature_velocity, dtype=float)
        if feature_velocity.shape != (l,) or not np.isfinite(feature_velocity).all():
            raise ServoError(f"the feature velocity must be {l} finite numbers")
    return H, error, q, scale, feature_velocity


def servo_step(H, error, q, dt, limits=None, settings=ServoSettings(), weights=None, feature_velocity=None,
               secondary_velocity=None):
    """Joint velocity q' for one step of length dt (see the module docstring).

    ``secondary_velocity`` z (n,): a joint velocity wanted by a secondary task; only its
    projection on the (weighted) null space of J1 is done, so the main task is unaffected.
    """
    if limits is None:
        limits = JointLimits.unlimited(np.shape(H)[1] if np.ndim(H) == 2 else 0)
    H, error, q, scale, feature_velocity = _check(H, error, q, dt, limits, weights, feature_velocity)
    n = q.size
    gain = settings.gain

    try:
        U, singular, Vt = np.linalg.svd(H if scale is None else H * scale, full_matrices=True)
    except np.linalg.LinAlgError:
        singular = None
    if singular is None or not math.isfinite(singular[0]):
        raise ServoError("H contains NaN or infinite values")
    if singular[0] < 1e-12:
        raise ServoError("the task does not depend on the chain's joints (H is zero): nothing the chain does changes what the eye sees")
    m = int(np.count_nonzero(singular > settings.rank_tolerance * singular[0]))
    C = U[:, :m].T                                         # eq. 6
    rate = -gain * error
    if feature_velocity is not None:
        rate -= (1.0 - gain * dt) * feature_velocity
    task_rate = C @ rate                                   # wanted d e1 / dt
    primary = Vt[:m].T @ (task_rate / singular[:m])        # (J1 D)^+ d e1/dt, scaled coordinates
    kernel = Vt[m:].T                                      # orthonormal basis of Ker, scaled coordinates
    if scale is not None:
        primary *= scale
        kernel = scale[:, None] * kernel

    wanted = None                                          # the caller's secondary task, in Ker J1
    if secondary_velocity is not None:
        z = np.asarray(secondary_velocity, dtype=float)
        if z.shape != (n,) or not np.isfinite(z).all():
            raise ServoError(f"the secondary task's velocity must be {n} finite numbers")
        if m < n:                                          # weighted projector D K K^T D^-1 on Ker J1
            unscaled = z if scale is None else np.divide(z, scale, out=np.zeros(n), where=scale > 0)
            wanted = kernel @ (Vt[m:] @ unscaled)

    secondary = None
    critical = None
    moving = primary if wanted is None else primary + wanted
    if settings.method == "REDUNDANCY":
        secondary, critical = redundancy_velocity(q, moving, kernel, limits, settings.rho, settings.rho1, dt)
    elif settings.method == "GRADIENT" and m < n:
        secondary = gradient_velocity(q, limits, settings.rho, settings.alpha, gain, (Vt[m:].T, scale))
    if wanted is not None:
        secondary = wanted if secondary is None else wanted + secondary
    velocity = primary if secondary is None else primary + secondary
    if critical is None:
        critical = np.zeros(n, dtype=bool)

    if step_is_within_limits(q, velocity, limits, dt):
        return StepResult(velocity, 1.0, m, critical, np.zeros(n, dtype=bool))
    lower, upper = velocity_bounds(q, limits, dt)
    J1 = C @ H
    velocity, s, saturated = saturate_in_null_space(
        J1, task_rate, np.zeros(n) if secondary is None else secondary,
        np.ones(n) if scale is None else scale, lower, upper)
    return StepResult(velocity, s, m, critical, saturated)
