"""The rows of H = L J (eq. 4-5) of the paper's other features (issue 14: a line, a circle, a cylinder,
a point kept on a line) against the image motion Blender shows when each joint moves: every DoF
perturbed, the pose written, the depsgraph evaluated, the task's error measured through the
evaluated eye camera; on the sample humanoid and Rigify's metarig."""

import bpy
import numpy as np
import pytest

from addon.rig.kinematics import chain_jacobian
from addon.rig.session import RigSession, evaluated_chain
from addon.rig.targets import SphereCache, TargetReader, evaluated_world, tasks_for_camera
from rigs import each_joint_moved
from test_convergence import build


@pytest.mark.parametrize("kinds", ["line", "circle", "cylinder", "point_on_line"])
@pytest.mark.parametrize("rig", ["humanoid", "rigify"])
def test_each_rows_image_motion_matches_blender(rig, kinds):
    from test_convergence import KINDS
    scene, armature = build(rig, KINDS[kinds], binding=False)
    session = RigSession(armature, scene)
    chain = session.chain
    state = session.read_state()
    state.q = np.random.default_rng(4).uniform(-0.05, 0.05, chain.size)
    state.write()
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    world, matrices, camera_world, locations, scales, _ = evaluated_chain(chain, depsgraph)
    J, R_wc, origin = chain_jacobian(chain, state, world, matrices, camera_world, locations, scales)
    primitives = TargetReader(armature.eye_servo, session.intrinsics, SphereCache()).at(evaluated_world(depsgraph))
    task = tasks_for_camera(primitives, R_wc, origin, session.intrinsics, False).task
    H = task.interaction @ J
    assert np.abs(H).max() > 0.1                         # the joints do move this image
    h = 1e-2                                             # Blender evaluates in float32
    moved = each_joint_moved(state, h, lambda s: session.step(s, bpy.context.evaluated_depsgraph_get(), 0.0).error)
    for i, errors in enumerate(moved):
        np.testing.assert_allclose(H[:, i], (errors[1] - errors[0]) / (2 * h), rtol=1e-2, atol=1e-3,
                                   err_msg=f"{kinds}: joint {chain.labels()[i]}, rows {task.labels}")


@pytest.mark.parametrize("kinds", ["sphere_and_point", "centre_polygon_point", "line_and_point", "circle", "cylinder",
                                   "point_on_line"])
@pytest.mark.parametrize("rig", ["humanoid", "rigify", "bvh"])
def test_the_stacked_rows_are_the_core_tasks_stacked(rig, kinds):
    # the rig stacks every target's plain-float rows into one error and one interaction matrix (servo.tasks'
    # row forms): the same as the core's tasks of each target (its Task API) stacked by eq. 13, weights included
    from addon.servo import (circle_to_ellipse, cylinder_to_lines, line_to_line, point_to_line, point_to_point,
                             polygon_to_polygon, sphere_to_circle, sphere_to_point, stack_tasks)
    from test_convergence import KINDS
    scene, armature = build(rig, KINDS[kinds], binding=False)
    for index, target in enumerate(armature.eye_servo.targets):
        target.weight = (2.0, 0.5, 1.0)[index % 3]
    session = RigSession(armature, scene)
    state = session.read_state()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    world, matrices, camera_world, locations, scales, _ = evaluated_chain(session.chain, depsgraph)
    _, R_wc, origin = chain_jacobian(session.chain, state, world, matrices, camera_world, locations, scales)
    primitives = TargetReader(armature.eye_servo, session.intrinsics, SphereCache()).at(evaluated_world(depsgraph))
    for with_interaction in (True, False):
        got = tasks_for_camera(primitives, R_wc, origin, session.intrinsics, False, with_interaction).task
        tasks = []
        for p in primitives:
            seen = (p.points - origin) @ R_wc
            if p.relation == "ON_LINE":
                tasks.append(point_to_line(seen[0], p.feature))
            elif p.kind == "LINE":
                tasks.append(line_to_line(seen[0], seen[1] - seen[0], p.feature))
            elif p.kind == "CIRCLE":
                tasks.append(circle_to_ellipse(seen[0], seen[1] - seen[0], p.radius, p.feature))
            elif p.kind == "CYLINDER":
                tasks.append(cylinder_to_lines(seen[0], seen[1] - seen[0], p.radius, p.feature))
            elif p.kind == "POINT":
                tasks.append(point_to_point(seen[0], p.desired[0], with_interaction))
            elif p.kind == "SPHERE":
                tasks.append(sphere_to_circle(seen[0], p.radius, p.desired[0], p.desired_size, "RADIUS", with_interaction))
            elif p.kind == "SPHERE_CENTRE":
                tasks.append(sphere_to_point(seen[0], p.radius, p.desired[0], with_interaction))
            else:
                tasks.append(polygon_to_polygon(seen, p.desired, with_interaction))
        if not with_interaction:
            tasks = [t if t.interaction is None else t._replace(interaction=None) for t in tasks]
        want = stack_tasks(tasks, [p.weight for p in primitives])
        assert got.labels == want.labels
        np.testing.assert_allclose(got.error, want.error, rtol=1e-12, atol=1e-15)
        if with_interaction:
            np.testing.assert_allclose(got.interaction, want.interaction, rtol=1e-12, atol=1e-15)
        else:
            assert got.interaction is None
    # what each target looks like (the overlay, passive perception) does not depend on its weight
    weighted = tasks_for_camera(primitives, R_wc, origin, session.intrinsics, True).targets
    plain = tasks_for_camera([p._replace(weight=1.0) for p in primitives], R_wc, origin, session.intrinsics, True).targets
    for a, b in zip(weighted, plain):
        np.testing.assert_allclose(a.current, b.current, rtol=1e-12, atol=1e-15)
