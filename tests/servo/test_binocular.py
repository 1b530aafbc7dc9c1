"""Two eyes on one tree chain, both image tasks in one H (``servo/binocular.py``, issue 13): each eye
fixates the target, so near targets make the eyes converge and far ones leave them parallel."""

import math

import numpy as np
import pytest

from addon.servo import ServoSettings, camera_jacobian, point_to_point, servo_step
from addon.servo.binocular import parallel_task, stack_eyes, vergence
from addon.servo.errors import ServoError

EYES = {"left": np.array((-0.032, 0.1, 0.1)), "right": np.array((0.032, 0.1, 0.1))}   # from the neck
#: the camera axes at rest (x right, y down, z forward): the head looks along world +Y
REST = np.column_stack(((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)))
#: joints: trunk yaw, neck pitch, then each eye's yaw and pitch
ABOVE = {"left": np.array([1, 1, 1, 1, 0, 0], dtype=bool), "right": np.array([1, 1, 0, 0, 1, 1], dtype=bool)}


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array(((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c)))


def forward(q):
    """(axes (6, 3), pivots (6, 3), {eye: (camera rotation, camera origin)}) of the tree at q."""
    trunk = _rz(q[0])
    base, neck_pivot = np.array((0.0, 0.0, 1.0)), np.array((0.0, 0.0, 1.5))
    neck = trunk @ _rx(q[1])
    axes, pivots = [np.array((0.0, 0.0, 1.0)), trunk[:, 0]], [base, neck_pivot]
    cameras = {}
    for k, (name, offset) in enumerate(EYES.items()):
        yaw, pitch = q[2 + 2 * k], q[3 + 2 * k]
        centre = neck_pivot + neck @ offset
        turned = neck @ _rz(yaw)
        axes += [neck[:, 2], turned[:, 0]]
        pivots += [centre, centre]
        cameras[name] = (turned @ _rx(pitch) @ REST, centre)
    return np.array(axes), np.array(pivots), cameras


def servo(target, steps=96, dt=1 / 24):
    q = np.zeros(6)
    weights = np.array((1.0, 1.0, 3.0, 3.0, 3.0, 3.0))
    settings = ServoSettings(gain=6.0, method="NONE")
    for _ in range(steps):
        axes, pivots, cameras = forward(q)
        errors, interactions, jacobians, above = [], [], [], []
        for name, (R, o) in cameras.items():
            task = point_to_point((target - o) @ R, (0.0, 0.0))
            errors.append(task.error)
            interactions.append(task.interaction)
            jacobians.append(camera_jacobian(axes, pivots, np.zeros(6, dtype=bool), R, o))
            above.append(ABOVE[name])
        H, e = stack_eyes(errors, interactions, jacobians, above)
        q = q + servo_step(H, e, q, dt, settings=settings, weights=weights).velocity * dt
    return q, e, forward(q)[2]


@pytest.mark.parametrize("distance, side", [(0.3, 0.05), (2.0, 0.4), (20.0, -3.0)])
def test_both_eyes_fixate_and_their_vergence_follows_from_the_geometry(distance, side):
    target = np.array((side, distance, 1.6))
    q, e, cameras = servo(target)
    assert np.abs(e).max() < 1e-3, e                                   # each eye sees it centred
    sights = {name: R[:, 2] for name, (R, _) in cameras.items()}
    rays = {name: (target - o) / np.linalg.norm(target - o) for name, (_, o) in cameras.items()}
    for name in sights:                                                # each line of sight on the target
        assert vergence(sights[name], rays[name]) < 0.1
    angle = vergence(sights["left"], sights["right"])
    assert angle == pytest.approx(vergence(rays["left"], rays["right"]), abs=0.05)
    if distance < 0.5:
        assert angle > 10.0                                            # near: they converge
    if distance > 10.0:
        assert angle < 1.0                                             # far: parallel within 1 degree


def test_the_other_eyes_branch_does_not_move_an_eye():
    axes, pivots, cameras = forward(np.zeros(6))
    R, o = cameras["left"]
    task = point_to_point((np.array((0.1, 1.0, 1.6)) - o) @ R, (0.0, 0.0))
    J = camera_jacobian(axes, pivots, np.zeros(6, dtype=bool), R, o)
    H, _ = stack_eyes([task.error], [task.interaction], [J], [ABOVE["left"]])
    np.testing.assert_array_equal(H[:, 4:], 0.0)
    with pytest.raises(ServoError):
        stack_eyes([task.error], [task.interaction], [J], [])


def _eye_views(q):
    axes, pivots, cameras = forward(q)
    return {name: (R, camera_jacobian(axes, pivots, np.zeros(6, dtype=bool), R, o) * ABOVE[name])
            for name, (R, o) in cameras.items()}


def test_the_parallel_task_moves_as_its_rows_say_and_ignores_the_trunk():
    rng = np.random.default_rng(5)
    q = rng.uniform(-0.4, 0.4, 6)
    views = _eye_views(q)
    error, H = parallel_task(views["left"][0], views["left"][1], views["right"][0], views["right"][1])
    h = 1e-6
    for i in range(6):
        moved = []
        for sign in (-1, 1):
            step = q.copy()
            step[i] += sign * h
            other = _eye_views(step)
            moved.append(parallel_task(other["left"][0], other["left"][1], other["right"][0], other["right"][1])[0])
        np.testing.assert_allclose(H[:, i], (moved[1] - moved[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(H[:, :2], 0.0, atol=1e-12)          # the trunk turns both eyes alike
    parallel = q.copy()
    parallel[4:] = q[2:4]                                            # the same yaw and pitch: parallel
    views = _eye_views(parallel)
    np.testing.assert_allclose(parallel_task(views["left"][0], views["left"][1], views["right"][0],
                                             views["right"][1])[0], 0.0, atol=1e-12)


def test_the_parallel_task_refuses_eyes_looking_apart():
    q = np.zeros(6)
    q[4] = 2.0                                                      # the right eye turned 115 degrees
    views = _eye_views(q)
    with pytest.raises(ServoError, match="90 degrees apart"):
        parallel_task(views["left"][0], views["left"][1], views["right"][0], views["right"][1])
