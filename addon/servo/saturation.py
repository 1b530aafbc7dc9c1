"""The final guarantee: no step ever carries a joint past its limit or its speed limit.

Whatever the avoidance method proposed, the joint velocity is made to fit the box
lower_i <= q'_i <= upper_i that the position limits (over the step dt) and the speed
limits allow:

the joint that overshoots most is held at its bound through the null space of the task and
the next one after it (saturation in the null space, SNS: Flacco, De Luca, Khatib, IEEE T-RO
31(3), 2015), and the task's velocity is scaled by the largest factor s that fits. Every
candidate is s p + (null-space motion): the task is scaled as a whole, its image motion exactly
s J1 p, never bent toward another direction. The share s (1: all of it) is reported. A last
clip guards the bounds in every case (rounding).
"""

import numpy as np

#: Relative margin kept inside each bound, so q + q' dt never crosses it by rounding.
BOUND_MARGIN = 1e-12

_all = np.logical_and.reduce


def velocity_bounds(q, limits, dt):
    """The box of joint velocities that keeps q + q' dt inside the limits for this step."""
    inner_lower, inner_upper = limits.inner_bounds(BOUND_MARGIN)
    rate = 1.0 / dt
    lower = np.maximum(limits.min_velocity, (inner_lower - q) * rate)
    upper = np.minimum(limits.max_velocity, (inner_upper - q) * rate)
    # Standing still never crosses a limit: keep 0 allowed for every joint inside its range
    # (rounding may leave q a hair past the shrunk bound after a saturated step).
    inside = (q >= limits.lower) & (q <= limits.upper)
    lower = np.where(inside, np.minimum(lower, 0.0), lower)
    upper = np.where(inside, np.maximum(upper, 0.0), upper)
    inverted = lower > upper
    if inverted.any():
        # On a zero-width range, or outside the range: head for the range, as fast as allowed.
        back = (np.minimum(np.maximum(q, limits.lower), limits.upper) - q) / dt
        back = np.minimum(np.maximum(back, -limits.max_velocity), limits.max_velocity)
        lower[inverted] = upper[inverted] = back[inverted]
    return lower, upper


def step_is_within_limits(q, velocity, limits, dt):
    """True when q + q' dt stays inside the (margin-shrunk) limits and q' within its speed limits."""
    inner_lower, inner_upper = limits.inner_bounds(BOUND_MARGIN)
    predicted = q + velocity * dt
    # ufunc reductions called directly (ndarray.all goes through a Python wrapper): every frame
    return bool(_all(predicted >= inner_lower) and _all(predicted <= inner_upper)
                and _all(np.abs(velocity) <= limits.max_velocity))


def _largest_scale(a, b, lower, upper):
    """Largest s in [0, 1] with lower <= s a + b <= upper for every joint, or -1 if none.

    Bounds are widened by a rounding tolerance here; the caller clips to the exact ones.
    """
    slack = 1e-9 * (1.0 + np.abs(lower) + np.abs(upper))
    lower = lower - slack
    upper = upper + slack
    with np.errstate(divide="ignore", invalid="ignore"):
        s_low = np.where(a > 0, (lower - b) / a, np.where(a < 0, (upper - b) / a, -np.inf))
        s_high = np.where(a > 0, (upper - b) / a, np.where(a < 0, (lower - b) / a, np.inf))
    fixed = a == 0
    if np.any(fixed & ((b < lower) | (b > upper))):
        return -1.0
    low = max(0.0, float(np.max(s_low)))
    high = min(1.0, float(np.min(s_high)))
    return high if high >= low else -1.0


#: Smallest eigenvalue of E_S E_S^T inverted as it is (E_S: the kernel's rows of the joints held at
#: their bounds). Below it the null-space motion that holds those joints is filtered: holding a joint
#: the task nearly fixes would need a null-space swing 1/sqrt(eigenvalue) times larger than the hold.
HOLD_CONDITIONING = 1e-2


def _held_affine(primary, preferred, null_space, scale, held, bounds):
    """(a, b) with q'(s) = s a + b = s p + w + D E c(s) and q'_k(s) = bound_k for every held joint k.

    c(s) is the smallest null-space combination that holds them (the redundancy scheme's a* = F^+ s of
    eq. 10-11, made exact): D E E_S^T (E_S E_S^T)^+ (bounds - s p_S - w_S) / d_S, filtered; with the
    projector P = E E^T that is D P[:, S] (P[S, S])^+ (...) / d_S (``split.kernel_columns``).
    """
    if not held:
        return primary, preferred
    columns = null_space.kernel_columns(held)              # P[:, S] = E E_S^T
    gram = columns[held]                                   # E_S E_S^T (unscaled: diagonal <= 1)
    if len(held) == 1:
        g = float(gram[0, 0])
        inverse = np.array([[1.0 / max(g, HOLD_CONDITIONING)]]) if g > 0.0 else np.zeros((1, 1))
    else:
        values, vectors = np.linalg.eigh(gram)
        inverse = (vectors / np.maximum(values, HOLD_CONDITIONING)) @ vectors.T
    motion = columns @ inverse                             # n x |S|: null motion per unit hold (unscaled)
    d = np.ones(len(held)) if scale is None else scale[held]
    if scale is not None:
        motion = scale[:, None] * motion
    motion = motion / d                                    # per unit velocity of the held joints
    a = primary - motion @ primary[held]
    b = preferred + motion @ (np.asarray(bounds) - preferred[held])
    return a, b


def scale_into_box(primary, secondary, null_space, lower, upper, scale=None):
    """The law's velocity made to fit the box [lower, upper], its task scaled as a whole.

    ``primary`` p: the main task's velocity (its image motion is J1 p); ``secondary`` w: the
    null-space motion the avoidance method and the caller's secondary task want (None: none);
    ``null_space``: the task's split, for Ker J1 D (``kernel_size``, ``kernel_columns``; None when
    the kernel is empty); ``scale`` D.
    Returns (q', s, held mask) with q' = s p + w' + D E c: the task's image motion is exactly
    s J1 p, never bent, and s in [0, 1] is as large as the box allows. The joint that overshoots
    most is held at its bound through the null space (SNS: Flacco, De Luca, Khatib, IEEE T-RO
    31(3), 2015), then the next, while the kernel has room; the wanted null-space motion w is
    dropped when the task cannot be done whole with it. s = 0 (standing still, within the box)
    when nothing else fits.
    """
    n = lower.size
    movable = np.ones(n, dtype=bool) if scale is None else scale > 0.0
    if not movable.all():                                  # weight 0: the joint is locked, it stays
        lower = np.where(movable, lower, np.minimum(lower, 0.0))
        upper = np.where(movable, upper, np.maximum(upper, 0.0))
    room = 0 if null_space is None else null_space.kernel_size
    best_s, best = -1.0, None
    for preferred in ((secondary, None) if secondary is not None else (None,)):
        w = np.zeros(n) if preferred is None else preferred
        held, bounds = [], []
        for _ in range(room + 1):
            a, b = _held_affine(primary, w, null_space, scale, held, bounds)
            s = _largest_scale(a, b, lower, upper)
            if s > best_s + 1e-12:
                best_s, best = s, s * a + b
            if s >= 1.0 or len(held) >= room:
                break
            velocity = a + b
            over = np.maximum(velocity - upper, lower - velocity)
            over[held] = -np.inf
            over[~movable] = -np.inf
            worst = int(np.argmax(over))
            if over[worst] <= 0.0:
                break
            held.append(worst)
            bounds.append(upper[worst] if velocity[worst] > upper[worst] else lower[worst])
        if best_s >= 1.0:
            break
    if best is None:
        best_s, best = 0.0, np.minimum(np.maximum(np.zeros(n), lower), upper)
    velocity = np.minimum(np.maximum(best, lower), upper)
    tolerance = 1e-9 * (1.0 + np.abs(velocity))
    saturated = (velocity <= lower + tolerance) | (velocity >= upper - tolerance)
    return velocity, min(max(best_s, 0.0), 1.0), saturated & movable


def bounded_least_squares(A, b, lower, upper, scale, damping, max_iterations=None):
    """x in [lower, upper] minimizing |A (x / scale) - b|^2 + damping^2 |x / scale|^2 (active set).

    ``A`` is J1 D (columns scaled by ``scale`` D); joints of scale 0 are locked and stay still, as in
    ``scale_into_box``, even outside their range (where the box would push them back in). The small
    ``damping`` (the law passes 1e-9 x the largest singular value) makes the solution unique:
    the smallest motion among equals. The box bounds the motion.
    Follows Stark and Parker's bounded-variable least squares.
    """
    n = lower.size
    movable = (scale > 0.0) & (lower < upper)
    safe_scale = np.where(scale > 0.0, scale, 1.0)
    lo = np.where(movable, lower / safe_scale, 0.0)
    hi = np.where(movable, upper / safe_scale, 0.0)
    # a joint that cannot move keeps its one velocity; a locked one (scale 0) stays, even outside its range
    still = np.where(scale > 0.0, np.minimum(np.maximum(0.0, lower), upper) / safe_scale, 0.0)
    y = np.where(movable, np.minimum(np.maximum(0.0, lo), hi), still)
    augmented = np.vstack([A, damping * np.eye(n)])
    target = np.concatenate([b, np.zeros(n)])
    free = movable & (y > lo) & (y < hi)
    for _ in range(max_iterations or 4 * n + 10):
        candidate = y.copy()
        if free.any():
            rest = target - augmented[:, ~free] @ y[~free]
            candidate[free] = np.linalg.lstsq(augmented[:, free], rest, rcond=None)[0]
        direction = candidate - y
        low_hit = free & (candidate < lo)
        high_hit = free & (candidate > hi)
        if low_hit.any() or high_hit.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                steps = np.where(low_hit, (lo - y) / direction, np.where(high_hit, (hi - y) / direction, np.inf))
            alpha = float(np.clip(np.min(steps), 0.0, 1.0))
            y = np.minimum(np.maximum(y + alpha * direction, lo), hi)
            stopped = free & ((y <= lo + 1e-15) | (y >= hi - 1e-15)) & (low_hit | high_hit)
            stopped[int(np.argmin(steps))] = True
            free &= ~stopped
            continue
        y = candidate
        pull = augmented.T @ (target - augmented @ y)      # -gradient of the objective
        release = movable & ~free & (((y <= lo) & (pull > 1e-12)) | ((y >= hi) & (pull < -1e-12)))
        if not release.any():
            break
        free[int(np.argmax(np.where(release, np.abs(pull), -1.0)))] = True
    return np.where(movable, y * safe_scale, still * safe_scale)
