"""Joint limits and the two ways the paper keeps a chain inside them (eq. 7-12).

``JointLimits`` holds the box [lower, upper] of each joint coordinate and its speed limit.

* ``gradient_velocity``: the classical secondary task, the gradient of the cost h_s of
  eq. 8 with activation thresholds at rho of the range from each limit (eq. 7),
  projected onto the null space of the main task (eq. 1-2).
* ``redundancy_velocity``: the paper's scheme (eq. 9-12): in Ker J1 (a basis E, never formed), find
  the combination a* = F^+ s that stops, with the smooth weights gamma_k of eq. 12, the
  motion of every axis that is in its critical zone and moving toward its limit. The
  zone is tested at the predicted q + q' dt (testing at q lets one large step jump a
  band narrower than the step) and the test is repeated while new axes become critical.
"""

from dataclasses import dataclass
import math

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
        floats, cached: ``check_step`` reads them every frame."""
        key = ("rows", rho, relative_margin)
        cache = self._cache
        found = cache.get(key)
        if found is None:
            columns = (*self.thresholds(rho), *self.inner_bounds(relative_margin), self.max_velocity)
            found = cache[key] = list(zip(*(a.tolist() for a in columns)))
        return found

    @property
    def speeds_only(self):
        """The speed limits as a list when no joint has a finite position limit (a rig without Limit
        Rotation: only the speeds can bind, and no joint is ever near a limit), else None; cached."""
        found = self.__dict__.get("_speeds_only", False)
        if found is False:
            free = not (np.isfinite(self.lower).any() or np.isfinite(self.upper).any())
            found = self.__dict__["_speeds_only"] = self.max_velocity.tolist() if free else None
        return found

    def threshold_rows(self, rho):
        """Per joint, the (lower, upper) activation thresholds at rho (eq. 7) as Python floats, cached."""
        key = ("zones", rho)
        cache = self._cache
        found = cache.get(key)
        if found is None:
            found = cache[key] = list(zip(*(a.tolist() for a in self.thresholds(rho))))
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


def gradient_velocity(q, limits, rho, alpha, gain, null_space, scale=None):
    """Secondary-task velocity -gain P dh_s/dq, with P the projector onto Ker J1 (eq. 1-2, 7-8).

    ``null_space``: the task's split (``project``: P in scaled coordinates, q = D y); ``scale``: the
    per-joint scale D (None for no scaling), so zero-weight joints never move: -gain D P D dh_s/dq.
    Returns None when no axis is past a threshold.
    """
    _, gradient = joint_limit_cost(q, limits, rho, alpha)
    if not gradient.any() or null_space.kernel_size == 0:
        return None
    if scale is None:
        return -gain * null_space.project(gradient)
    return -gain * scale * null_space.project(scale * gradient)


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


#: the image motion the braking may leak out of the kernel, relative to the task's: the braked axes'
#: Gram eigenvalues within ``LEAK`` of what the projector's rounding can make are not inverted
LEAK = 1e-4


def rounding_floor(null_space):
    """The eigenvalue of the braked axes' Gram (D P D)[S, S] below which it is the projector's rounding.

    e = ``projector_error`` bounds how far the image sees the projector off, |H D (P - P_exact)| <=
    sigma_max e (on the l x l path e is taken from eps kappa^2 until the row basis is refined, which
    over-states it by about kappa). The combination y = (F F^T)^+ s carries that error into the step's
    image motion: at most sigma_max e |s| / lambda for an eigenvalue lambda. The brake's targets s are
    parts of the step before braking (the main task's, |s| <= |lambda e1| / sigma_min, and the
    caller's secondary task in the kernel): so an eigenvalue at least kappa e / LEAK (kappa =
    sigma_max / sigma_min) leaks at most about LEAK of the task's image motion. With a joint scale D
    the Gram's entries carry e d_i d_j: the floor is then times the largest d_i^2 of the braked axes.
    A real share below the floor is not braked in the kernel: the final guarantee holds that joint
    (``saturation.scale_into_box``)."""
    return null_space.top / null_space.smallest * null_space.projector_error / LEAK


def _minimum_norm_combination(gram, targets, rank, floor=0.0):
    """(y, cut): y with F F^T y = s for the rows F of the braked axes (so a* = F^T y = F^+ s, eq. 11), from their
    Gram matrix ``gram`` = F F^T, with closed forms for the one- and two-axis cases met nearly every frame.

    Only the directions of F F^T above ``floor`` (``rounding_floor``) are inverted: below it, an
    eigenvalue is the rounding of the kernel's projector, not a direction the kernel can brake in. A
    joint the task fixes (its row of the kernel 0) showed 1.9e-11 of it, and its inverse threw the step
    out of the null space: an image motion 19 times the task's, in another direction.
    ``rank``: the most F can have, the kernel's size. With more braked axes than that, F F^T is singular
    by construction; its smallest eigenvalues are only that rounding (the Minetest player on Blender
    4.3: an image motion 65 times the task's, the error 2.7e-5 -> 1.9e-4). So at most the ``rank``
    largest are inverted. ``cut``: a direction was left out by ``floor`` alone."""
    count = len(targets)
    if rank <= 0:
        return np.zeros(count), False
    if count == 1:
        g = float(gram[0, 0])
        if g > floor and g > 1e-20:
            return np.array([targets[0] / g]), False
        return np.zeros(1), g > 1e-20
    if count == 2 and rank >= 2:
        g00, g01, g11 = float(gram[0, 0]), float(gram[0, 1]), float(gram[1, 1])
        det = g00 * g11 - g01 * g01
        half = 0.5 * (g00 + g11)
        smallest = half - math.sqrt(max(half * half - det, 0.0))         # the 2 x 2 Gram's smaller eigenvalue
        if smallest > floor and det > 1e-10 * g00 * g11:
            return np.array([(g11 * targets[0] - g01 * targets[1]) / det,
                             (g00 * targets[1] - g01 * targets[0]) / det]), False
    values, vectors = np.linalg.eigh(gram)                # ascending
    kept = vectors[:, count - min(rank, count):]
    top = values[count - min(rank, count):]
    above_rounding = top > 1e-12 * max(float(values[-1]), 1e-300)
    usable = above_rounding & (top > floor)
    kept, top = kept[:, usable], top[usable]
    return kept.dot(kept.T.dot(np.asarray(targets, dtype=float)) / top), bool((above_rounding & ~usable).any())


def _braking(null_space, joints, targets, scale, floor):
    """(D E a*, whether a direction was left out under ``floor``) for the braked ``joints`` (eq. 11):
    Q[:, S] (Q[S, S])^+ s with Q = D P D, the directions of Q[S, S] under ``floor`` (times the largest
    d_S^2, the scale of its entries' error) left out."""
    columns = null_space.kernel_columns(joints)
    if scale is not None:
        held = scale.take(joints)
        columns = scale[:, None] * columns * held
        floor = floor * float(held.max()) ** 2
    combination, cut = _minimum_norm_combination(columns.take(joints, axis=0), targets, null_space.kernel_size, floor)
    return columns.dot(combination), cut


def check_step(velocity, dt, q, rows, skip=()):
    """(within, critical) for a step q' (``velocity``, a list) of length ``dt`` from joints ``q`` (a list).

    within: q + q' dt stays inside the (margin-shrunk) limits and q' within its speed limits (the final
    guarantee would keep the step as it is). critical: the axes k (not in ``skip``) the step takes past
    an activation threshold toward its limit (eq. 12, tested at q + q' dt): the step exceeds
    max(threshold - q, 0) upward or is below min(threshold - q, 0) downward. ``rows``:
    ``JointLimits.check_rows``. A chain's few joints: one plain pass (a dozen numpy calls cost more).
    """
    within = True
    critical = []
    for k, (v, x, (low, high, inner_low, inner_high, top)) in enumerate(zip(velocity, q, rows)):
        step = v * dt
        room = high - x
        if (step > (room if room > 0.0 else 0.0) or step < (low - x if low < x else 0.0)) and k not in skip:
            critical.append(k)
        if within and not (inner_low <= x + step <= inner_high and -top <= v <= top):
            within = False                  # (also for NaN)
    return within, critical


def redundancy_velocity(q, primary, null_space, limits, rho, rho1, dt, scale=None, critical=None, max_rounds=None,
                        rows=None, lists=None):
    """Null-space velocity of eq. 9-12 (or None when no axis is critical), the critical-axes mask, and
    whether primary + that velocity is ``within`` the limits (``check_step``; None when not tested).

    ``primary`` is the main-task velocity (-lambda J1^+ e1); ``null_space`` the task's split
    (``kernel_size``, ``kernel_columns``: P[:, S] of the projector P = E E^T on Ker J1; None for an
    empty kernel) and ``scale`` the per-joint scale D (None: none), the null-space motions being D E b.
    The returned velocity D E b satisfies, for each critical axis k, (D E b)_k = -gamma_k primary_k in
    the least-squares sense (a* = F^+ s with F = (D E)_S, eq. 11), computed as Q[:, S] (Q[S, S])^+ s with
    Q = D P D, since (D E) F^+ = Q[:, S] Q[S, S]^+ for any orthonormal basis E. An axis is critical
    when, at the predicted q + q' dt, it is past its activation threshold and moving toward its
    limit; gamma_k is taken at that predicted position. ``critical``: those axes when the caller has
    found them already (``check_step``), else they are found here; ``rows``: ``limits.check_rows(rho, m)``
    (any margin m: only the thresholds are used here; the margin is that of ``within``); ``lists``:
    (q, primary) as lists when the caller has them.
    """
    if rows is None:
        rows = limits.check_rows(rho, 0.0)
    x, velocity = lists if lists is not None else (q.tolist(), primary.tolist())
    if critical is None:
        critical = check_step(velocity, dt, x, rows)[1]
    mask = np.zeros(q.size, dtype=bool)
    if not critical:
        return None, mask, None
    for k in critical:
        mask[k] = True
    if null_space is None or null_space.kernel_size == 0:
        return None, mask, None
    stops = limits.threshold_rows(rho1)
    floor = rounding_floor(null_space)
    wanted = velocity                                     # q'1 (the loop rebinds velocity)
    joints, targets = [], []
    new = critical
    correction = None
    within = None
    for _ in range(max_rounds or q.size):
        for k in new:
            (low_start, high_start, *_), (low_stop, high_stop) = rows[k], stops[k]
            gamma = braking_weight(x[k] + velocity[k] * dt, low_start, low_stop, high_start, high_stop)
            joints.append(k)
            targets.append(-gamma * wanted[k])           # eq. 12: (D E a)_k = -gamma_k q'1_k
        correction, cut = _braking(null_space, joints, targets, scale, floor)
        if cut and null_space.refine():       # a share under the floor: is it the rounding? ask the exact projector
            floor = rounding_floor(null_space)
            correction, _ = _braking(null_space, joints, targets, scale, floor)
        velocity = (primary + correction).tolist()
        within, new = check_step(velocity, dt, x, rows, joints)
        if not new:
            break
        for k in new:
            mask[k] = True
    return correction, mask, within
