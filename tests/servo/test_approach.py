"""The two-phase approach (section 5.1, Figure 6) and the law's secondary task (eq. 1)."""

import numpy as np
import pytest

from addon.servo import JointLimits, ServoError, ServoSettings, servo_step, sphere_to_circle
from addon.servo.approach import approach_step, viewing_distance


@pytest.mark.parametrize("radius,size", [(0.1, 0.05), (0.12, 0.2), (0.5, 1.3)])
def test_viewing_distance_is_where_the_sphere_looks_that_big(radius, size):
    d = viewing_distance(radius, size)
    task = sphere_to_circle(np.array([0.0, 0.0, d]), radius, (0.0, 0.0), size, "RADIUS")
    assert abs(task.error[2]) < 1e-12


def test_viewing_distance_rejects_nonsense():
    with pytest.raises(ServoError):
        viewing_distance(0.0, 0.1)
    with pytest.raises(ServoError):
        viewing_distance(0.1, float("nan"))


def test_secondary_task_is_done_only_in_the_null_space():
    rng = np.random.default_rng(4)
    for _ in range(50):
        n = int(rng.integers(3, 12))
        H = rng.normal(size=(2, n))
        e = rng.normal(size=2) * 0.1
        z = rng.normal(size=n)
        w = rng.uniform(0.2, 3.0, n)
        settings = ServoSettings(method="NONE")
        plain = servo_step(H, e, np.zeros(n), 0.01, None, settings, w).velocity
        with_z = servo_step(H, e, np.zeros(n), 0.01, None, settings, w, None, z).velocity
        assert np.abs(H @ (with_z - plain)).max() < 1e-10           # the main task is untouched
        assert np.linalg.norm(with_z - plain) > 1e-3                 # and the secondary task did something
        # without weights it is the orthogonal projection of z on Ker H
        unweighted = servo_step(H, e, np.zeros(n), 0.01, None, settings, None, None, z).velocity
        P = np.eye(n) - np.linalg.pinv(H) @ H
        expected = servo_step(H, e, np.zeros(n), 0.01, None, settings).velocity + P @ z
        assert np.allclose(unweighted, expected, atol=1e-10)


def test_secondary_task_never_carries_a_joint_past_its_limit():
    rng = np.random.default_rng(5)
    n = 6
    limits = JointLimits.make(-0.5 * np.ones(n), 0.5 * np.ones(n), 2.0 * np.ones(n))
    q = rng.uniform(-0.45, 0.45, n)
    H = rng.normal(size=(2, n))
    for method in ("NONE", "GRADIENT", "REDUNDANCY"):
        for _ in range(40):
            z = rng.normal(size=n) * 50.0
            step = servo_step(H, rng.normal(size=2) * 0.05, q, 0.05, limits, ServoSettings(method=method), None, None, z)
            after = q + step.velocity * 0.05
            assert (after >= -0.5 - 1e-12).all() and (after <= 0.5 + 1e-12).all()
            assert (np.abs(step.velocity) <= 2.0 + 1e-9).all()


def test_secondary_task_of_the_wrong_size_is_refused():
    with pytest.raises(ServoError, match="secondary"):
        servo_step(np.eye(2, 4), np.zeros(2), np.zeros(4), 0.1, None, ServoSettings(), None, None, np.zeros(3))


def _eye_on_a_rail():
    """An eye at the origin looking along world -Y (camera z), translated by joints 0 (x) and 1 (y)."""
    R_wc = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, -1.0, 0]])   # camera x, y, z axes as columns in the world
    J = np.zeros((6, 3))
    J[:3, 0] = R_wc.T @ np.array([1.0, 0, 0])                      # joint 0 moves the eye along world x
    J[:3, 1] = R_wc.T @ np.array([0, 1.0, 0])
    J[3:, 2] = (0, 1.0, 0)                                         # joint 2 turns it
    return J, R_wc


def test_approach_walks_toward_the_ball_then_hands_over():
    J, R_wc = _eye_on_a_rail()
    eye = np.zeros(3)
    ball = np.array([0.0, -5.0, -0.5])
    goal = 1.0
    a = approach_step("FOCUS", J, R_wc, eye, ball, goal, [0, 1], speed=1.4, gain=3.0)
    assert a.phase == "FOCUS"
    assert np.allclose(a.velocity, (0.0, -1.4, 0.0))                  # full speed, horizontally, toward it
    near = np.array([0.0, -1.05, -0.3])                                  # 1.09 m: within 15 %
    slow = approach_step("FOCUS", J, R_wc, eye, np.array([0.0, -1.3, 0.0]), goal, [0, 1], 1.4, 3.0)
    assert np.allclose(slow.velocity, (0.0, -0.9, 0.0))                # slowing down: 3 * (1.3 - 1)
    done = approach_step("FOCUS", J, R_wc, eye, near, goal, [0, 1], 1.4, 3.0)
    assert done.phase == "COMPLETE" and not done.velocity.any()
    stays = approach_step("COMPLETE", J, R_wc, eye, np.array([0.0, -1.4, 0.0]), goal, [0, 1], 1.4, 3.0)
    assert stays.phase == "COMPLETE"                                   # hysteresis
    back = approach_step("COMPLETE", J, R_wc, eye, np.array([0.0, -2.0, 0.0]), goal, [0, 1], 1.4, 3.0)
    assert back.phase == "FOCUS"


def test_approach_needs_a_known_phase():
    J, R_wc = _eye_on_a_rail()
    with pytest.raises(ServoError):
        approach_step("WALK", J, R_wc, np.zeros(3), np.ones(3), 1.0, [0, 1], 1.0, 1.0)
