"""X-to-Y tasks (section 4.1): each task's interaction matrix against finite differences of
its error, and each task servoed to convergence on a random 9-joint chain."""

import numpy as np
import pytest

from addon.servo import (
    ServoSettings, circle_to_ellipse, cylinder_to_lines, line_to_line, point_to_line,
    point_to_point, polygon_to_polygon, sphere_to_circle, sphere_to_point, stack_tasks,
)
from addon.servo.features import circle_feature, cylinder_feature, line_feature, sphere_feature
from synthetic import Chain, in_front_of, numeric_interaction, relative_error, run_servo

DT, GAIN = 1 / 30, 3.0


def world_task_makers(chain, q_star, rng):
    """Tasks on world primitives, with desired values as seen from q_star (so reachable)."""
    R, o = chain.camera(q_star)
    to_cam = lambda R, o, X: (np.asarray(X) - o) @ R
    rot = lambda R, u: np.asarray(u) @ R
    P = in_front_of(R, o, (0.1, -0.1), 2.0)
    u = R @ np.array([1.0, 0.4, 0.3])
    C = in_front_of(R, o, (-0.1, 0.05), 3.0)
    N = R @ np.array([0.2, 0.3, -1.0])
    A = in_front_of(R, o, (0.0, 0.1), 3.0)
    axis = R @ np.array([0.1, 1.0, 0.2])
    corners = np.array([in_front_of(R, o, xy, 2.5) for xy in ((-0.2, -0.1), (0.2, -0.12), (0.22, 0.1), (-0.2, 0.12))])

    line_star = line_feature(to_cam(R, o, P), rot(R, u)).value
    sphere_star = sphere_feature(to_cam(R, o, C), 0.3, "CENTROID_RADIUS").value
    ellipse_star = circle_feature(to_cam(R, o, C), rot(R, N), 0.4, "MOMENTS").value
    cyl = cylinder_feature(to_cam(R, o, A), rot(R, axis), 0.2).value
    seen = to_cam(R, o, corners)
    return {
        "point_to_point": lambda R, o, t: point_to_point(to_cam(R, o, P), to_cam(*chain.camera(q_star), P)[:2] / to_cam(*chain.camera(q_star), P)[2]),
        "point_to_line": lambda R, o, t: point_to_line(to_cam(R, o, P), (0.05, 0.3)),
        "line_to_line": lambda R, o, t: line_to_line(to_cam(R, o, P), rot(R, u), line_star),
        "sphere_to_circle_area": lambda R, o, t: sphere_to_circle(to_cam(R, o, C), 0.3, sphere_star[:2], sphere_star[2], "AREA"),
        "sphere_to_circle_radius": lambda R, o, t: sphere_to_circle(to_cam(R, o, C), 0.3, sphere_star[:2], sphere_star[2], "RADIUS"),
        "sphere_to_point": lambda R, o, t: sphere_to_point(to_cam(R, o, C), 0.3, sphere_star[:2]),
        "circle_to_ellipse": lambda R, o, t: circle_to_ellipse(to_cam(R, o, C), rot(R, N), 0.4, ellipse_star),
        "polygon_to_polygon": lambda R, o, t: polygon_to_polygon(to_cam(R, o, corners), seen[:, :2] / seen[:, 2:]),
        "cylinder_to_lines": lambda R, o, t: cylinder_to_lines(to_cam(R, o, A), rot(R, axis), 0.2, cyl),
        "stacked": lambda R, o, t: stack_tasks([
            point_to_line(to_cam(R, o, P), (0.05, 0.3)),
            sphere_to_circle(to_cam(R, o, C), 0.3, sphere_star[:2], sphere_star[2], "RADIUS")], weights=[1.0, 2.0]),
    }


NAMES = list(world_task_makers(Chain(np.random.default_rng(0), 9), np.zeros(9), np.random.default_rng(0)))


@pytest.mark.parametrize("name", NAMES)
def test_task_interaction_matches_finite_differences_of_its_error(name):
    rng = np.random.default_rng(11)
    chain = Chain(rng, 9)
    q_star = rng.uniform(-0.5, 0.5, 9)
    make = world_task_makers(chain, q_star, rng)[name]
    R, o = chain.camera(q_star + rng.normal(0, 0.05, 9))
    task = make(R, o, 0.0)
    assert len(task.labels) == task.error.size == task.interaction.shape[0]

    def error_of(map_point, map_dir):
        # The camera moved by R_h, t_h in its own frame; map_dir(u) = R_h^T u and
        # map_point(0) = -R_h^T t_h give the moved camera in world space.
        Rh_T = np.column_stack([map_dir(e) for e in np.eye(3)])
        return make(R @ Rh_T.T, o - R @ Rh_T.T @ map_point(np.zeros(3)), 0.0).error

    numeric = numeric_interaction(error_of)
    assert relative_error(task.interaction, numeric) < 1e-6


@pytest.mark.parametrize("name", NAMES)
def test_task_converges_on_a_9_joint_chain(name):
    rng = np.random.default_rng(12)
    chain = Chain(rng, 9)
    q_star = rng.uniform(-0.5, 0.5, 9)
    make = world_task_makers(chain, q_star, rng)[name]
    q0 = q_star + rng.normal(0, 0.05, 9)
    _, norms, _ = run_servo(chain, q0, make, 300, DT, ServoSettings(gain=GAIN, method="REDUNDANCY"))
    assert norms[-1] < 1e-6 * max(1.0, norms[0]), (name, norms[0], norms[-1])


def test_a_measure_without_the_interaction_is_the_task_s_error():
    """What a bake keys after each step (``with_interaction`` False): the same error, bit for bit."""
    rng = np.random.default_rng(21)
    for _ in range(100):
        point = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(1.5, 6.0)])
        corners = point + rng.normal(scale=0.3, size=(4, 3))
        desired = rng.normal(scale=0.2, size=2)
        cases = [
            (point_to_point, (point, desired)),
            (sphere_to_circle, (point, 0.3, desired, 0.08, "RADIUS")),
            (sphere_to_circle, (point, 0.3, desired, 0.08, "AREA")),
            (sphere_to_point, (point, 0.3, desired)),
            (polygon_to_polygon, (corners, rng.normal(scale=0.2, size=(4, 2)))),
        ]
        for task, arguments in cases:
            full = task(*arguments)
            measured = task(*arguments, with_interaction=False)
            assert measured.interaction is None and measured.labels == full.labels
            np.testing.assert_array_equal(measured.error, full.error)
    stacked = stack_tasks([point_to_point(point, desired, with_interaction=False),
                           sphere_to_point(point, 0.3, desired, with_interaction=False)], [1.0, 2.0])
    assert stacked.interaction is None and stacked.error.size == 4
