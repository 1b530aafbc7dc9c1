"""The control law on synthetic chains of 5, 9 and 12 joints: exponential decrease, rank
deficiency (the painting), null space, feed-forward, weights and bad input."""

import numpy as np
import pytest

from addon.servo import (
    JointLimits, ServoError, ServoSettings, combination_matrix, point_to_point,
    polygon_to_polygon, servo_step, stack_tasks,
)
from synthetic import Chain, in_front_of, run_servo, to_camera

DT = 1 / 30
GAIN = 3.0          # lambda dt = 0.1 a frame


def point_target(chain, q_star, rng):
    """A world point and where it is seen from q_star: a reachable point task."""
    R, o = chain.camera(q_star)
    xy = rng.uniform(-0.3, 0.3, 2)
    X = in_front_of(R, o, xy, rng.uniform(1.0, 4.0))
    return lambda R, o, t: point_to_point(to_camera(R, o, X), xy)


def painting_target(chain, q_star, rng):
    """Four coplanar corners and where they are seen from q_star (8 rows, rank 6)."""
    R, o = chain.camera(q_star)
    depth = rng.uniform(1.5, 3.0)
    centre = in_front_of(R, o, rng.uniform(-0.1, 0.1, 2), depth)
    a, b = R[:, 0] * 0.4, R[:, 1] * 0.3
    tilt = np.cos(0.3) * a + np.sin(0.3) * R[:, 2] * 0.4
    corners = np.array([centre + sx * tilt + sy * b for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    desired = np.array([c[:2] / c[2] for c in to_camera(R, o, corners)])
    return lambda R, o, t: polygon_to_polygon(to_camera(R, o, corners), desired)


def check_exponential(norms, k_max=20, tolerance=0.05):
    factor = (1 - GAIN * DT) ** np.arange(len(norms))
    ideal = norms[0] * factor
    deviation = np.abs(norms[:k_max + 1] - ideal[:k_max + 1]) / ideal[:k_max + 1]
    assert deviation.max() <= tolerance, deviation.max()


# A painting fixes all 6 DoF of the eye: only the 9- and 12-joint chains can reach any of them.
@pytest.mark.parametrize("n, kind", [(5, "point"), (9, "point"), (12, "point"), (9, "painting"), (12, "painting")])
def test_static_target_converges_exponentially(n, kind):
    rng = np.random.default_rng(100 + n)
    settings = ServoSettings(gain=GAIN, method="NONE")
    for trial in range(10):
        chain = Chain(rng, n)
        q_star = rng.uniform(-1, 1, n)
        target = (point_target if kind == "point" else painting_target)(chain, q_star, rng)
        q0 = q_star + rng.normal(0, 0.03, n)
        _, norms, results = run_servo(chain, q0, target, 200, DT, settings)
        check_exponential(norms)
        assert norms[-1] < 1e-6, norms[-1]
        if kind == "painting":
            assert all(r.rank == 6 for r in results)


def test_painting_task_is_8_rows_rank_6_and_C_makes_it_full_rank():
    rng = np.random.default_rng(7)
    chain = Chain(rng, 9)
    q = rng.uniform(-1, 1, 9)
    task = painting_target(chain, q, rng)(*chain.camera(q), 0.0)
    assert task.interaction.shape == (8, 6)
    assert np.linalg.matrix_rank(task.interaction) == 6
    H = task.interaction @ chain.jacobian(q)
    C, m = combination_matrix(H)
    assert m == 6 and C.shape == (6, 8)
    J1 = C @ H
    assert np.linalg.matrix_rank(J1) == 6
    # null-space projector of eq. 1: J1 (I - J1^+ J1) = 0
    P = np.eye(9) - np.linalg.pinv(J1) @ J1
    assert np.max(np.abs(J1 @ P)) < 1e-12
    # C e and e carry the same information: J1^+ C e = H^+ e
    np.testing.assert_allclose(np.linalg.pinv(J1) @ (C @ task.error), np.linalg.pinv(H) @ task.error, atol=1e-12)


def test_null_space_motion_leaves_the_task_unchanged():
    rng = np.random.default_rng(8)
    for n in (5, 9, 12):
        H = rng.normal(size=(2, n))
        limits = JointLimits.make(-np.ones(n), np.ones(n))
        q = np.full(n, 0.95)             # every axis critical
        error = rng.normal(size=2) * 0.1
        for method in ("GRADIENT", "REDUNDANCY"):
            result = servo_step(H, error, q, DT, limits, ServoSettings(gain=GAIN, method=method))
            if result.task_scale == 1.0:
                np.testing.assert_allclose(H @ result.velocity, -GAIN * error, atol=1e-10)


def moving_point_target(chain, q_star, rng, speed=0.3):
    R, o = chain.camera(q_star)
    X0 = in_front_of(R, o, (0.0, 0.0), 2.5)
    velocity = speed * R[:, 0]                 # sideways, constant speed (m/s)
    return lambda R, o, t: point_to_point(to_camera(R, o, X0 + velocity * t), (0.0, 0.0))


def test_feedforward_removes_the_tracking_lag():
    rng = np.random.default_rng(9)
    settings = ServoSettings(gain=GAIN, method="NONE")
    for trial in range(5):
        chain = Chain(rng, 9)
        q0 = rng.uniform(-0.5, 0.5, 9)
        target = moving_point_target(chain, q0, rng)
        _, lag, _ = run_servo(chain, q0, target, 90, DT, settings)
        _, compensated, _ = run_servo(chain, q0, target, 90, DT, settings, feedforward=True)
        steady_lag = lag[60:].mean()
        steady_compensated = compensated[60:].mean()
        # without: e -> v/lambda (0.3 m/s at 2.5 m is 0.12/s in the image): a steady lag
        assert steady_lag > 0.02
        assert steady_compensated < 0.02 * steady_lag, (steady_lag, steady_compensated)


def test_weights_choose_which_joints_move():
    rng = np.random.default_rng(10)
    H = rng.normal(size=(2, 9))
    error = np.array([0.1, -0.05])
    q = np.zeros(9)
    even = servo_step(H, error, q, DT, settings=ServoSettings(gain=GAIN, method="NONE"))
    weights = np.array([0.01] * 4 + [1.0] * 3 + [100.0] * 2)   # spine, neck, eyes
    eyes_first = servo_step(H, error, q, DT, settings=ServoSettings(gain=GAIN, method="NONE"), weights=weights)
    np.testing.assert_allclose(H @ eyes_first.velocity, H @ even.velocity, atol=1e-12)
    share = lambda v: np.abs(v[7:]).sum() / np.abs(v).sum()
    assert share(eyes_first.velocity) > 0.8 > share(even.velocity)
    locked = servo_step(H, error, q, DT, settings=ServoSettings(gain=GAIN, method="NONE"), weights=[0] * 4 + [1] * 5)
    assert np.all(locked.velocity[:4] == 0.0)


@pytest.mark.parametrize("call, words", [
    (lambda: servo_step(np.zeros((2, 5)), np.ones(2), np.zeros(5), DT), "does not depend"),
    (lambda: servo_step(np.ones((2, 5)), np.ones(3), np.zeros(5), DT), "rows"),
    (lambda: servo_step(np.ones((2, 5)), np.ones(2), np.zeros(4), DT), "columns"),
    (lambda: servo_step(np.ones((2, 0)), np.ones(2), np.zeros(0), DT), "no degree of freedom"),
    (lambda: servo_step(np.full((2, 5), np.nan), np.ones(2), np.zeros(5), DT), "NaN"),
    (lambda: servo_step(np.full((2, 5), np.inf), np.ones(2), np.zeros(5), DT), "NaN"),
    (lambda: servo_step(np.ones((2, 5)), np.ones(2), [0, 0, np.nan, 0, 0], DT), "NaN"),
    (lambda: servo_step(np.ones((2, 5)), [np.inf, 0], np.zeros(5), DT), "NaN"),
    (lambda: servo_step(np.eye(2, 5), np.ones(2), np.zeros(5), DT, feature_velocity=[0.0, np.nan]), "feature velocity"),
    (lambda: servo_step(np.eye(2, 5), np.ones(2), np.zeros(5), DT, feature_velocity=[0.0]), "feature velocity"),
    (lambda: servo_step(np.eye(2, 5), np.ones(2), np.zeros(5), DT, weights=[1, 1, np.nan, 1, 1]), "weights"),
    # a weak direction that moves only joints the reach does not count (a root's translation), a NaN error
    (lambda: servo_step([[1, 0], [0, 0.01]], [0, np.nan], np.zeros(2), DT, reach_weights=[1, 0]), "NaN"),
    (lambda: servo_step([[1, 0], [0, 0.01]], [0, np.inf], np.zeros(2), DT, reach_weights=[1, 0]), "NaN"),
    (lambda: servo_step(np.diag([1, 0.01, 0.02]), [0, np.nan, 0], np.zeros(3), DT, reach_weights=[1, 0, 0]), "NaN"),
    (lambda: servo_step([[1, 0], [0, 0.01]], [0, 0.1], np.zeros(2), DT, reach_weights=[1, 0],
                        feature_velocity=[0, np.nan]), "feature velocity"),
    (lambda: servo_step(np.ones((2, 5)), np.ones(2), np.zeros(5), 0.0), "time step"),
    (lambda: servo_step(np.ones((2, 5)), np.ones(2), np.zeros(5), DT, weights=np.zeros(5)), "weight 0"),
    (lambda: JointLimits.make([1.0], [0.0]), "greater than the maximum"),
    (lambda: JointLimits.make([], []), "no degree"),
    (lambda: ServoSettings(method="FOO"), "method"),
    (lambda: ServoSettings(gain=-1), "gain"),
    (lambda: ServoSettings(rho=0.1, rho1=0.2), "rho1"),
    (lambda: point_to_point([0, 0, -2], [0, 0]), "behind"),
    (lambda: polygon_to_polygon([[0, 0, 2], [1, 0, 2], [2, 0, 2], [3, 0, 2]], np.zeros((4, 2)) + [[0, 0], [1, 0], [0, 1], [1, 1]]), "collinear"),
    (lambda: stack_tasks([]), "no task"),
])
def test_bad_input_raises_a_clear_error(call, words):
    with pytest.raises(ServoError, match=words):
        call()


def test_a_gain_above_one_over_dt_is_bounded_to_it_and_reported():
    """lambda dt <= 1: beyond it the discrete step overshoots (2 and more: it diverges)."""
    from addon.servo import MAX_GAIN_STEP, effective_gain
    rng = np.random.default_rng(7)
    H = rng.normal(size=(2, 5))
    error = np.array([0.2, -0.1])
    q = np.zeros(5)
    dt = 1 / 24
    bounded = servo_step(H, error, q, dt, settings=ServoSettings(gain=1e6, method="NONE"))
    exact = servo_step(H, error, q, dt, settings=ServoSettings(gain=24.0, method="NONE"))
    assert bounded.gain == effective_gain(1e6, dt) == MAX_GAIN_STEP / dt == 24.0
    np.testing.assert_allclose(bounded.velocity, exact.velocity, rtol=1e-12)
    np.testing.assert_allclose(error + dt * (H @ bounded.velocity), 0.0, atol=1e-12)   # the whole error, no more
    assert servo_step(H, error, q, dt, settings=ServoSettings(gain=3.0, method="NONE")).gain == 3.0
