"""The footstep planner and the two-bone knee (addon.gait): feet that never slide on
straight, stopping and curved walks, the step rate v / D, and the knee's geometry."""

import numpy as np
import pytest

from addon.gait import FootPlan, plan_feet, two_bone_knee

HALF_HIPS = 0.1          # half the distance between the hips (m)
HIP_HEIGHT, ANKLE_HEIGHT = 0.9, 0.08
D, LEAD = 0.3, 0.6


def walk(mid, side=(1.0, 0, 0), **settings):
    """The plan for a mid-hip path (N, 3), hips and frame-0 ankles HALF_HIPS to either side."""
    off = HALF_HIPS * np.asarray(side)
    hl, hr = mid + off, mid - off
    al, ar = hl[0] + [0, 0, ANKLE_HEIGHT - HIP_HEIGHT], hr[0] + [0, 0, ANKLE_HEIGHT - HIP_HEIGHT]
    settings = {"step_length": D, "lead": LEAD, **settings}
    return plan_feet(hl, hr, al, ar, **settings), hl, hr, al, ar


def straight(n=200, speed=0.02):
    """Walking along -y at constant speed (m per frame)."""
    y = -speed * np.arange(n)
    return np.stack([np.zeros(n), y, np.full(n, HIP_HEIGHT)], axis=1)


def assert_planted_still(plan):
    """Every pair of consecutive frames on which a foot is planted has it bitwise equal."""
    for foot, planted in ((plan.left, plan.left_planted), (plan.right, plan.right_planted)):
        both = planted[1:] & planted[:-1]
        assert both.sum() > 0
        assert np.array_equal(foot[1:][both], foot[:-1][both])


def at(points, t):
    k = min(int(np.floor(t)), len(points) - 2)
    return points[k] + (t - k) * (points[k + 1] - points[k])


def test_straight_walk_planted_feet_are_bitwise_still_and_never_both_up():
    plan, *_ = walk(straight())
    assert isinstance(plan, FootPlan)
    assert_planted_still(plan)
    assert np.all(plan.left_planted | plan.right_planted)
    assert (~plan.left_planted).any() and (~plan.right_planted).any()


def test_feet_alternate_and_lift_in_swing():
    plan, *_ = walk(straight())
    feet = [foot for foot, _, _ in plan.steps]
    assert feet == ["RL"[i % 2] for i in range(len(feet))] and len(feet) > 6
    assert np.all(np.diff([frame for _, frame, _ in plan.steps]) > 0)
    # the swinging foot, frame by frame, alternates too
    swinging = np.where(~plan.right_planted, "R", np.where(~plan.left_planted, "L", ""))
    runs = [k for i, k in enumerate(swinging) if k and (i == 0 or swinging[i - 1] != k)]
    assert runs == feet
    assert plan.left[:, 2].max() == pytest.approx(ANKLE_HEIGHT + 0.05, abs=2e-3)


def test_landings_lead_the_body_by_lead_step_lengths():
    mid = straight()
    plan, *_ = walk(mid)
    ahead = [(pos - at(mid, frame)) @ [0, -1, 0] for _, frame, pos in plan.steps[2:-3]]
    assert len(ahead) > 5
    np.testing.assert_allclose(ahead, LEAD * D, rtol=0.1)


def test_walk_ends_with_both_feet_at_rest_under_the_body():
    plan, *_ = walk(straight())
    assert plan.left_planted[-1] and plan.right_planted[-1]   # the last lands as the body stops
    assert plan.steps[-1][1] == pytest.approx(199)
    mid = straight()
    plan, hl, hr, al, ar = walk(np.vstack([mid, np.repeat(mid[-1:], 10, axis=0)]))
    assert plan.left_planted[-11:].all() and plan.right_planted[-11:].all()
    assert np.array_equal(plan.left[-11:], np.tile(plan.left[-1], (11, 1)))
    np.testing.assert_allclose(plan.left[-1] - hl[-1], al - hl[0], atol=1e-12)
    np.testing.assert_allclose(plan.right[-1] - hr[-1], ar - hr[0], atol=1e-12)
    assert np.array_equal(plan.steps[-1][2], plan.right[-1])
    assert np.array_equal(plan.steps[-2][2], plan.left[-1])


def test_feet_do_not_move_while_the_body_is_still():
    go = straight(60, 0.02)
    mid = np.vstack([go, np.repeat(go[-1:], 20, axis=0), go[1:] + (go[-1] - go[0])])
    plan, *_ = walk(mid)
    still = slice(59, 80)
    assert not plan.right_planted[still].all()                # caught mid-swing: it hangs still
    for foot in (plan.left, plan.right):
        assert np.array_equal(foot[still], np.repeat(foot[59:60], 21, axis=0))
    assert_planted_still(plan)
    assert np.all(plan.left_planted | plan.right_planted)
    assert len(plan.steps) > 8


def test_curved_walk_plants_on_the_hip_track():
    angle = np.linspace(0, np.pi / 2, 150)
    mid = np.stack([2 * np.cos(angle), 2 * np.sin(angle), np.full(150, HIP_HEIGHT)], axis=1)
    plan, hl, hr, al, ar = walk(mid, side=(1.0, 0, 0))
    assert_planted_still(plan)
    assert np.all(plan.left_planted | plan.right_planted)
    spacing = np.linalg.norm(np.diff(mid, axis=0), axis=1).max()
    for foot, pos in ((f, p) for f, _, p in plan.steps):
        hips, ankle = (hl, al) if foot == "L" else (hr, ar)
        on_track = pos[:2] - (ankle - hips[0])[:2]
        assert np.linalg.norm(hips[:, :2] - on_track, axis=1).min() < spacing
        assert pos[2] == ankle[2]


def test_no_motion_no_steps():
    mid = np.repeat(straight(1), 40, axis=0)
    plan, hl, hr, al, ar = walk(mid)
    assert plan.steps == []
    assert plan.left_planted.all() and plan.right_planted.all()
    assert np.array_equal(plan.left, np.tile(al, (40, 1)))
    assert np.array_equal(plan.right, np.tile(ar, (40, 1)))


@pytest.mark.parametrize("speed", [0.01, 0.025, 0.04])
@pytest.mark.parametrize("step_length", [0.25, 0.4])
def test_step_rate_is_speed_over_step_length(speed, step_length):
    plan, *_ = walk(straight(400, speed), step_length=step_length)
    frames = np.array([frame for _, frame, _ in plan.steps[1:-3]])
    rate = 1 / np.diff(frames)          # steps per frame
    np.testing.assert_allclose(rate, speed / step_length, rtol=1e-9)


def test_plan_feet_rejects_bad_input():
    mid = straight(10)
    good = (mid, mid, mid[0], mid[0])
    with pytest.raises(ValueError, match="non-finite"):
        plan_feet(np.where(np.arange(10)[:, None] == 3, np.nan, mid), *good[1:])
    with pytest.raises(ValueError, match="differ"):
        plan_feet(mid, mid[:5], *good[2:])
    with pytest.raises(ValueError, match="shape"):
        plan_feet(*good[:2], mid, mid[0])
    with pytest.raises(ValueError, match="step_length"):
        plan_feet(*good, step_length=0)
    with pytest.raises(ValueError, match="lead"):
        plan_feet(*good, lead=1.0)


def bend_perpendicular(hip, ankle, bend):
    u = (ankle - hip) / np.linalg.norm(ankle - hip, axis=1, keepdims=True)
    return bend - np.sum(bend * u, axis=1, keepdims=True) * u


def test_knee_reaches_with_both_bone_lengths_on_the_bend_side():
    rng = np.random.default_rng(7)
    n, thigh, shin = 500, 0.45, 0.42
    hip = rng.normal(size=(n, 3))
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    ankle = hip + rng.uniform(abs(thigh - shin) + 0.01, thigh + shin - 0.01, (n, 1)) * direction
    bend = rng.normal(size=(n, 3))
    knee, reached = two_bone_knee(hip, ankle, thigh, shin, bend)
    assert knee.shape == (n, 3) and reached.all()
    np.testing.assert_allclose(np.linalg.norm(knee - hip, axis=1), thigh, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(ankle - knee, axis=1), shin, atol=1e-9)
    assert np.all(np.sum((knee - hip) * bend_perpendicular(hip, ankle, bend), axis=1) > 0)
    # in the plane of the leg and the bend direction
    normal = np.cross(ankle - hip, bend)
    np.testing.assert_allclose(np.sum((knee - hip) * normal, axis=1), 0, atol=1e-9)


def test_knee_out_of_reach_is_a_straight_leg():
    hip = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    ankle = np.array([[0.3, -0.2, 0.0], [0, 0.01, 0.99]])       # too far, too near
    knee, reached = two_bone_knee(hip, ankle, 0.5, 0.4, [0, -1.0, 0])
    assert not reached.any()
    u = (ankle - hip) / np.linalg.norm(ankle - hip, axis=1, keepdims=True)
    np.testing.assert_allclose(knee, hip + 0.5 * u, atol=1e-12)


def test_knee_single_point_and_parallel_bend():
    knee, reached = two_bone_knee([0, 0, 1.0], [0, -0.1, 0.3], 0.4, 0.4, [0, -1.0, 0])
    assert knee.shape == (1, 3) and reached[0] and knee[0, 1] < -0.1
    hip, ankle = np.array([0, 0, 1.0]), np.array([0, 0, 0.4])
    first, ok = two_bone_knee(hip, ankle, 0.4, 0.4, ankle - hip)
    again, _ = two_bone_knee(hip, ankle, 0.4, 0.4, ankle - hip)
    assert ok[0] and np.array_equal(first, again)
    assert np.linalg.norm(first - hip) == pytest.approx(0.4)
    assert np.linalg.norm(ankle - first) == pytest.approx(0.4)


def test_knee_rejects_bad_input():
    hip, ankle, bend = np.zeros((4, 3)), np.ones((4, 3)), [0, 1.0, 0]
    with pytest.raises(ValueError, match="non-finite"):
        two_bone_knee(hip, [np.inf, 0, 0], 0.4, 0.4, bend)
    with pytest.raises(ValueError, match="thigh_length"):
        two_bone_knee(hip, ankle, 0.0, 0.4, bend)
    with pytest.raises(ValueError, match="shin_length"):
        two_bone_knee(hip, ankle, 0.4, -1, bend)
    with pytest.raises(ValueError, match="same number of frames"):
        two_bone_knee(hip, np.ones((3, 3)), 0.4, 0.4, bend)
    with pytest.raises(ValueError, match="shape"):
        two_bone_knee(hip, ankle, 0.4, 0.4, [0, 1.0])
