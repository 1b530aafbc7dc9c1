"""The final guarantee: no step ever carries a joint past its limit or its speed limit.

Whatever the avoidance method proposed, the joint velocity is made to fit the box
lower_i <= q'_i <= upper_i that the position limits (over the step dt) and the speed
limits allow, by saturation in the null space (SNS: Flacco, De Luca, Khatib, IEEE T-RO
31(3), 2015): the joint that overshoots most is fixed at its bound and the task is
redistributed over the others; when no set of free joints can do the whole task, the
task velocity is scaled down by the largest factor s in [0, 1] that fits, and s is
reported. A last clip guards the bound even when the task cannot move at all.
"""

import numpy as np

#: Relative margin kept inside each bound, so q + q' dt never crosses it by rounding.
BOUND_MARGIN = 1e-12


def velocity_bounds(q, limits, dt):
    """The box of joint velocities that keeps q + q' dt inside the limits for this step."""
    inner_lower, inner_upper = limits.inner_bounds(BOUND_MARGIN)
    rate = 1.0 / dt
    lower = np.maximum(limits.min_velocity, (inner_lower - q) * rate)
    upper = np.minimum(limits.max_velocity, (inner_upper - q) * rate)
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
    return bool(((predicted - inner_lower) * (inner_upper - predicted) >= 0.0).all()
                and (np.abs(velocity) <= limits.max_velocity).all())


def _largest_scale(a, b, lower, upper):
    """Largest s in [0, 1] with lower <= s a + b <= upper for every joint, or -1 if none."""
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
    """SNS: joint velocities within [lower, upper] doing s * task_rate, s as large as possible.

    ``task_jacobian`` J1 (m x n, full rank), ``task_rate`` the wanted d e1/dt (m,),
    ``secondary`` a preferred null-space velocity (n,), ``scale`` the per-joint weights
    D of the weighted pseudo-inverse. Returns (q', s, saturated mask).
    """
    n = lower.size
    m = task_jacobian.shape[0]
    saturated = np.zeros(n, dtype=bool)
    fixed_velocity = np.zeros(n)
    best = None
    for use_secondary in (True, False):
        if not use_secondary and best is not None and best[1] >= 1.0:
            break
        saturated[:] = False
        fixed_velocity[:] = 0.0
        wanted = secondary if use_secondary else np.zeros(n)
        for _ in range(n + 1):
            free_scale = np.where(saturated, 0.0, scale)
            reduced = task_jacobian * free_scale
            u, singular, vt = np.linalg.svd(reduced, full_matrices=False)
            if singular.size == 0 or singular[0] < 1e-12 or np.count_nonzero(singular > tolerance * singular[0]) < m:
                break
            # K = D_free (J1 D_free)^+ : the weighted pseudo-inverse on the free joints
            K = free_scale[:, None] * (vt.T @ (u.T / singular[:, None]))
            a = K @ task_rate
            free_wanted = np.where(saturated, 0.0, wanted)
            b = fixed_velocity - K @ (task_jacobian @ fixed_velocity) + free_wanted - K @ (task_jacobian @ free_wanted)
            s = _largest_scale(a, b, lower, upper)
            if s >= 0.0 and (best is None or s > best[1] + 1e-12):
                best = (s * a + b, s, saturated.copy())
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
    if best is None:
        return np.zeros(n).clip(lower, upper), 0.0, np.ones(n, dtype=bool)
    velocity, s, mask = best
    return np.minimum(np.maximum(velocity, lower), upper), s, mask
