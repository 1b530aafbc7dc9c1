"""The law's two ways of splitting H: the closed-form Gram inverse (law._gram_inverse) used for one or
two independent rows gives the same joint velocity as the SVD, in every branch of the law."""

import numpy as np
import pytest

from addon.servo import JointLimits, ServoSettings, servo_step
from addon.servo import law
from addon.servo.saturation import velocity_bounds


def _by_svd(monkeypatch):
    monkeypatch.setattr(law, "_gram_inverse", lambda Hs, tolerance: None)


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


@pytest.mark.parametrize("rows", [1, 2])
@pytest.mark.parametrize("method", ["NONE", "GRADIENT", "REDUNDANCY"])
def test_the_gram_path_steps_as_the_svd(monkeypatch, rows, method):
    settings = ServoSettings(gain=4.0, method=method)
    problems = list(_problems(rows))
    fast = [servo_step(H, e, q, 1 / 24, lim, settings, w, fv, z) for H, e, q, lim, w, fv, z in problems]
    _by_svd(monkeypatch)
    reference = [servo_step(H, e, q, 1 / 24, lim, settings, w, fv, z) for H, e, q, lim, w, fv, z in problems]
    critical = saturated = differ = 0
    for a, b, (H, e, q, lim, w, fv, z) in zip(fast, reference, problems):
        assert a.rank == b.rank
        critical += bool(a.critical.any())
        if not (a.saturated.any() or b.saturated.any()):
            np.testing.assert_allclose(a.velocity, b.velocity, rtol=1e-7, atol=1e-9)
            assert a.task_scale == b.task_scale == 1.0 and (a.critical == b.critical).all()
            continue
        # Held at the limits, the final guarantee's greedy choice of joints may break a near tie
        # the other way after rounding: then both steps stay within the bounds and do about as much.
        saturated += 1
        lower, upper = velocity_bounds(q, lim, 1 / 24)
        for result in (a, b):
            assert (result.velocity >= lower - 1e-9).all() and (result.velocity <= upper + 1e-9).all()
        if not np.allclose(a.velocity, b.velocity, rtol=1e-7, atol=1e-9):
            differ += 1
            assert abs(a.task_scale - b.task_scale) < 0.05
    if method == "REDUNDANCY":
        assert critical > 20          # the avoidance's branch was exercised, not only the plain step
    assert saturated > 5              # and the final guarantee's
    assert differ <= max(1, saturated // 20), (differ, saturated)


def test_nearly_dependent_rows_are_left_to_the_svd():
    # two rows 1e-8 apart in direction: the Gram matrix would square their condition number
    H = np.array([[1.0, 0.5, 0.2, 0.0], [1.0, 0.5, 0.2 + 1e-8, 0.0]])
    assert law._gram_inverse(H, 1e-6) is None
    assert servo_step(H, np.array([0.01, 0.01]), np.zeros(4), 1 / 24).rank == 1      # the SVD's rank
    H = np.array([[1.0, 0.5, 0.2, 0.0], [0.0, 0.5, -0.2, 1.0]])
    inverse, top = law._gram_inverse(H, 1e-6)
    np.testing.assert_allclose(inverse, np.linalg.inv(H @ H.T))
    assert top == pytest.approx(np.linalg.svd(H, compute_uv=False)[0])


@pytest.mark.parametrize("method", ["NONE", "GRADIENT", "REDUNDANCY"])
def test_the_plain_python_step_is_the_general_step(monkeypatch, method):
    settings = ServoSettings(gain=4.0, method=method)
    problems = [p for rows in (1, 2) for p in _problems(rows, count=400, seed=7)]
    taken = [law._small_step(H, e, q, 1 / 24, lim, settings, w, fv) if z is None else None
             for H, e, q, lim, w, fv, z in problems]
    monkeypatch.setattr(law, "_small_step", lambda *args: None)
    general = [servo_step(H, e, q, 1 / 24, lim, settings, w, fv) for H, e, q, lim, w, fv, z in problems]
    used = 0
    for small, reference in zip(taken, general):
        if small is None:
            continue
        used += 1
        np.testing.assert_allclose(small.velocity, reference.velocity, rtol=1e-9, atol=1e-12)
        assert small.task_scale == reference.task_scale == 1.0 and small.rank == reference.rank
        assert not reference.critical.any() and not reference.saturated.any()
        assert not small.critical.any() and not small.saturated.any()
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
    assert law._small_step(H, error, q, dt, limits, ServoSettings(), weights, None) is None
    with pytest.raises(law.ServoError):
        servo_step(H, error, q, dt, limits, ServoSettings(), weights)
