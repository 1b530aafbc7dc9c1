"""The rig layer's J(q) and projection against Blender's own depsgraph evaluation."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Matrix, Vector

from addon.rig.chain import build_chain
from addon.rig.kinematics import camera_frame, chain_jacobian, ChainModel
from addon.rig.pose import ChainState
from addon.rig.session import evaluated_chain
from addon.rig.targets import intrinsics_of
from addon.servo import project
from rigs import add_test_rig, each_joint_moved


def twist_between(before, after, h, centre):
    """Camera twist (camera frame at ``centre``, core convention) from two world matrices h apart."""
    R0, o0 = camera_frame(before)
    R1, o1 = camera_frame(after)
    Rc, _ = camera_frame(centre)
    v = Rc.T @ (o1 - o0) / h
    axis, angle = Matrix((R0.T @ R1).tolist()).to_quaternion().to_axis_angle()   # log of the relative rotation
    return np.concatenate([v, np.array(axis) * angle / h])


def setup_chain(scene, modes, root="spine", translation=False):
    armature, camera = add_test_rig(scene, modes)
    settings = armature.eye_servo
    settings.camera, settings.root_bone, settings.eye_bone = camera, root, "eye"
    settings.use_root_translation = translation
    return armature, camera, build_chain(armature, settings)


@pytest.mark.parametrize("modes", [("XYZ", "QUATERNION", "ZXY", "AXIS_ANGLE"), ("QUATERNION", "YZX", "XYZ", "XYZ")])
@pytest.mark.parametrize("translation", [False, True])
@pytest.mark.parametrize("scale", [(1.0, 1.0, 1.0), (-1.0, 1.0, 1.0), (0.5, 0.5, -0.5)])
def test_jacobian_matches_blender_depsgraph(empty_scene, modes, translation, scale):
    # a mirrored armature (negative scale) turns its joints the other way round in the world
    scene = empty_scene
    armature, camera, chain = setup_chain(scene, modes, root="hips" if translation else "spine", translation=translation)
    armature.scale = scale
    rng = np.random.default_rng(1)
    state = ChainState.read(chain)
    state.q = rng.uniform(-0.4, 0.4, chain.size)
    state.write()
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    world, matrices, cam_world, locations, scales, _ = evaluated_chain(chain, depsgraph)
    J, _, _ = chain_jacobian(chain, state, world, matrices, cam_world, locations, scales)
    h = 1e-2           # Blender evaluates in float32: a larger step keeps rounding below 1e-5
    moved = each_joint_moved(state, h, lambda s: np.array(camera.evaluated_get(bpy.context.evaluated_depsgraph_get()).matrix_world))
    for i, worlds in enumerate(moved):
        numeric = twist_between(worlds[0], worlds[1], 2 * h, cam_world)
        column = J[:, i]
        error = np.max(np.abs(column - numeric)) / max(1.0, np.max(np.abs(numeric)))
        assert error <= 1e-4, (chain.dofs[i], column, numeric)
    state.write()


MIXED_MODES = ("XYZ", "QUATERNION", "ZXY", "AXIS_ANGLE")
#: every Euler order that is not a cyclic one of XYZ (their axes' closed form flips the sines' signs)
ODD_ORDERS = ("XZY", "ZYX", "YXZ", "QUATERNION")


def mixed_chain_model(scene, scale=(1.0, 1.0, 1.0), modes=MIXED_MODES):
    """A chain of mixed rotation modes and Euler orders with the root's translation, its state, its ChainModel."""
    armature, camera, chain = setup_chain(scene, modes, root="hips", translation=True)
    armature.scale = scale
    bpy.context.view_layer.update()
    state = ChainState.read(chain)
    world, matrices, cam_world, locations, scales, parent = evaluated_chain(chain, bpy.context.evaluated_depsgraph_get())
    return chain, state, ChainModel(chain, world, parent, matrices, cam_world, locations, scales)


def test_model_forward_kinematics_matches_blender(empty_scene):
    chain, state, model = mixed_chain_model(empty_scene)
    rng = np.random.default_rng(2)
    for _ in range(5):
        state.q = rng.uniform(-0.5, 0.5, chain.size)
        state.write()
        bpy.context.view_layer.update()
        world, matrices, cam_world, *_ = evaluated_chain(chain, bpy.context.evaluated_depsgraph_get())
        ours = model.pose_matrices(state)
        for blender, mine in zip(matrices, ours):
            np.testing.assert_allclose(mine, blender, atol=1e-5)   # float32 evaluation
        np.testing.assert_allclose(model.camera_world(ours), cam_world, atol=1e-5)   # float32 evaluation


@pytest.mark.parametrize("modes", [MIXED_MODES, ODD_ORDERS])
@pytest.mark.parametrize("scale", [(1.0, 1.0, 1.0), (-1.0, 1.0, 1.0)])
def test_model_jacobian_matches_the_depsgraph_one(empty_scene, scale, modes):
    """The bake's own kinematics (stacked rotations) give the J, camera frame and origin that the
    pose matrices Blender evaluated give, for mixed rotation modes, every Euler order and the root's
    translation, on a plain and on a mirrored armature."""
    chain, state, model = mixed_chain_model(empty_scene, scale, modes)
    rng = np.random.default_rng(5)
    for _ in range(8):
        state.q = rng.uniform(-0.6, 0.6, chain.size)
        state.write()
        bpy.context.view_layer.update()
        world, matrices, cam_world, locations, scales, _ = evaluated_chain(chain, bpy.context.evaluated_depsgraph_get())
        J_blender, R_blender, o_blender = chain_jacobian(chain, state, world, matrices, cam_world, locations, scales)
        J, R_wc, origin, _ = model.jacobian(state)
        np.testing.assert_allclose(J, J_blender, atol=2e-5)       # Blender's matrices are float32
        np.testing.assert_allclose(R_wc, R_blender, atol=2e-5)
        np.testing.assert_allclose(origin, o_blender, atol=2e-5)


def test_projection_of_targets_matches_world_to_camera_view(empty_scene):
    scene = empty_scene
    armature, camera, chain = setup_chain(scene, ("XYZ", "QUATERNION", "ZXY", "AXIS_ANGLE"))
    scene.render.resolution_x, scene.render.resolution_y = 640, 360
    bpy.context.view_layer.update()
    intrinsics = intrinsics_of(camera, scene)
    R_wc, origin = camera_frame(np.array(camera.matrix_world))
    rng = np.random.default_rng(3)
    for _ in range(50):
        local = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3), 1.0]) * rng.uniform(0.5, 4)
        world = R_wc @ local + origin
        ours = intrinsics.view_fraction_from_normalized(project(R_wc.T @ (world - origin)))
        expected = world_to_camera_view(scene, camera, Vector(world))
        assert abs(ours[0] - expected.x) < 1e-6 and abs(ours[1] - expected.y) < 1e-6


def test_channel_table_gives_what_channels_gives_frame_by_frame(empty_scene):
    """The bake converts the whole range at once: the same values as ``ChainState.channels``
    one frame after the other (quaternion hemispheres kept, axis-angle, another Euler order)."""
    from addon.rig.pose import channel_table
    armature, camera, chain = setup_chain(empty_scene, ("XYZ", "QUATERNION", "ZXY", "AXIS_ANGLE"), root="hips", translation=True)
    state = ChainState.read(chain)
    rng = np.random.default_rng(11)
    prior = state.channels()
    eulers, locations, expected = [], [], []
    previous = prior
    for _ in range(60):                               # big steps: quaternions cross hemispheres
        state.q = state.q + rng.normal(0.0, 0.8, chain.size)
        eulers.append(state.euler.copy())
        locations.append(state.location.copy())
        previous = state.channels(previous)
        expected.append(previous)
    paths, columns = channel_table(chain, np.array(eulers), np.array(locations), prior)
    assert paths == [path for path, _ in expected[0]]
    for column, k in zip(columns, range(len(paths))):
        rows = np.array([frame[k][1] for frame in expected])
        np.testing.assert_allclose(column, rows, atol=5e-6)      # mathutils works in float32


def test_small_axis_angle_rotations_keep_their_angle():
    # mathutils' to_axis_angle loses them (1e-3 rad gave 0.00098 with an axis of length 0.0005)
    from mathutils import Euler
    from addon.rig.pose import channel_values
    for angle in (1e-2, 1e-3, 1e-4, 1e-6):
        for axis in ((1.0, 0.0, 0.0), (0.0, 0.6, 0.8)):
            k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
            rotation = Matrix((np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k).tolist())   # Rodrigues
            value, *unit = channel_values(rotation, "AXIS_ANGLE")
            assert abs(value - angle) <= 1e-4 * angle, (angle, value)        # (the matrix is single precision)
            assert abs(np.linalg.norm(unit) - 1.0) < 1e-9
            if angle >= 1e-4:
                np.testing.assert_allclose(unit, axis, atol=2e-3)
    assert channel_values(Euler((0.0, 0.0, 0.0)).to_matrix(), "AXIS_ANGLE") == (0.0, 0.0, 1.0, 0.0)
    value, *unit = channel_values(Euler((0.0, 0.0, 3.5)).to_matrix(), "AXIS_ANGLE")   # the shorter way round
    assert abs(value - (2 * np.pi - 3.5)) < 1e-5 and np.allclose(unit, (0.0, 0.0, -1.0), atol=1e-6)


def test_a_state_is_written_after_bones_were_added_to_the_armature(empty_scene):
    # ChainState.write caches which pose slots it sets: made again when the pose's bone count changes
    armature, camera, chain = setup_chain(empty_scene, MIXED_MODES)
    state = ChainState.read(chain)
    state.q = np.full(chain.size, 0.1)
    state.write()
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    extra = armature.data.edit_bones.new("Extra")
    extra.head, extra.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 0.1)
    bpy.ops.object.mode_set(mode="OBJECT")
    state.q = np.full(chain.size, -0.2)
    state.write()
    np.testing.assert_allclose(ChainState.read(chain).q, state.q, atol=1e-6)
