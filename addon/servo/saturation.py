"""The final guarantee: no step ever carries a joint past its limit or its speed limit.

Whatever the avoidance method proposed, the joint velocity is made to fit the box
lower_i <= q'_i <= upper_i that the position limits (over the step dt) and the speed
limits allow:

1. saturation in the null space (SNS: Flacco, De Luca, Khatib, IEEE T-RO 31(3), 2015):
   the joint that overshoots most is held at its bound and the task is redistributed
   over the others, keeping the avoidance method's null-space motion; when no set of
   free joints does the whole task, the task velocity is scaled by the largest factor
   that fits;
2. when SNS cannot do the whole task, the bounded least-squares velocity (an active-set
   method): the most of the task the box allows, even if not along its exact
   direction, so the error still decreases where SNS's greedy choice of joints would
   stall in a corner of the limits. The better of the two is taken.

The share of the wanted task rate achieved (1: all of it) is reported. A last clip
guards the bounds in every case.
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


def saturate_in_null_space(task_jacobian, task_rate, secondary, scale, lower, upper, tolerance=1e-10):
    """SNS: joint velocities within [lower, upper] that do as much of ``task_rate`` as they can.

    ``task_jacobian`` J1 (m x n, full rank), ``task_rate`` the wanted d e1/dt (m,),
    ``secondary`` a preferred null-space velocity (n,), ``scale`` the per-joint weights
    D of the weighted pseudo-inverse. Returns (q', progress, saturated mask), progress
    being the share of the wanted rate achieved along its direction (1: all of it).

    The joint that overshoots most is held at its bound and the task redistributed over
    the free joints, each candidate scaled by the largest factor that fits. When the
    free joints can no longer do the whole task, the least-squares share they can do is
    taken instead (so the error still decreases at a corner of the limits), without the
    secondary velocity, which is then no longer free of effect on the task.
    """
    n = lower.size
    m = task_jacobian.shape[0]
    wanted_norm2 = float(task_rate @ task_rate)

    def progress(velocity, s):
        if wanted_norm2 < 1e-30:
            return s
        return float(task_rate @ (task_jacobian @ velocity)) / wanted_norm2

    still = np.minimum(np.maximum(np.zeros(n), lower), upper)
    best = (still, progress(still, 0.0))
    saturated = np.zeros(n, dtype=bool)
    fixed_velocity = np.zeros(n)
    for use_secondary in (True, False):
        if not use_secondary and best[1] >= 1.0 - 1e-12:
            break
        saturated[:] = False
        fixed_velocity[:] = 0.0
        for _ in range(n + 1):
            free_scale = np.where(saturated, 0.0, scale)
            u, singular, vt = np.linalg.svd(task_jacobian * free_scale, full_matrices=False)
            if singular.size == 0 or singular[0] < 1e-12:
                break
            rank = int(np.count_nonzero(singular > tolerance * singular[0]))
            # K = D_free (J1 D_free)^+ : the weighted (least-squares) pseudo-inverse on the free joints
            K = free_scale[:, None] * (vt[:rank].T @ (u[:, :rank].T / singular[:rank, None]))
            a = K @ task_rate
            b = fixed_velocity - K @ (task_jacobian @ fixed_velocity)
            if use_secondary and rank == m:
                free_wanted = np.where(saturated, 0.0, secondary)
                b += free_wanted - K @ (task_jacobian @ free_wanted)
            s = _largest_scale(a, b, lower, upper)
            if s >= 0.0:
                candidate = s * a + b
                achieved = progress(candidate, s)
                if achieved > best[1] + 1e-12:
                    best = (candidate, achieved)
                if s >= 1.0:
                    break
            velocity = a + b
            over = np.maximum(velocity - upper, lower - velocity)
            over[saturated] = -np.inf
            worst = int(np.argmax(over))
            if over[worst] <= 0.0:
                break
            saturated[worst] = True
            fixed_velocity[worst] = upper[worst] if velocity[worst] > upper[worst] else lower[worst]
    if best[1] < 1.0 - 1e-9:
        fallback = bounded_least_squares(task_jacobian * scale, task_rate, lower, upper, scale)
        achieved = progress(fallback, 0.0)
        if achieved > best[1] + 1e-9:
            best = (fallback, achieved)
    velocity = np.minimum(np.maximum(best[0], lower), upper)
    tolerance = 1e-9 * (1.0 + np.abs(velocity))
    held = (velocity <= lower + tolerance) | (velocity >= upper - tolerance)
    return velocity, min(max(best[1], 0.0), 1.0), held


def bounded_least_squares(A, b, lower, upper, scale, regularization=1e-8, max_iterations=None):
    """x in [lower, upper] minimizing |A (x / scale) - b|^2 + eps |x / scale|^2 (active set).

    ``A`` is J1 D (columns scaled by ``scale`` D); joints of scale 0 stay still. The small
    regularization makes the solution unique (the smallest motion among equals).
    Follows Stark and Parker's bounded-variable least squares.
    """
    n = lower.size
    movable = (scale > 0.0) & (lower < upper)
    safe_scale = np.where(scale > 0.0, scale, 1.0)
    lo = np.where(movable, lower / safe_scale, 0.0)
    hi = np.where(movable, upper / safe_scale, 0.0)
    still = np.minimum(np.maximum(0.0, lower), upper) / safe_scale
    y = np.where(movable, np.minimum(np.maximum(0.0, lo), hi), still)
    weight = np.sqrt(regularization) * max(1.0, float(np.abs(A).max()))
    augmented = np.vstack([A, weight * np.eye(n)])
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
