"""A crowd's J in stacked calls (``rig.kinematics.stacked_jacobians``, ``servo.chain_stack``): each rig's
(J, R_wc, origin) as its own ``ChainModel`` gives it (single precision there, double here), on armatures
moved, scaled and mirrored, mixed rotation modes with the root's translation, and Rigify's chain; what
cannot be stacked (fewer rigs than a stack, two eyes, angles that are not finite) is each rig's own."""

import bpy
import numpy as np
import pytest

from addon.rig import kinematics
from addon.rig.chain import build_chain
from addon.rig.kinematics import ChainModel, JacobianRequest, stacked_jacobians
from addon.rig.pose import ChainState
from addon.rig.session import evaluated_cameras, evaluated_chain
from rigs import add_test_rig

MIXED_MODES = ("XYZ", "QUATERNION", "ZXY", "AXIS_ANGLE")
ODD_ORDERS = ("XZY", "ZYX", "YXZ", "QUATERNION")


def _model(armature):
    """The rig's chain and its own kinematics, as ``RigSession.ensure_model`` makes them."""
    chain = build_chain(armature, armature.eye_servo)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    world, matrices, _, locations, scales, parent = evaluated_chain(chain, depsgraph)
    return chain, ChainModel(chain, world, parent, matrices, evaluated_cameras(chain, depsgraph), locations, scales)


def _test_rigs(scene, modes, placements):
    """One test rig (hips -> eye, the root translating) per (location, rotation, scale) placement."""
    models = []
    for index, (location, rotation, scale) in enumerate(placements):
        armature, camera = add_test_rig(scene, modes, name=f"Rig.{index}")
        armature.location, armature.rotation_euler, armature.scale = location, rotation, scale
        settings = armature.eye_servo
        settings.camera, settings.root_bone, settings.eye_bone = camera, "hips", "eye"
        settings.use_root_translation = True
        bpy.context.view_layer.update()
        models.append(_model(armature))
    return models


def _requests(models, rng, spread=0.6):
    requests = []
    for chain, model in models:
        state = ChainState.read(chain)
        state.q = rng.uniform(-spread, spread, chain.size)
        requests.append(JacobianRequest(model, state))
    return requests


def _assert_each_as_alone(requests, results, atol):
    for request, (J, R_wc, origin) in zip(requests, results):
        J_alone, R_alone, origin_alone = request.alone()
        np.testing.assert_allclose(J, J_alone, atol=atol)
        np.testing.assert_allclose(R_wc, R_alone, atol=atol)
        np.testing.assert_allclose(origin, origin_alone, atol=atol)


@pytest.mark.parametrize("modes", [MIXED_MODES, ODD_ORDERS])
def test_stacked_rigs_see_as_each_alone(empty_scene, modes, monkeypatch):
    placements = [((0.2, 0.1, 0.0), (0.0, 0.0, 0.3), (1.0, 1.0, 1.0)),
                  ((3.0, -1.0, 0.5), (0.2, -0.1, 2.0), (1.0, 1.0, 1.0)),
                  ((-2.0, 4.0, 0.0), (0.0, 0.0, -1.2), (1.5, 1.5, 1.5)),
                  ((0.5, 2.0, 0.0), (0.0, 0.0, 0.7), (-1.0, 1.0, 1.0)),       # mirrored
                  ((1.0, 1.0, 1.0), (0.3, 0.2, 0.1), (0.7, 0.7, 0.7))]
    models = _test_rigs(empty_scene, modes, placements)
    assert len({model.structure() for _, model in models}) == 1
    stacked = []
    views = kinematics.ChainStack.views
    monkeypatch.setattr(kinematics.ChainStack, "views", lambda self, *a: stacked.append(self.count) or views(self, *a))
    rng = np.random.default_rng(4)
    for _ in range(4):
        requests = _requests(models, rng)
        _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)      # (float32 alone)
    _, moved = models[1]                                         # a root that moves: the stack follows it
    world = moved.armature_world.copy()
    world[:3, 3] += (0.5, -0.2, 0.1)
    moved.update_root(world, moved.parent_matrix)
    requests = _requests(models, rng)
    _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)
    assert stacked == [len(models)] * 5


def test_rigify_chain_stacked_as_alone(empty_scene, rigify, monkeypatch):
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
    assert bpy.ops.eye_servo.setup(root_bone="spine.001") == {"FINISHED"}
    chain, model = _model(armature)
    assert chain.rotation_modes[0] == "QUATERNION" and len(chain.bones) >= 5
    stacked = []
    views = kinematics.ChainStack.views
    monkeypatch.setattr(kinematics.ChainStack, "views", lambda self, *a: stacked.append(self.count) or views(self, *a))
    requests = _requests([(chain, model)] * 6, np.random.default_rng(8), spread=0.4)
    _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)
    assert stacked == [6]


def test_what_cannot_be_stacked_is_each_rigs_own(empty_scene, rigify):
    """Fewer rigs than ``SMALLEST_STACK``, a rig of another structure, two eyes and a state that is not finite
    (its whole group alone: the law then refuses it) give exactly what each model gives alone."""
    models = _test_rigs(empty_scene, MIXED_MODES, [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))] * 5)
    rng = np.random.default_rng(2)
    few = _requests(models[:kinematics.SMALLEST_STACK - 1], rng)
    for request, result in zip(few, stacked_jacobians(few)):
        for ours, alone in zip(result, request.alone()):
            assert np.array_equal(ours, alone)
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
    assert bpy.ops.eye_servo.setup(two_eyes=True, root_bone="spine.003") == {"FINISHED"}
    two_eyes = _model(armature)
    assert two_eyes[1].structure() is None
    requests = _requests(models[:4] + [two_eyes], rng)
    results = stacked_jacobians(requests)
    _assert_each_as_alone(requests[:4], results[:4], atol=2e-6)
    for ours, alone in zip(results[4], requests[4].alone()):
        assert np.array_equal(ours, alone)
    requests = _requests(models, rng)
    requests[2].state.euler[1, 0] = np.nan
    for request, result in zip(requests, stacked_jacobians(requests)):
        for ours, alone in zip(result, request.alone()):
            assert np.array_equal(ours, alone, equal_nan=True)
