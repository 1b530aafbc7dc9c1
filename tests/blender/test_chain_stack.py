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
    for request, views in zip(requests, results):
        alone = request.alone()
        assert len(views) == len(alone) == 1
        for ours, theirs in zip(views[0], alone[0]):          # J, R_wc, origin
            np.testing.assert_allclose(ours, theirs, atol=atol)


def _assert_exactly_alone(request, views):
    alone = request.alone()
    assert len(views) == len(alone)
    for eye, theirs in zip(views, alone):
        for ours, its in zip(eye, theirs):
            assert np.array_equal(ours, its, equal_nan=True)


def _counted(monkeypatch, owner, name):
    """The calls of ``owner.name`` (their ``self``), as they happen."""
    calls, original = [], getattr(owner, name)

    def counted(self, *arguments):
        calls.append(self)
        return original(self, *arguments)
    monkeypatch.setattr(owner, name, counted)
    return calls


@pytest.mark.parametrize("modes", [MIXED_MODES, ODD_ORDERS])
def test_stacked_rigs_see_as_each_alone(empty_scene, modes, monkeypatch):
    placements = [((0.2, 0.1, 0.0), (0.0, 0.0, 0.3), (1.0, 1.0, 1.0)),
                  ((3.0, -1.0, 0.5), (0.2, -0.1, 2.0), (1.0, 1.0, 1.0)),
                  ((-2.0, 4.0, 0.0), (0.0, 0.0, -1.2), (1.5, 1.5, 1.5)),
                  ((0.5, 2.0, 0.0), (0.0, 0.0, 0.7), (-1.0, 1.0, 1.0)),       # mirrored
                  ((1.0, 1.0, 1.0), (0.3, 0.2, 0.1), (0.7, 0.7, 0.7))]
    models = _test_rigs(empty_scene, modes, placements)
    assert len({model.structure() for _, model in models}) == 1
    stacked = _counted(monkeypatch, kinematics.ChainStack, "views")
    rng = np.random.default_rng(4)
    for _ in range(4):
        requests = _requests(models, rng)
        _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)      # (float32 alone)
    assert len(stacked) == 4
    again = stacked_jacobians(requests)                          # the same poses: the views kept, not computed
    assert len(stacked) == 4 and all(request.model.views_at(request.state) is views
                                     for request, views in zip(requests, again))
    _, moved = models[1]                                         # a root that moves: computed again, for it
    world = moved.armature_world.copy()
    world[:3, 3] += (0.5, -0.2, 0.1)
    moved.update_root(world, moved.parent_matrix)
    assert moved.views_at(requests[1].state) is None
    _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)     # (that one alone: one to compute)
    requests[3].state.location = requests[3].state.location + 0.01   # the root's location is the pose too
    assert requests[3].model.views_at(requests[3].state) is None
    _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)
    assert len(stacked) == 4
    requests = _requests(models, rng)                            # new poses: stacked again, the moved root in it
    _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)
    assert len(stacked) == 5


def test_rigify_chain_stacked_as_alone(empty_scene, rigify, monkeypatch):
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
    assert bpy.ops.eye_servo.setup(root_bone="spine.001") == {"FINISHED"}
    chain, model = _model(armature)
    assert chain.rotation_modes[0] == "QUATERNION" and len(chain.bones) >= 5
    stacked = _counted(monkeypatch, kinematics.ChainStack, "views")
    requests = _requests([(chain, model)] * 6, np.random.default_rng(8), spread=0.4)
    _assert_each_as_alone(requests, stacked_jacobians(requests), atol=2e-6)
    assert [stack.count for stack in stacked] == [6]


def test_what_cannot_be_stacked_is_each_rigs_own(empty_scene, rigify, monkeypatch):
    """Fewer rigs than ``SMALLEST_STACK``, a rig of another structure, two eyes (both eyes' views) and a state
    that is not finite (its whole group alone: the law then refuses it) give exactly what each model gives
    alone; ``keep_stacked_views`` (right after the steps, before the evaluation) computes only the groups it can stack."""
    models = _test_rigs(empty_scene, MIXED_MODES, [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))] * 5)
    rng = np.random.default_rng(2)
    few = _requests(models[:kinematics.SMALLEST_STACK - 1], rng)
    for request, views in zip(few, stacked_jacobians(few)):
        _assert_exactly_alone(request, views)
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
    assert bpy.ops.eye_servo.setup(two_eyes=True, root_bone="spine.003") == {"FINISHED"}
    two_eyes = _model(armature)
    assert two_eyes[1].structure() is None
    requests = _requests(models[:4] + [two_eyes], rng)
    results = stacked_jacobians(requests)
    _assert_each_as_alone(requests[:4], results[:4], atol=2e-6)
    assert len(results[4]) == 2
    _assert_exactly_alone(requests[4], results[4])
    requests = _requests(models, rng)
    requests[2].state.euler[1, 0] = np.nan
    for request, views in zip(requests, stacked_jacobians(requests)):
        _assert_exactly_alone(request, views)
    computed = _counted(monkeypatch, kinematics.ChainModel, "jacobian")
    kept = _counted(monkeypatch, kinematics.ChainStack, "views")
    requests = _requests(models[:3] + [two_eyes], rng)          # no group to stack: nothing computed
    kinematics.keep_stacked_views(requests)
    assert not computed and not kept and all(r.model.views_at(r.state) is None for r in requests)
    requests = _requests(models[:4] + [two_eyes], rng)          # the four: stacked, kept; the two-eyed rig: nothing
    kinematics.keep_stacked_views(requests)
    assert not computed and len(kept) == 1
    assert all(r.model.views_at(r.state) is not None for r in requests[:4]) and requests[4].model.views_at(
        requests[4].state) is None
