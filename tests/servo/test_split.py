"""The task's split (servo/split.py) and the final guarantee's scaling (servo/saturation.py): exact
where the chain can make the image motion, a bounded step where it barely can, a kernel that never
disturbs the task, and a saturated task scaled as a whole, never bent."""

import numpy as np
import pytest

from addon.servo import JointLimits, ServoSettings, servo_step
from addon.servo.saturation import velocity_bounds
from addon.servo.split import ORTHONORMAL_TOLERANCE, split_task


def _matrix(rng, singular, n):
    l = len(singular)
    U, _ = np.linalg.qr(rng.normal(size=(l, l)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return U @ np.diag(singular) @ V[:, :l].T


def test_a_well_conditioned_task_is_inverted_exactly_and_its_null_space_projector_is_exact():
    rng = np.random.default_rng(1)
    for _ in range(50):
        H = _matrix(rng, rng.uniform(0.5, 3.0, 6), 9)
        split = split_task(H)
        rate = rng.normal(size=6)
        velocity, nu, _ = split.solve(rate, reach=np.inf)
        assert split.rank == 6 and split.weak == 0 and nu == 0.0
        np.testing.assert_allclose(velocity, np.linalg.pinv(H) @ rate, rtol=1e-9, atol=1e-12)
        assert split.kernel_size == 3
        P = split.kernel_columns(list(range(9)))               # the whole projector, column by column
        E = np.linalg.svd(H)[2][6:].T                          # a basis of Ker H from numpy's SVD
        np.testing.assert_allclose(P, E @ E.T, atol=1e-12)     # the same projector
        z = rng.normal(size=9)
        np.testing.assert_allclose(split.project(z), P @ z, atol=1e-12)
        assert np.abs(H @ P).max() < 1e-12                     # eq. 1: the null space never moves the task
        joints = [1, 4, 7]                                     # the columns the limit schemes use
        np.testing.assert_allclose(split.kernel_columns(joints), P[:, joints], atol=1e-15)


def test_the_null_space_projector_is_exact_even_when_the_task_has_directions_far_weaker_than_its_strongest():
    """The row basis V = (H D)^T U / sigma made from the l x l Gram is orthonormal only to about
    eps (sigma_max / sigma_min)^2 (8e-10 at 1/4000), as ``projector_error`` says; ``refine`` corrects
    it, so that P = I - V V^T is the projector on Ker H to rounding, and a joint the task fixes has no
    kernel share (the redundancy scheme would invert that share, eq. 11)."""
    rng = np.random.default_rng(7)
    n = 6
    for _ in range(200):
        singular = np.array([1.0, 10 ** rng.uniform(-3, -1), 10 ** rng.uniform(-5, -3)]) * 10 ** rng.uniform(-1, 1)
        W, _ = np.linalg.qr(np.column_stack((np.eye(n)[5], rng.normal(size=(n, 2)))))     # e_5 in the row space:
        U, _ = np.linalg.qr(rng.normal(size=(3, 3)))                                      # the task fixes joint 5
        H = U @ np.diag(singular) @ W.T
        split = split_task(H)
        assert split.rank == 3 and split.kernel_size == 3
        V = split.row_basis                                    # as made: within its stated error
        assert np.abs(V.T @ V - np.eye(3)).max() <= split.projector_error
        assert split.refine() and not split.refine()
        V = split.row_basis
        assert np.abs(V.T @ V - np.eye(3)).max() <= ORTHONORMAL_TOLERANCE
        assert split.projector_error < 2e-13
        P = split.kernel_columns(list(range(n)))
        E = np.linalg.svd(H)[2][3:].T                          # Ker H from numpy's SVD
        np.testing.assert_allclose(P, E @ E.T, atol=2e-13)
        assert abs(P[5, 5]) < 2e-13                            # joint 5 has no share in the kernel


def test_a_weak_direction_is_exact_while_its_step_is_small_and_bounded_beyond():
    rng = np.random.default_rng(2)
    H = _matrix(rng, [3.0, 2.0, 1e-3], 6)                     # one direction the chain can barely make
    split = split_task(H, conditioning=0.1)
    assert split.weak == 1 and split.rank == 3
    U, sigma, Vt = np.linalg.svd(H)
    small = 1e-6 * U[:, 2]                                     # needs 1e-3 of joint velocity: within reach
    velocity, nu, _ = split.solve(small, reach=0.5)
    assert nu == 0.0
    expected = np.linalg.pinv(H) @ small
    # the Gram matrix squares the conditioning (3e3 -> 9e6): 1e-9 of the step is its float64 precision
    np.testing.assert_allclose(velocity, expected, rtol=0, atol=1e-9 * np.linalg.norm(expected))
    large = 1e-2 * U[:, 2] + 0.3 * U[:, 0]                     # would need 10 units of joint velocity
    velocity, nu, _ = split.solve(large, reach=0.5)
    weak_part = Vt[2] @ velocity
    assert nu > 0.0 and abs(weak_part) == pytest.approx(0.5, rel=1e-5)      # held at the reach
    np.testing.assert_allclose(Vt[0] @ velocity, 0.3 / sigma[0], rtol=1e-9)  # the strong one exact


@pytest.mark.parametrize("rows", [3, 8])                   # fewer rows than joints (the l x l Gram), and more
def test_the_share_of_the_image_motion_the_reach_holds_back_is_what_the_step_misses(rows):
    """``solve``'s third value: |r - H D y| / |r| for a rate r in the task's range (the image motion the
    trust region withheld, which makes the error lag exp(-lambda t)); 0 while the reach holds nothing."""
    rng = np.random.default_rng(4)
    n = 6
    for _ in range(20):
        singular = [3.0, 1.0, 10 ** rng.uniform(-3.5, -2)] + ([0.5, 0.2, 0.1][:min(rows, n) - 3])
        H = _matrix(rng, singular, n) if rows <= n else rng.normal(size=(rows, 3)) @ _matrix(rng, singular[:3], n)
        split = split_task(H, conditioning=0.1)
        U, sigma, _ = np.linalg.svd(H)
        rank = int((sigma > 1e-9 * sigma[0]).sum())
        rate = U[:, :rank] @ rng.normal(size=rank) * 0.3      # in the task's range ...
        rate += 0.02 * U[:, rank - 1]                          # ... its weakest direction past the reach
        velocity, nu, held = split.solve(rate, reach=np.inf)
        assert nu == 0.0 and held == 0.0
        velocity, nu, held = split.solve(rate, reach=0.05)
        assert nu > 0.0 and 0.0 < held < 1.0
        assert held == pytest.approx(np.linalg.norm(rate - H @ velocity) / np.linalg.norm(rate), rel=1e-6)


@pytest.mark.parametrize("rows", [3, 8])                   # fewer rows than joints (the l x l Gram), and more
def test_the_reach_counts_only_the_joints_it_weighs(rows):
    """A weak direction made by a joint of reach weight 0 (a root translation) is exact; one shared
    with counted joints is held so that its counted part stays within the reach."""
    rng = np.random.default_rng(4)
    n = 6
    H = rng.normal(size=(rows, n))
    H[-1, :5] = H[:-1, 5] = 0.0                              # the last row: joint 5 alone makes it, and barely
    H[-1, 5] = 1e-3
    split = split_task(H, conditioning=0.1)
    assert split.weak == 1
    U, sigma, Vt = np.linalg.svd(H, full_matrices=False)
    weak = Vt[split.rank - 1]                                # the weak direction: (nearly) joint 5 alone
    assert abs(weak[5]) > 0.99
    rate = 1e-2 * U[:, split.rank - 1] + 0.1 * U[:, 0]
    exact = np.linalg.pinv(H) @ rate
    counted = np.ones(n)
    counted[5] = 0.0
    velocity, nu, _ = split.solve(rate, reach=0.5, counted=counted)
    assert nu == 0.0                                         # only joint 5 asks for the long step: not counted
    np.testing.assert_allclose(velocity, exact, rtol=1e-7, atol=1e-9 * np.abs(exact).max())
    velocity, nu, _ = split.solve(rate, reach=0.5)              # all counted: held at the reach
    assert nu > 0.0 and abs(weak @ velocity) == pytest.approx(0.5, rel=1e-5)
    counted[5] = 0.5                                         # half counted: the direction may go twice as far
    velocity, nu, _ = split.solve(rate, reach=0.5, counted=counted)
    share = np.linalg.norm(counted * weak)
    assert nu > 0.0 and abs(weak @ velocity) * share == pytest.approx(0.5, rel=1e-5)


def test_the_trust_region_varies_continuously_with_the_error():
    rng = np.random.default_rng(3)
    H = _matrix(rng, [2.0, 1.0, 3e-3], 5)
    split = split_task(H, conditioning=0.1)
    U = np.linalg.svd(H)[0]
    sizes = np.linspace(0.0, 0.05, 2000)
    steps = [split.solve(size * U[:, 2] + 0.01 * U[:, 0], reach=0.4)[:2] for size in sizes]
    velocities = np.array([v for v, _ in steps])
    assert steps[0][1] == 0.0 and steps[-1][1] > 0.0                  # the reach starts to bind on the way
    lipschitz = (sizes[1] - sizes[0]) / 3e-3                          # the exact inverse's own slope, 1 / sigma
    assert np.linalg.norm(np.diff(velocities, axis=0), axis=1).max() <= 1.001 * lipschitz   # no jump


@pytest.mark.parametrize("method", ["NONE", "GRADIENT", "REDUNDANCY"])
def test_a_saturated_step_scales_the_task_as_a_whole(method):
    """Whenever the limits hold the step (and it is not reported bent), its image motion is exactly
    task_scale x the motion of the unlimited law: the error keeps its direction."""
    rng = np.random.default_rng(4)
    settings = ServoSettings(gain=4.0, method=method)
    scaled = bent = 0
    for _ in range(400):
        n, l = int(rng.integers(4, 12)), int(rng.integers(1, 4))
        H = rng.normal(size=(l, n))
        lower, upper = -rng.uniform(0.2, 1.0, n), rng.uniform(0.2, 1.0, n)
        q = lower + (upper - lower) * rng.uniform(0.0, 1.0, n)
        limits = JointLimits.make(lower, upper, rng.uniform(0.3, 3.0, n))
        error = rng.normal(size=l) * 0.3
        dt = 1 / 24
        result = servo_step(H, error, q, dt, limits, settings)
        lo, hi = velocity_bounds(q, limits, dt)
        assert (result.velocity >= lo - 1e-12).all() and (result.velocity <= hi + 1e-12).all()
        if result.task_scale == 1.0 and not result.saturated.any():
            continue
        free = servo_step(H, error, q, dt, JointLimits.unlimited(n), ServoSettings(gain=4.0, method="NONE"))
        if result.bent:
            bent += 1
            continue
        scaled += 1
        np.testing.assert_allclose(H @ result.velocity, result.task_scale * (H @ free.velocity), atol=1e-7)
    assert scaled > 50, scaled


def test_a_task_only_the_speed_limits_cut_keeps_its_direction_at_any_scale():
    """Joints far inside wide ranges, their speeds tiny against the step the law wants (the one-frame
    tracking of a gaze shift on a slow trunk): nearly every step is scaled below ``BEND_BELOW``; none is
    bent, each moves the image by task_scale x the unlimited law's motion. (Bent before: the bounded least squares was taken
    whenever the scale fell below 0.1, whatever held the step.)"""
    from addon.servo.law import BEND_BELOW
    rng = np.random.default_rng(11)
    dt = 1 / 24
    settings = ServoSettings(gain=24.0, method="REDUNDANCY")
    scales = []
    for _ in range(200):
        n, l = int(rng.integers(4, 12)), int(rng.integers(1, 4))
        H = rng.normal(size=(l, n))
        limits = JointLimits.make(np.full(n, -10.0), np.full(n, 10.0), rng.uniform(0.005, 0.02, n))
        error = rng.normal(size=l)
        q = rng.uniform(-0.5, 0.5, n)
        result = servo_step(H, error, q, dt, limits, settings)
        free = servo_step(H, error, q, dt, JointLimits.unlimited(n), ServoSettings(gain=24.0, method="NONE"))
        assert not result.bent
        wanted = H @ free.velocity
        np.testing.assert_allclose(H @ result.velocity, result.task_scale * wanted,
                                   atol=1e-9 * (1.0 + float(np.abs(wanted).max())))
        scales.append(result.task_scale)
    assert sum(scale < BEND_BELOW for scale in scales) >= 180, sorted(scales)[-20:]    # the regime tested


def test_a_task_a_joints_range_stops_is_bent_round_it_and_one_resting_at_its_limit_does_not_count():
    """The task wants joint 0 up, which rests at its upper limit, and there is no null space to go round it
    in: the scaled step stops (below ``BEND_BELOW``), and the bounded least squares moves the other joint to
    do what it can (bent). A task that moves only joints 1 and 2, with joint 0 resting at its limit (held
    there, not pushed), cut by their speed limits alone: scaled, its direction kept, not bent."""
    from addon.servo.law import BEND_BELOW
    dt = 1 / 24
    H = np.array([[1.0, 0.3], [0.0, 1.0]])                              # two joints, no null space to go round in
    limits = JointLimits.make(np.array([-1.0, -1.0]), np.array([0.5, 1.0]), np.array([50.0, 50.0]))
    stopped = servo_step(H, np.array([-1.0, 0.0]), np.array([0.5, 0.0]), dt, limits, ServoSettings(gain=4.0, method="NONE"))
    assert stopped.bent and stopped.task_scale < BEND_BELOW
    assert stopped.velocity[0] <= 1e-12 and abs(stopped.velocity[1]) > 0.1      # the other joint does what it can
    at_limit = np.array([0.5, 0.0, 0.0])
    slow = JointLimits.make(np.array([-1.0, -1.0, -1.0]), np.array([0.5, 1.0, 1.0]), np.array([50.0, 0.01, 0.01]))
    H_others = np.array([[0.0, 0.3, 0.0], [0.0, 0.1, 1.0]])              # joint 0 moves nothing
    cut = servo_step(H_others, np.array([-1.0, 0.5]), at_limit, dt, slow, ServoSettings(gain=4.0, method="NONE"))
    free = servo_step(H_others, np.array([-1.0, 0.5]), at_limit, dt, JointLimits.unlimited(3),
                      ServoSettings(gain=4.0, method="NONE"))
    assert cut.task_scale < BEND_BELOW and not cut.bent and cut.saturated[0]
    np.testing.assert_allclose(H_others @ cut.velocity, cut.task_scale * (H_others @ free.velocity), rtol=1e-6, atol=1e-12)


def test_a_locked_joint_outside_its_range_stays_still_in_a_bent_step_as_in_an_unbent_one():
    """A joint of weight 0 is locked: it stays where it is, even outside its range (where the velocity
    box would push it back in). The bounded least squares of a bent step moved it back by its bound
    (19 of 3,000 random steps); the law's other steps (``scale_into_box``) never did."""
    dt = 1 / 24
    H = np.array([[1.0, 0.3, 0.5], [0.0, 1.0, -0.4]])
    limits = JointLimits.make(np.array([-1.0, -1.0, -1.0]), np.array([0.5, 1.0, 1.0]), np.full(3, 50.0))
    q = np.array([0.5, 0.0, 1.2])                                         # joint 2 past its upper limit, locked
    weights = np.array([1.0, 1.0, 0.0])
    bent = servo_step(H, np.array([-1.0, 0.0]), q, dt, limits, ServoSettings(gain=4.0, method="NONE"), weights)
    assert bent.bent
    assert bent.velocity[2] == 0.0 and abs(bent.velocity[1]) > 0.1
    plain = servo_step(H, np.array([0.5, 0.0]), q, dt, limits, ServoSettings(gain=4.0, method="NONE"), weights)
    assert not plain.bent and plain.velocity[2] == 0.0


def test_the_painting_on_an_ill_conditioned_chain_falls_every_step():
    """Four points on a chain whose pivots lie nearly on one line (the eye's translations are weak, as
    on a spine): the error falls every step, as (1 - lambda dt)^k over its first two decades, and converges."""
    from synthetic import to_camera
    from addon.servo import camera_jacobian, polygon_to_polygon
    rng = np.random.default_rng(5)
    n = 12
    axes = np.array([np.eye(3)[i % 3] for i in range(n)])
    heights = np.repeat([0.0, 0.12, 0.24, 0.36], 3)

    def forward(q):
        R = np.eye(3)
        origin = np.zeros(3)
        world_axes, pivots = [], []
        for i in range(n):
            pivot = origin + R @ np.array([0.0, 0.0, heights[i] - (heights[i - 1] if i else 0.0)])
            axis = R @ axes[i]
            world_axes.append(axis)
            pivots.append(pivot)
            c, s = np.cos(q[i]), np.sin(q[i])
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            R = (np.eye(3) + s * K + (1 - c) * K @ K) @ R
            origin = pivot
        eye = origin + R @ np.array([0.0, 0.08, 0.05])
        camera = R @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)   # looks along +Y
        return np.array(world_axes), np.array(pivots), camera, eye

    q_goal = rng.uniform(-0.1, 0.1, n)
    _, _, R, o = forward(q_goal)
    centre = o + R[:, 2] * 2.7
    corners = np.array([centre + sx * 0.4 * R[:, 0] + sy * 0.3 * R[:, 1] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    desired = np.array([c[:2] / c[2] for c in to_camera(R, o, corners)])
    q = np.zeros(n)
    dt, settings = 1 / 24, ServoSettings(gain=5.0, method="NONE")
    norms = []
    for _ in range(80):
        world_axes, pivots, R, o = forward(q)
        task = polygon_to_polygon(to_camera(R, o, corners), desired)
        norms.append(np.linalg.norm(task.error))
        H = task.interaction @ camera_jacobian(world_axes, pivots, np.zeros(n, dtype=bool), R, o)
        q = q + servo_step(H, task.error, q, dt, None, settings).velocity * dt
    norms = np.array(norms)
    assert np.linalg.svd(H, compute_uv=False)[5] < 1e-2 * np.linalg.svd(H, compute_uv=False)[0]   # weak indeed
    assert (norms[1:] <= 1.05 * norms[:-1] + 1e-4).all()
    ideal = norms[0] * (1 - 5.0 * dt) ** np.arange(80)
    keep = ideal > 1e-2 * norms[0]          # the first two decades: the weak directions' own pace shows after
    assert np.abs(norms[keep] / ideal[keep] - 1).max() < 0.05
    assert norms[-1] < 1e-4
