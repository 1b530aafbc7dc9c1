"""The bake's one-point loop steps with ``law.plain_main_step`` (plain Python, one or two rows, only the
main task): wherever it takes a step, it is the general ``servo_step``'s, and bad input goes to the
general path, which explains it."""

import numpy as np
import pytest

from addon.servo import JointLimits, ServoSettings, servo_step
from addon.servo import law


def _plain(H, error, q, dt, limits, settings, weights, feature_velocity):
    """``law.plain_main_step`` (the bake's one-point loop) on the general path's inputs, or None."""
    usable, plain_weights = law.plain_weights(weights, q.size)
    if not usable:
        return None
    velocity = law.plain_main_step(H.tolist(), error.tolist(), q.tolist(), dt, limits, settings, plain_weights,
                                   None if feature_velocity is None else feature_velocity.tolist())
    return None if velocity is None else np.array(velocity)


def _problems(rows, count=300, seed=0):
    rng = np.random.default_rng(seed + rows)
    for trial in range(count):
        n = int(rng.integers(rows + 1, 12))
        H = rng.normal(size=(rows, n)) * rng.choice([0.05, 1.0, 20.0])
        lower = -rng.uniform(0.2, 1.5, n)
        upper = rng.uniform(0.2, 1.5, n)
        # joints anywhere in their range: many steps have axes in the critical zone or saturate
        q = lower + (upper - lower) * rng.uniform(0.0, 1.0, n)
        limits = JointLimits.make(lower, upper, rng.uniform(0.5, 4.0, n))
        error = rng.normal(size=rows) * rng.choice([0.01, 0.3])
        weights = rng.uniform(0.0, 3.0, n) if trial % 3 == 0 else None
        if weights is not None:
            weights[0] = max(weights[0], 0.1)
        feature_velocity = rng.normal(size=rows) * 0.1 if trial % 2 else None
        secondary = rng.normal(size=n) * 0.2 if trial % 5 == 0 else None
        yield H, error, q, limits, weights, feature_velocity, secondary


@pytest.mark.parametrize("method", ["NONE", "GRADIENT", "REDUNDANCY"])
def test_the_plain_python_step_is_the_general_step(method):
    settings = ServoSettings(gain=4.0, method=method)
    problems = [p for rows in (1, 2) for p in _problems(rows, count=400, seed=7)]
    taken = [_plain(H, e, q, 1 / 24, lim, settings, w, fv) if z is None else None
             for H, e, q, lim, w, fv, z in problems]
    general = [servo_step(H, e, q, 1 / 24, lim, settings, w, fv) for H, e, q, lim, w, fv, z in problems]
    used = 0
    for small, reference in zip(taken, general):
        if small is None:
            continue
        used += 1
        np.testing.assert_allclose(small, reference.velocity, rtol=1e-9, atol=1e-12)
        assert reference.task_scale == 1.0 and not reference.bent
        assert not reference.critical.any() and not reference.saturated.any()
    assert used > 50, used            # the plain-Python step was taken, not only refused
    # every step the general path does plainly (nothing braked, nothing held) the fast one takes too
    plain = sum(1 for (H, e, q, lim, w, fv, z), r in zip(problems, general)
                if z is None and not r.critical.any() and not r.saturated.any() and r.task_scale == 1.0
                and (method != "GRADIENT" or ((q >= lim.thresholds(0.1)[0]) & (q <= lim.thresholds(0.1)[1])).all()))
    assert used >= 0.9 * plain, (used, plain)


@pytest.mark.parametrize("bad", ["nan H", "nan error", "nan q", "zero dt", "zero weights", "shape", "zero H"])
def test_bad_input_goes_to_the_general_path_that_explains_it(bad):
    n = 6
    H, error, q = np.full((2, n), 0.1), np.array([0.01, -0.02]), np.zeros(n)
    H[1, 0] = -0.3
    limits = JointLimits.make(-np.ones(n), np.ones(n))
    weights, dt = None, 1 / 24
    if bad == "nan H":
        H[0, 2] = np.nan
    elif bad == "nan error":
        error[1] = np.nan
    elif bad == "nan q":
        q[3] = np.inf
    elif bad == "zero dt":
        dt = 0.0
    elif bad == "zero weights":
        weights = np.zeros(n)
    elif bad == "shape":
        error = np.zeros(3)
    else:
        H[:] = 0.0
    assert _plain(H, error, q, dt, limits, ServoSettings(), weights, None) is None
    with pytest.raises(law.ServoError):
        servo_step(H, error, q, dt, limits, ServoSettings(), weights)
