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

from .errors import ServoError

_any = np.logical_or.reduce        # ndarray.any without its Python wrapper: the law calls it every frame


@dataclass(frozen=True)
class JointLimits:
    """Lower and upper bounds of each joint coordinate and its maximum speed (units/s)."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray

    def __post_init__(self):
        # derived arrays (thresholds, bounds), computed once: the law asks for them every frame
        object.__setattr__(self, "_cache", {})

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

    def check_rows(self, rho, relative_margin):
        """Per joint, (activation lower, activation upper, inner lower, inner upper, max speed) as Python
        floats, cached: the law's acceptance test of a step reads them every frame (``law._accepted``)."""
        key = ("rows", rho, relative_margin)
        cache = self._cache
        found = cache.get(key)
        if found is None:
            columns = (*self.thresholds(rho), *self.inner_bounds(relative_margin), self.max_velocity)
            found = cache[key] = list(zip(*(a.tolist() for a in columns)))
        return found

    def inner_bounds(self, relative_margin):
        """The limits moved inward by relative_margin * (1 + |limit|) (never past each other)."""
        key = ("inner", relative_margin)
        cache = self._cache
        found = cache.get(key)
        if found is None:
            with np.errstate(invalid="ignore"):
                middle = 0.5 * (self.lower + self.upper)
                lower = np.where(np.isfinite(self.lower), self.lower + relative_margin * (1 + np.abs(self.lower)), self.lower)
                upper = np.where(np.isfinite(self.upper), self.upper - relative_margin * (1 + np.abs(self.upper)), self.upper)
                squeezed = lower > upper
            lower[squeezed] = upper[squeezed] = middle[squeezed]
            found = cache[key] = (lower, upper)
        return found

    @property
    def min_velocity(self):
        """-max_velocity, kept: the bounds are built every frame."""
        found = self.__dict__.get("_min_velocity")
        if found is None:
            found = self.__dict__["_min_velocity"] = -self.max_velocity
        return found

    @property
    def cost_span(self):
        """Delta q of eq. 8 per axis (1 where the range is empty or infinite, whose cost is 0)."""
        found = self.__dict__.get("_cost_span")
        if found is None:
            span = self.upper - self.lower
            found = self.__dict__["_cost_span"] = np.where(np.isfinite(span) & (span > 0), span, 1.0)
        return found

    def thresholds(self, rho):
        """Activation thresholds (eq. 7): rho of the range inside each limit (infinite for unlimited axes).

        Cached per rho: the law asks for the same thresholds every frame.
        """
        cache = self._cache
        found = cache.get(rho)
        if found is None:
            span = self.upper - self.lower
            finite = np.isfinite(span)
            margin = rho * np.where(finite, span, 0.0)
            found = (np.where(finite, self.lower + margin, -np.inf), np.where(finite, self.upper - margin, np.inf))
            cache[rho] = found
        return found


def joint_limit_cost(q, limits, rho, alpha):
    """h_s of eq. 8 and its gradient with respect to q."""
    low, high = limits.thresholds(rho)
    excess = np.maximum(q - high, 0.0) + np.minimum(q - low, 0.0)   # s_i of eq. 8
    per_span = excess / limits.cost_span
    return alpha * float(excess @ per_span), 2.0 * alpha * per_span


def gradient_velocity(q, limits, rho, alpha, gain, kernel):
    """Secondary-task velocity -gain P dh_s/dq, with P the projector onto Ker J1 (eq. 1-2, 7-8).

    ``kernel`` is (E, D): E an orthonormal basis of the null space in scaled coordinates
    and D the per-joint scale (q = D y, None for no scaling), so zero-weight joints never
    move. Returns None when no axis is past a threshold.
    """
    basis, scale = kernel
    _, gradient = joint_limit_cost(q, limits, rho, alpha)
    if not gradient.any():
        return None
    basis = basis() if callable(basis) else basis
    if basis.shape[1] == 0:
        return None
    if scale is None:
        return -gain * (basis @ (basis.T @ gradient))
    return -gain * scale * (basis @ (basis.T @ (scale * gradient)))


def braking_weight(position, low_start, low_stop, high_start, high_stop):
    """gamma of eq. 12 for one axis: 0 at the activation threshold, rising smoothly to 1 at the stop threshold."""
    if position > high_start:
        band, depth = high_stop - high_start, position - high_start
    else:
        band, depth = low_start - low_stop, low_start - position
    if band <= 0.0:
        return 1.0
    t = min(max(depth / band, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def _minimum_norm_solution(rows, targets):
    """a* = F^+ s (eq. 11) for F given as a list of rows, with closed forms for the one- and
    two-axis cases met nearly every frame."""
    if len(rows) == 1:
        f0 = rows[0]
        norm2 = float(f0 @ f0)
        return f0 * (targets[0] / norm2) if norm2 > 1e-20 else f0 * 0.0
    if len(rows) == 2 and rows[0].size >= 2:
        f0, f1 = rows
        g00, g01, g11 = float(f0 @ f0), float(f0 @ f1), float(f1 @ f1)
        det = g00 * g11 - g01 * g01
        if det > 1e-10 * g00 * g11:
            y0 = (g11 * targets[0] - g01 * targets[1]) / det
            y1 = (g00 * targets[1] - g01 * targets[0]) / det
            return y0 * f0 + y1 * f1
    return np.linalg.lstsq(np.array(rows), np.array(targets), rcond=1e-10)[0]


def redundancy_velocity(q, primary, kernel_basis, limits, rho, rho1, dt, max_rounds=None):
    """Null-space velocity of eq. 9-12 (or None when no axis is critical) and the critical-axes mask.

    ``primary`` is the main-task velocity (-lambda J1^+ e1); ``kernel_basis`` E (n x n_a)
    spans Ker J1 (E E^T its projector; or a function giving E, called only when an axis
    is critical; None for an empty kernel). The returned velocity E b satisfies, for each critical axis k,
    (E b)_k = -gamma_k primary_k in the least-squares sense (a* = F^+ s). An axis is
    critical when, at the predicted q + q' dt, it is past its activation threshold and
    moving toward its limit; gamma_k is taken at that predicted position.
    """
    low_start, high_start = limits.thresholds(rho)
    # Past a threshold at q + q' dt and moving toward that limit <=> the step q' dt
    # exceeds max(threshold - q, 0) (upward) or is below min(threshold - q, 0) (downward).
    room_up = np.maximum(high_start - q, 0.0)
    room_down = np.minimum(low_start - q, 0.0)
    step = primary * dt
    critical = (step > room_up) | (step < room_down)
    if kernel_basis is None or not _any(critical):
        return None, critical
    if callable(kernel_basis):
        kernel_basis = kernel_basis()
    if kernel_basis.shape[1] == 0:
        return None, critical
    low_stop, high_stop = limits.thresholds(rho1)
    rows, targets = [], []
    new = critical.nonzero()[0].tolist()
    correction = None
    for _ in range(max_rounds or q.size):
        for k in new:
            gamma = braking_weight(q[k] + step[k], low_start[k], low_stop[k], high_start[k], high_stop[k])
            rows.append(kernel_basis[k])
            targets.append(-gamma * primary[k])          # eq. 12: (E a)_k = -gamma_k q'1_k
        correction = kernel_basis @ _minimum_norm_solution(rows, targets)
        step = (primary + correction) * dt
        toward = (step > room_up) | (step < room_down)
        toward &= ~critical
        if not _any(toward):
            break
        new = toward.nonzero()[0].tolist()
        critical |= toward
    return correction, critical
