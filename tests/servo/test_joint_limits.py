"""Joint limits: the 10,000-trial campaign (no crossing ever; reachable targets converge),
and the behaviour of each avoidance scheme (eq. 7-12) and of the final guarantee."""

import os

import numpy as np
import pytest

from addon.servo import JointLimits, ServoSettings, joint_limit_cost, servo_step
from addon.servo.limits import LEAK, braking_weight
from campaign import run_campaign, summarize

TRIALS = int(os.environ.get("EYE_SERVO_TRIALS", "10000"))
REPORT = os.path.join(os.path.dirname(__file__), "..", "..", "out", "servo", "joint_limits.txt")
DT = 1 / 30


def test_campaign_never_crosses_a_limit_and_reachable_targets_converge():
    trials = run_campaign(TRIALS)
    lines = summarize(trials)
    os.makedirs(os.path.dirname(REPORT), exist_ok=True)
    with open(REPORT, "w") as report:
        report.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    assert len(trials) == TRIALS
    assert sum(t.crossings for t in trials) == 0
    assert sum(t.speed_violations for t in trials) == 0
    for method in ("NONE", "GRADIENT", "REDUNDANCY"):
        reachable = [t for t in trials if t.method == method and t.kind == "reachable"]
        assert len(reachable) > TRIALS // 20
        share = sum(t.converged for t in reachable) / len(reachable)
        assert share >= 0.95, (method, share, lines)


def test_braking_weight_is_smooth_between_the_two_thresholds():
    # upper side: activation at 0.8, stop at 0.9
    values = [braking_weight(x, -0.8, -0.9, 0.8, 0.9) for x in np.linspace(0.8, 0.9, 11)]
    assert values[0] == 0.0 and values[-1] == 1.0
    assert all(b >= a for a, b in zip(values, values[1:]))
    assert braking_weight(0.95, -0.8, -0.9, 0.8, 0.9) == 1.0
    assert braking_weight(-0.85, -0.8, -0.9, 0.8, 0.9) == pytest.approx(0.5)
    # the derivative vanishes at both ends (smoothstep): no jerk entering or leaving the band
    h = 1e-6
    assert braking_weight(0.8 + h, -0.8, -0.9, 0.8, 0.9) < 1e-9
    assert 1 - braking_weight(0.9 - h, -0.8, -0.9, 0.8, 0.9) < 1e-9


def test_cost_of_eq_8_and_its_gradient():
    limits = JointLimits.make([-1.0, -2.0, 0.0], [1.0, 2.0, 1.0])
    rho, alpha = 0.1, 2.0
    q = np.array([0.9, 0.0, 0.05])        # first in its upper zone (threshold 0.8), last in its lower zone (0.1)
    cost, gradient = joint_limit_cost(q, limits, rho, alpha)
    assert cost == pytest.approx(alpha * (0.1 ** 2 / 2.0 + 0.05 ** 2 / 1.0))
    numeric = [(joint_limit_cost(q + h, limits, rho, alpha)[0] - joint_limit_cost(q - h, limits, rho, alpha)[0]) / 2e-7
               for h in np.eye(3) * 1e-7]
    np.testing.assert_allclose(gradient, numeric, atol=1e-6)
    assert joint_limit_cost(np.zeros(3) + [0, 0, 0.5], limits, rho, alpha)[0] == 0.0


def redundant_problem():
    """A 2-row task on 6 joints; joint 0 is the one the plain law would drive into its limit."""
    rng = np.random.default_rng(3)
    H = rng.normal(size=(2, 6))
    H[:, 0] *= 4.0                     # joint 0 does most of the task
    # e = -c H[:, 0]: the plain law's velocity of joint 0 is c lambda (H^+ H)_00 > 0
    return H, -0.1 * H[:, 0]


def test_redundancy_stops_the_critical_axis_and_keeps_the_task():
    H, error = redundant_problem()
    limits = JointLimits.make(-np.ones(6), np.ones(6))
    q = np.zeros(6)
    q[0] = 0.85                        # in the band between rho (0.8) and rho1 (0.94)
    plain = servo_step(H, error, q, DT, limits, ServoSettings(method="NONE"))
    assert plain.velocity[0] > 0.0     # the plain law pushes joint 0 toward its upper limit
    result = servo_step(H, error, q, DT, limits, ServoSettings(method="REDUNDANCY", rho=0.1, rho1=0.03))
    assert result.critical[0]
    gamma = braking_weight(q[0] + plain.velocity[0] * DT, -0.8, -0.94, 0.8, 0.94)
    assert result.velocity[0] == pytest.approx((1 - gamma) * plain.velocity[0], rel=1e-9)
    np.testing.assert_allclose(H @ result.velocity, H @ plain.velocity, atol=1e-12)


def test_zone_is_tested_at_the_predicted_position_so_a_big_step_cannot_jump_the_band():
    H, error = redundant_problem()
    error = 1.5 * error                # gain 2 over half a second: lambda dt = 1, the largest a step takes
    limits = JointLimits.make(-np.ones(6), np.ones(6))
    settings = ServoSettings(gain=2.0, method="REDUNDANCY", rho=0.1, rho1=0.05)
    q = np.zeros(6)
    q[0] = 0.79                        # just outside the band [0.8, 0.9]
    big_dt = 0.5                       # a step that would carry joint 0 across the whole band
    primary = servo_step(H, error, q, big_dt, limits, ServoSettings(gain=2.0, method="NONE")).velocity
    assert q[0] + primary[0] * big_dt > 0.9
    assert np.all(np.abs(q[1:] + primary[1:] * big_dt) < 0.8)     # and no other joint near a zone
    # tested at the current q, joint 0 is not critical; at the predicted q it is, and stops
    result = servo_step(H, error, q, big_dt, limits, settings)
    assert result.critical[0]
    assert abs(result.velocity[0]) < 1e-9
    assert result.task_scale == 1.0


def test_when_the_box_forbids_the_task_the_step_is_scaled_and_reported():
    H = np.array([[1.0, 1.0, 0.0]])
    limits = JointLimits.make([-1, -1, -1], [1, 1, 1], [1.0, 1.0, 1.0])
    result = servo_step(H, np.array([-10.0]), np.zeros(3), DT, limits, ServoSettings(gain=3.0, method="NONE"))
    assert np.all(np.abs(result.velocity) <= 1.0 + 1e-12)
    assert result.task_scale == pytest.approx(2.0 / 30.0)     # 2 (both joints at 1/s) of the 30 wanted
    at_limit = servo_step(H, np.array([-10.0]), np.array([1.0, 1.0, 0.0]), DT, limits, ServoSettings(method="NONE"))
    assert at_limit.task_scale == pytest.approx(0.0, abs=1e-9)
    assert np.all(at_limit.velocity <= 0.0)


def test_a_joint_outside_its_range_is_brought_back_without_overshoot():
    H = np.array([[0.0, 1.0]])
    limits = JointLimits.make([-1, -1], [1, 1], [2.0, 2.0])
    q = np.array([1.5, 0.0])
    result = servo_step(H, np.array([0.1]), q, DT, limits)
    assert -2.0 <= result.velocity[0] < 0.0


def test_speed_limits_allow_a_fast_eye_and_a_slow_spine():
    rng = np.random.default_rng(4)
    H = rng.normal(size=(2, 9))
    speeds = np.array([0.5] * 4 + [2.0] * 3 + [20.0] * 2)
    limits = JointLimits.make(-np.ones(9), np.ones(9), speeds)
    result = servo_step(H, np.array([1.0, -0.5]), np.zeros(9), DT, limits)
    assert np.all(np.abs(result.velocity) <= speeds * (1 + 1e-12))
    np.testing.assert_allclose(H @ result.velocity, result.task_scale * -3.0 * np.array([1.0, -0.5]), rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("fixed", ["one joint", "two together"])
def test_a_braked_joint_the_task_fixes_is_not_braked_through_the_projectors_rounding(fixed):
    """REDUNDANCY braking a joint whose kernel share is 0 (e_k in the row space of H: the task fixes it),
    or two joints the kernel only moves together (e_4 - e_5 in the row space: their 2 x 2 Gram singular),
    on tasks with weak directions (1e-4 to 1e-2 of the strongest): eq. 11 has no such direction to invert,
    and the step's image motion is the unlimited law's. The projector's rounding (8e-10 at 1/4000 before
    its row basis was made orthonormal) showed that joint a share of 1e-11, whose inverse moved the image
    1.3 times the task's motion, in another direction, with ``task_scale`` 1 and not bent."""
    rng = np.random.default_rng(11)
    n, dt = 6, 1 / 24
    limits = JointLimits.make(np.full(n, -0.5), np.full(n, 0.5), np.full(n, 50.0))
    row = np.eye(n)[5] if fixed == "one joint" else np.eye(n)[4] - np.eye(n)[5]
    braked = [5] if fixed == "one joint" else [4, 5]
    for _ in range(300):
        W, _ = np.linalg.qr(np.column_stack((row, rng.normal(size=(n, 2)))))             # in the row space
        U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        weakest = 10 ** rng.uniform(-4, -2) if rng.uniform() < 0.5 else 1.0     # the fixed direction weak or strong
        singular = np.array([weakest, 1.0, 10 ** rng.uniform(-4, -2)]) * 10 ** rng.uniform(-1, 1)
        H = U @ np.diag(singular) @ W.T
        error = rng.normal(size=3) * 0.01
        q = rng.uniform(-0.3, 0.3, n)
        push = servo_step(H, error, q, dt, JointLimits.unlimited(n), ServoSettings(gain=5.0, method="NONE"))
        q[braked] = 0.49 * np.sign(push.velocity[braked])   # near the limits the task pushes them to
        free = servo_step(H, error, q, dt, JointLimits.unlimited(n), ServoSettings(gain=5.0, method="NONE"))
        step = servo_step(H, error, q, dt, limits, ServoSettings(gain=5.0, method="REDUNDANCY"))
        assert step.critical[braked].all()                     # they are braked ...
        wanted = H @ free.velocity
        np.testing.assert_allclose(H @ step.velocity, step.task_scale * wanted, rtol=0,
                                   atol=LEAK * np.linalg.norm(wanted))   # ... and the task is the law's (to LEAK)


def test_a_kernel_share_at_the_projectors_rounding_is_not_inverted():
    """eq. 11 inverts the braked axes' Gram (D P D)[S, S] only above ``rounding_floor``: a share a
    projector wrong by 1e-15 can show (the joint's row of the kernel made 1e-16, its column rounding
    noise) brakes nothing, while a real share of 1e-6 is braked exactly."""
    from addon.servo.limits import redundancy_velocity

    class Kernel:                        # a split's null-space interface, its projector given
        kernel_size, top, smallest, projector_error = 2, 1.0, 1e-2, 1e-15

        def __init__(self, P):
            self.P = P

        def kernel_columns(self, joints):
            return self.P[:, joints]

        def refine(self):                # (already exact)
            return False

    n, dt = 4, 1 / 24
    limits = JointLimits.make(np.full(n, -0.5), np.full(n, 0.5), np.full(n, 50.0))
    q, primary = np.array([0.0, 0.0, 0.0, 0.49]), np.array([0.1, -0.1, 0.05, 0.5])    # joint 3 pushed to its limit
    for share, braked in ((1e-16, False), (1e-6, True)):
        P = np.zeros((n, n))
        P[:3, :3] = np.eye(3) * 0.5
        P[3, 3] = share
        P[:3, 3] = P[3, :3] = np.sqrt(share) * np.array([0.3, -0.2, 0.1]) if braked else [3e-16, -2e-16, 1e-16]
        correction, mask, _ = redundancy_velocity(q, primary, Kernel(P), limits, 0.1, 0.5, dt, max_rounds=1)
        assert mask[3]
        if braked:                                         # the kernel swings the others to hold it exactly
            np.testing.assert_allclose(correction[3], -primary[3], rtol=1e-9)
        else:
            assert correction is None or not np.abs(correction).any()


def test_a_small_real_kernel_share_of_an_ill_conditioned_task_is_braked_exactly():
    """A joint the kernel reaches by a share of about 1e-3, on tasks 1/4000 to 1/400 ill-conditioned:
    the row basis' stated error (eps kappa^2) puts that share under the rounding floor, so the
    projector is made exact (``TaskSplit.refine``) before deciding, and eq. 11 brakes it exactly."""
    from addon.servo.limits import braking_weight as weight, redundancy_velocity
    from addon.servo.split import split_task

    rng = np.random.default_rng(5)
    n, dt = 6, 1 / 24
    limits = JointLimits.make(np.full(n, -0.5), np.full(n, 0.5), np.full(n, 50.0))
    rows, stops = limits.check_rows(0.1, 0.0), limits.threshold_rows(0.5)
    for _ in range(50):
        near = np.eye(n)[5] + 0.03 * rng.normal(size=n)          # e_5 almost in the row space
        W, _ = np.linalg.qr(np.column_stack((near, rng.normal(size=(n, 2)))))
        U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        H = U @ np.diag([1.0, 10 ** rng.uniform(-3, -2), 10 ** rng.uniform(-3.6, -2.6)]) @ W.T
        split = split_task(H)
        q = np.zeros(n)
        q[5] = 0.45
        primary = rng.normal(size=n) * 0.1
        primary[5] = 0.5                                       # toward the limit
        correction, mask, _ = redundancy_velocity(q, primary, split, limits, 0.1, 0.5, dt, max_rounds=1)
        assert mask[5]
        (low_start, high_start, *_), (low_stop, high_stop) = rows[5], stops[5]
        gamma = weight(q[5] + primary[5] * dt, low_start, low_stop, high_start, high_stop)
        np.testing.assert_allclose(correction[5], -gamma * primary[5], rtol=1e-6)
        assert np.abs(H @ correction).max() < 1e-9 * np.abs(correction).max()     # in the kernel


def test_more_braked_axes_than_kernel_dimensions_keep_the_step_in_the_null_space():
    """REDUNDANCY braking two axes with a one-dimensional kernel (eq. 11: F = (D E)_S is 2 x 1, F F^T
    singular by construction): the braking stays in the null space, so the image moves exactly as the
    unlimited law asks. The step of the Minetest player (glTF, 6 joints, a circle: 5 rows, three of them
    weak) at frame 16 on Debian's Blender 4.3, where the rounding of the kernel's projector was inverted
    as a second kernel direction: its image motion was 65 times the task's, and the error rose 2.7e-5 ->
    1.9e-4 (tests/blender/test_convergence.py)."""
    H = np.array([
        [-0.1655426248312244, 1.4815006182631825, -3.350169285827418, 0.04282921287805452, 1.5793130151280708,
         -0.9005555639143967],
        [-1.5295656179684798, 0.049560198341365554, 0.1902953030614104, -1.5670058401787554, -0.0006116469711654807,
         0.12338897495795664],
        [0.012066536924121945, -0.0006362260393621751, 0.0027603513950938603, 0.0032996099008985023,
         -0.0006465094280817393, 0.0005791113354487314],
        [-0.001781943906145232, -0.0003564118864623932, 0.002855812821647788, -0.0002960133201829308,
         -0.0004416593982841093, 0.000983747662034829],
        [0.015349971654530814, 9.184510814422806e-06, -0.0023691059335259547, 0.0048987693712919745,
         0.00018996227662829065, 0.00014708363249382045]])
    error = np.array([1.195999750409904e-05, 1.2590526684782416e-05, -6.5749690410931046e-06, -1.3732547518198934e-05,
                      1.4473302329889512e-05])
    q = np.array([-0.02939373650806282, 0.09724176792634368, 0.03394750976373108, 0.03811965265155336,
                  0.10854799951369207, -0.031304646909322144])
    weights = np.array([0.30000001192092896] * 3 + [3.0000000000000004] * 3)      # (as the rig gave them)
    twist = 0.11999999731779099
    limits = JointLimits.make(np.array([-0.5, -twist, -0.5, -0.5, -twist, -0.5]),
                              np.array([0.5, twist, 0.5, 0.5, twist, 0.5]), np.array([2.0, 2.0, 2.0, 12.0, 12.0, 12.0]))
    dt = 1 / 24
    settings = ServoSettings(gain=5.0, method="REDUNDANCY")
    free = servo_step(H, error, q, dt, JointLimits.unlimited(6), ServoSettings(gain=5.0, method="NONE"), weights)
    for nudge in np.linspace(-1e-6, 1e-6, 9):                 # the rounding that flipped it, and around it
        step = servo_step(H, error, q + nudge, dt, limits, settings, weights)
        assert step.critical.sum() == 2 and step.rank == 5
        braking = step.velocity - free.velocity
        assert np.abs(braking).max() > 1e-3                      # the axes are braked (it is not the free step)
        np.testing.assert_allclose(H @ step.velocity, H @ free.velocity, rtol=1e-4, atol=1e-9)   # in the kernel
