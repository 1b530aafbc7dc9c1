"""The drift correction (``servo/corrector.py``): a step's error after it, measured, against its linear
prediction; the weighted least-norm velocity that removes the difference, inside the velocity box."""

import numpy as np

from addon.servo.corrector import (DRIFT_FLOOR, DRIFT_SHARE, GROW_BELOW, HELD_BACK_GROWS, MAX_REACH_GROWTH, SHRINK_ABOVE,
                                   corrected_velocity, drift, needs_correction, next_reach_growth)


def test_the_drift_is_what_the_linear_prediction_missed():
    H = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, 0.0]])
    error, velocity, dt = np.array([0.1, -0.2]), np.array([0.5, 1.0, -0.25]), 0.1
    after = error + H @ velocity * dt + np.array([0.003, -0.001])
    np.testing.assert_allclose(drift(error, H, velocity, dt, after), [0.003, -0.001], atol=1e-15)
    assert needs_correction(error, np.array([0.003, 0.0])) is False          # 1.3 % of the error
    assert needs_correction(error, np.array([DRIFT_SHARE * 0.23 + DRIFT_FLOOR, 0.0])) is True
    assert needs_correction(np.zeros(2), np.array([0.5 * DRIFT_FLOOR, 0.0])) is False     # single-precision rounding


def test_the_correction_undoes_the_drift_by_the_least_weighted_motion():
    rng = np.random.default_rng(2)
    H = rng.normal(size=(2, 5))
    velocity, dt, residual = rng.normal(size=5), 1 / 24, np.array([2e-3, -1e-3])
    weights = np.array([0.1, 0.1, 1.0, 3.0, 3.0])
    scale = np.sqrt(weights)
    lower, upper = np.full(5, -1e9), np.full(5, 1e9)
    corrected = corrected_velocity(H, residual, velocity, dt, lower, upper, scale)
    change = corrected - velocity
    np.testing.assert_allclose(H @ change * dt, -residual, atol=1e-12)       # the drift undone, to first order
    # the least weighted norm: no motion of the same image effect is smaller in sum(change^2 / w)
    kernel = np.linalg.svd(H * scale)[2][2:].T
    for k in range(kernel.shape[1]):
        other = change + scale * kernel[:, k] * 0.01
        assert np.sum(other ** 2 / weights) > np.sum(change ** 2 / weights)
    # within the box
    tight = corrected_velocity(H, residual * 100, velocity, dt, velocity - 0.01, velocity + 0.01, scale)
    assert np.all(np.abs(tight - velocity) <= 0.01 + 1e-15)


def test_a_large_drift_is_the_one_that_needs_correcting():
    H = np.eye(2)
    error, velocity, dt = np.array([0.1, 0.0]), np.array([-1.0, 0.0]), 0.05
    small = error + H @ velocity * dt + np.array([0.001, 0.0])
    large = error + H @ velocity * dt + np.array([0.01, 0.0])
    assert not needs_correction(error, drift(error, H, velocity, dt, small))
    assert needs_correction(error, drift(error, H, velocity, dt, large))
    np.testing.assert_allclose(drift(error, H, velocity, dt, large), [0.01, 0.0], atol=1e-15)


def test_the_correction_leaves_out_the_directions_below_rcond_as_least_squares_does():
    """The pseudo-inverse is the law's split (one eigendecomposition of the smaller Gram matrix): on
    rank-deficient and badly scaled H it must be numpy's lstsq with rcond RCOND, which it replaced."""
    from addon.servo.corrector import RCOND
    rng = np.random.default_rng(5)
    for _ in range(300):
        l, n, rank = int(rng.integers(1, 10)), int(rng.integers(2, 19)), int(rng.integers(1, 7))
        H = rng.normal(size=(l, rank)).dot(rng.normal(size=(rank, n))) * 10.0 ** rng.uniform(-3, 2)
        H[:, rng.integers(0, n)] *= 1e-4                     # one joint that barely moves the image
        scale = np.sqrt(rng.uniform(0.1, 4.0, n))
        residual, velocity, dt = rng.normal(size=l) * 1e-3, rng.normal(size=n), 1 / 24
        unbounded = np.full(n, 1e12)
        expected = velocity - scale * np.linalg.lstsq(H * scale, residual / dt, rcond=RCOND)[0]
        got = corrected_velocity(H, residual, velocity, dt, -unbounded, unbounded, scale)
        np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-9 * np.abs(expected).max())


def test_a_task_the_joints_cannot_move_leaves_the_velocity_as_it_is():
    # as lstsq did: H D zero (no joint moves the image) gives no correction, within the box
    velocity = np.array([0.5, -2.0, 0.1])
    got = corrected_velocity(np.zeros((2, 3)), np.array([1e-3, 0.0]), velocity, 1 / 24, np.full(3, -1.0), np.ones(3))
    np.testing.assert_array_equal(got, [0.5, -1.0, 0.1])


def test_the_weak_directions_reach_grows_while_held_back_steps_move_as_predicted_and_shrinks_otherwise():
    """``next_reach_growth``: doubled after a step its trust region held back (more than HELD_BACK_GROWS of
    the image motion) whose drift was below GROW_BELOW of the predicted motion, up to MAX_REACH_GROWTH;
    halved (not below 1) after a drift above SHRINK_ABOVE or a step it held nothing back."""
    rng = np.random.default_rng(3)
    H = rng.normal(size=(4, 7))
    error = rng.normal(size=4) * 0.1
    velocity = rng.normal(size=7)
    dt = 1 / 24
    velocity *= 0.2 * np.linalg.norm(error) / np.linalg.norm(H @ velocity * dt)     # a step of lambda dt = 0.2
    predicted = H @ velocity * dt
    size = np.linalg.norm(predicted)
    unit = rng.normal(size=4)
    unit /= np.linalg.norm(unit)

    def after(share):                                      # the error after the step, its drift that share
        return error + predicted + share * size * unit

    held = 2 * HELD_BACK_GROWS

    def growth(had, held_back, share):
        error_after = after(share)
        return next_reach_growth(had, held_back, error, error_after, drift(error, H, velocity, dt, error_after))

    assert growth(1.0, held, 0.5 * GROW_BELOW) == 2.0
    assert growth(MAX_REACH_GROWTH, held, 0.0) == MAX_REACH_GROWTH
    assert growth(4.0, held, 0.5 * (GROW_BELOW + SHRINK_ABOVE)) == 4.0
    assert growth(4.0, held, 2 * SHRINK_ABOVE) == 2.0
    assert growth(4.0, 0.0, 0.0) == 2.0                                   # held nothing back
    assert growth(1.0, 0.0, 2 * SHRINK_ABOVE) == 1.0
    assert growth(1.0, held, 2 * SHRINK_ABOVE) == 1.0
    tracking = error * 1e-2                                # a small error, a large motion (a target followed):
    share = 2 * (DRIFT_SHARE * np.linalg.norm(tracking) + DRIFT_FLOOR) / size    # a drift small for the motion
    #                                                        that needs correcting
    assert share < GROW_BELOW
    error_after = tracking + predicted + share * size * unit
    assert next_reach_growth(8.0, held, tracking, error_after, drift(tracking, H, velocity, dt, error_after)) == 1.0
    half = 0.5 * (DRIFT_SHARE * np.linalg.norm(tracking) + DRIFT_FLOOR) / size   # half the drift to correct:
    assert half < GROW_BELOW                                # small for the motion, but twice the reach (four
    error_after = tracking + predicted + half * size * unit  # times the drift) would need correcting: kept
    assert next_reach_growth(4.0, held, tracking, error_after, drift(tracking, H, velocity, dt, error_after)) == 4.0
