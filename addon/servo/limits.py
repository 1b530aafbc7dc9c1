"""Joint limits and the two ways the paper keeps a chain inside them (eq. 7-12).

``JointLimits`` holds the box [lower, upper] of each joint coordinate and its speed limit.

* ``gradient_velocity``: the classical secondary task, the gradient of the cost h_s of
  eq. 8 with activation thresholds at rho of the range from each limit (eq. 7),
  projected onto the null space of the main task (eq. 1-2).
* ``redundancy_velocity``: the paper's scheme (eq. 9-12): in a basis E of Ker J1, find
  the combination a* = F^+ s that stops, with the smooth weights gamma_k of eq. 12, the
  motion of every axis that is in its critical zone and moving toward its limit. The
  zone is tested at the predicted q + q' dt (testing at q lets one large step jump a
  band narrower than the step) and the test is repeated while new axes become critical.
"""

from dataclasses import dataclass

import numpy as np

from .errors import ServoError, finite_array


@dataclass(frozen=True)
class JointLimits:
    """Lower and upper bounds of each joint coordinate and its maximum speed (units/s)."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray

    @classmethod
    def make(cls, lower, upper, max_velocity=None):
        """Checked limits; ``max_velocity`` None means no speed limit; infinite bounds allowed."""
        lower = np.asarray(lower, dtype=float).reshape(-1)
        upper = np.asarray(upper, dtype=float).reshape(-1)
        if lower.shape != upper.shape:
            raise ServoError(f"lower and upper limits differ in size ({lower.size} and {upper.size})")
        if lower.size == 0:
            raise ServoError("the chain has no degree of freedom")
        if np.isnan(lower).any() or np.isnan(upper).any():
            raise ServoError("joint limits contain NaN")
        bad = np.flatnonzero(lower > upper)
        if bad.size:
            i = bad[0]
            raise ServoError(f"joint {i}: the minimum limit {lower[i]:g} is greater than the maximum {upper[i]:g}")
        if max_velocity is None:
            max_velocity = np.full(lower.shape, np.inf)
        else:
            max_velocity = np.broadcast_to(np.asarray(max_velocity, dtype=float), lower.shape).copy()
            if np.isnan(max_velocity).any() or (max_velocity <= 0.0).any():
                raise ServoError("joint speed limits must be positive")
        return cls(lower, upper, max_velocity)

    @classmethod
    def unlimited(cls, n):
        return cls.make(np.full(n, -np.inf), np.full(n, np.inf))

    @property
    def size(self):
        return self.lower.size

    def thresholds(self, rho):
        """Activation thresholds (eq. 7): rho of the range inside each limit (infinite for unlimited axes)."""
        span = self.upper - self.lower
        finite = np.isfinite(span)
        margin = np.where(finite, rho * np.where(finite, span, 0.0), 0.0)
        low = np.where(finite, self.lower + margin, -np.inf)
        high = np.where(finite, self.upper - margin, np.inf)
        return low, high


def joint_limit_cost(q, limits, rho, alpha):
    """h_s of eq. 8 and its gradient with respect to q."""
    low, high = limits.thresholds(rho)
    span = limits.upper - limits.lower
    excess = np.where(q > high, q - high, np.where(q < low, q - low, 0.0))
    safe_span = np.where(np.isfinite(span) & (span > 0), span, 1.0)
    cost = alpha * np.sum(excess * excess / safe_span)
    return cost, 2.0 * alpha * excess / safe_span


def gradient_velocity(q, limits, rho, alpha, gain, kernel):
    """Secondary-task velocity -gain P dh_s/dq, with P the projector onto Ker J1 (eq. 1-2, 7-8).

    ``kernel`` is (E, D): E an orthonormal basis of the null space in scaled coordinates
    and D the per-joint scale (q = D y), so zero-weight joints never move.
    """
    basis, scale = kernel
    _, gradient = joint_limit_cost(q, limits, rho, alpha)
    if not gradient.any() or basis.shape[1] == 0:
        return np.zeros_like(q)
    return -gain * scale * (basis @ (basis.T @ (scale * gradient)))


def braking_weight(position, low_start, low_stop, high_start, high_stop):
    """gamma of eq. 12: 0 at the activation threshold, rising smoothly to 1 at the stop threshold."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_high = (position - high_start) / (high_stop - high_start)
        t_low = (low_start - position) / (low_start - low_stop)
    t = np.clip(np.nan_to_num(np.maximum(t_high, t_low), nan=1.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def redundancy_velocity(q, primary, kernel_basis, limits, rho, rho1, dt, max_rounds=None):
    """Null-space velocity of eq. 9-12 and the mask of axes it had to brake.

    ``primary`` is the main-task velocity (-lambda J1^+ e1); ``kernel_basis`` E (n x n_a)
    spans Ker J1. The returned velocity E b satisfies, for each critical axis k,
    (E b)_k = -gamma_k primary_k in the least-squares sense (a* = F^+ s).
    """
    n = q.size
    critical = np.zeros(n, dtype=bool)
    gamma = np.zeros(n)
    correction = np.zeros(n)
    if kernel_basis.shape[1] == 0:
        return correction, critical
    low_start, high_start = limits.thresholds(rho)
    low_stop, high_stop = limits.thresholds(rho1)
    velocity = primary
    for _ in range(max_rounds or n):
        predicted = q + velocity * dt
        toward = ((predicted > high_start) & (velocity > 0.0)) | ((predicted < low_start) & (velocity < 0.0))
        new = toward & ~critical
        if not new.any():
            break
        gamma[new] = braking_weight(predicted[new], low_start[new], low_stop[new], high_start[new], high_stop[new])
        critical |= new
        F = kernel_basis[critical]
        target = -gamma[critical] * primary[critical]
        coefficients = np.linalg.lstsq(F, target, rcond=1e-10)[0]
        correction = kernel_basis @ coefficients
        velocity = primary + correction
    return correction, critical
