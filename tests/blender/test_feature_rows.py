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
