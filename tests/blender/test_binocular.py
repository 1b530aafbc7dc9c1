"""Two eyes (issue 13): Set Up Eye's Two Eyes puts a camera on each eye bone and the chain becomes a
tree (the trunk to the head, then each eye; Rigify's ``face`` between the head and the eyes carries
them undriven). Checked against Blender: each eye camera's J against the depsgraph, the own
kinematics against the depsgraph with the carrier bone posed; then as a user bakes it: near targets
converge the eyes, far ones leave them parallel, a gaze shift is human, a target behind turns the
body without crossing the eyes; the keys are the chain's only."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from addon.rig.chain import build_chain
from addon.rig.keys import fcurves_of
from addon.rig.kinematics import ChainModel, camera_frame, chain_jacobian
from addon.rig.pose import ChainState
from addon.rig.session import evaluated_cameras, evaluated_chain
from rigs import each_joint_moved
from sample_scenes.gaze_shift import TWO_EYED, measure, measure_behind, measure_vergence


def _rigify_two_eyes():
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
    assert bpy.ops.eye_servo.setup(two_eyes=True, root_bone="spine.003") == {"FINISHED"}
    return armature


def _twist(before, after, h, centre):
    """The camera twist (camera frame at ``centre``) from two world matrices h apart."""
    R0, o0 = camera_frame(before)
    R1, o1 = camera_frame(after)
    Rc, _ = camera_frame(centre)
    axis, angle = Matrix((R0.T @ R1).tolist()).to_quaternion().to_axis_angle()
    return np.concatenate([Rc.T @ (o1 - o0) / h, np.array(axis) * angle / h])


def test_two_eyes_make_a_tree_with_a_camera_on_each_eye(empty_scene, rigify):
    armature = _rigify_two_eyes()
    settings = armature.eye_servo
    chain = build_chain(armature, settings)
    assert chain.bones == ["spine.003", "spine.004", "spine.005", "spine.006", "eye.L", "eye.R"]
    assert chain.parents == [-1, 0, 1, 2, 3, 3] and chain.eyes == [4, 5]
    assert "face" not in chain.bones                    # between the head and the eyes: carried, not driven
    assert settings.eye_bone == "spine.006"
    for camera, eye in zip((settings.camera, settings.right_camera), ("eye.L", "eye.R")):
        assert camera.parent_bone == eye
        head = armature.matrix_world @ armature.pose.bones[eye].head
        assert (camera.matrix_world.translation - head).length < 1e-5          # at the eye's centre
    # the eye's own joints move its camera only; the trunk's move both
    left, right = chain.moves_eye(0), chain.moves_eye(1)
    eye_l = np.array([d.bone == 4 for d in chain.dofs])
    eye_r = np.array([d.bone == 5 for d in chain.dofs])
    assert np.array_equal(left, ~eye_r) and np.array_equal(right, ~eye_l)
    assert "eye.L" in settings.found and "eye.R" in settings.found


def test_each_eye_cameras_jacobian_matches_blender(empty_scene, rigify):
    armature = _rigify_two_eyes()
    face = armature.pose.bones["face"]
    face.rotation_quaternion = Matrix.Rotation(0.2, 3, "X").to_quaternion()     # a carrier bone posed
    chain = build_chain(armature, armature.eye_servo)
    rng = np.random.default_rng(3)
    state = ChainState.read(chain)
    state.q = rng.uniform(-0.3, 0.3, chain.size)
    state.write()
    bpy.context.view_layer.update()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    world, matrices, _, locations, scales, parent = evaluated_chain(chain, depsgraph)
    cameras = evaluated_cameras(chain, depsgraph)
    model = ChainModel(chain, world, parent, matrices, cameras, locations, scales)
    h = 1e-2
    for eye, centre in enumerate(cameras):
        J, R_wc, origin = chain_jacobian(chain, state, world, matrices, centre, locations, scales, eye)
        J_model, R_model, origin_model, _ = model.jacobian(state, eye)
        np.testing.assert_allclose(R_model, R_wc, atol=1e-5)           # the own kinematics see it as Blender does
        np.testing.assert_allclose(origin_model, origin, atol=1e-5)
        np.testing.assert_allclose(J_model, J, atol=1e-4)
        moved = each_joint_moved(state, h, lambda s: evaluated_cameras(chain, bpy.context.evaluated_depsgraph_get())[eye])
        for i, worlds in enumerate(moved):
            np.testing.assert_allclose(J[:, i], _twist(worlds[0], worlds[1], 2 * h, centre), atol=2e-3,
                                       err_msg=f"eye {eye}, joint {chain.labels()[i]}")
        state.write()
    other_eye = np.array([d.bone == 5 for d in chain.dofs])
    assert np.abs(chain_jacobian(chain, state, world, matrices, cameras[0], locations, scales, 0)[0][:, other_eye]).max() == 0


@pytest.mark.parametrize("rig", TWO_EYED)
def test_near_targets_converge_the_eyes_and_far_ones_leave_them_parallel(rig, rigify):
    near = measure_vergence(rig, 0.3)
    assert max(near["miss_left"], near["miss_right"], near["worst_miss_last_half_s"]) < 0.01, near
    assert near["vergence_deg"] > 8.0, near                                   # they converge
    assert near["vergence_deg"] == pytest.approx(near["geometric_vergence_deg"], abs=0.1), near
    far = measure_vergence(rig, 20.0)
    assert far["worst_miss_last_half_s"] < 0.01, far
    assert far["vergence_deg"] < 1.0, far                                     # parallel within 1 degree


@pytest.mark.parametrize("rig", TWO_EYED)
def test_two_eyes_shift_the_gaze_as_a_person_does(rig, rigify):
    figures = measure(rig, "HUMAN")
    assert figures["settle_s"] < 0.3, figures
    assert figures["eye_leads"], figures
    assert figures["head_share_1s"] >= 0.6, figures
    assert figures["eye_in_head_1s_deg"] <= 15.0, figures                    # each eye (the worse one)
    assert figures["peak_eye_in_head_deg"] <= 55.0, figures
    assert 300.0 <= figures["peak_eye_speed_dps"] <= 600.0, figures
    assert figures["reversals"] == 0, figures
    assert figures["torsion_deg"] <= 2.0, figures


@pytest.mark.parametrize("rig", TWO_EYED)
@pytest.mark.parametrize("style", ["HUMAN", "PAPER"])
def test_a_target_behind_turns_the_body_without_crossing_the_eyes(rig, style, rigify):
    behind = measure_behind(rig, style)
    assert not behind["refused"], behind
    assert behind["largest_bone_turn_deg"] <= 20.0 + 1e-6, behind
    assert behind["largest_vergence_deg"] < 5.0, behind        # the ball 2 m away takes 2-3 degrees
    assert behind["final_off_ball_deg"] < 5.0, behind


def test_a_bake_keys_the_eyes_and_leaves_the_carrier_bone_alone(empty_scene, rigify):
    armature = _rigify_two_eyes()
    face = armature.pose.bones["face"]
    face.keyframe_insert("rotation_quaternion", frame=1)
    before = {(f.data_path, f.array_index): [tuple(k.co) for k in f.keyframe_points] for f in fcurves_of(armature)}
    ball = bpy.data.objects.new("Ball", None)
    bpy.context.scene.collection.objects.link(ball)
    eye = armature.eye_servo.camera.matrix_world.translation
    ball.location = eye + Matrix.Rotation(math.radians(25), 3, "Z") @ (-armature.eye_servo.camera.matrix_world.col[2].xyz) * 1.5
    ball.select_set(True)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.target_add(kind="POINT")
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=30) == {"FINISHED"}
    after = {(f.data_path, f.array_index): [tuple(k.co) for k in f.keyframe_points] for f in fcurves_of(armature)}
    for key, points in before.items():
        assert after[key] == points, key                    # the face's keys: exactly as they were
    keyed = {path for path, _ in after}
    for bone in ("eye.L", "eye.R", "spine.006"):
        assert any(path.startswith(f'pose.bones["{bone}"]') for path in keyed), bone
    labels = [k for k in armature.keys() if k.startswith("eye_servo_error_")]
    assert any("left_" in k for k in labels) and any("right_" in k for k in labels), labels
    assert armature.eye_servo.error_norm < 1e-3                 # at the last baked frame, both eyes


def test_two_eyes_are_refused_plainly_when_they_cannot_be(empty_scene, rigify):
    from addon.sample.humanoid import build_humanoid
    armature = build_humanoid(bpy.context.scene, chain="9DOF")            # one eye bone: no pair
    bpy.context.view_layer.objects.active = armature
    with pytest.raises(RuntimeError, match="Two Eyes needs a left and a right eye bone"):
        bpy.ops.eye_servo.setup(eye_bone="head", root_bone="abdomen", two_eyes=True)
    assert armature.eye_servo.camera is None and not any(o.type == "CAMERA" for o in bpy.data.objects)
    armature = _rigify_two_eyes()
    settings = armature.eye_servo
    settings.right_camera.parent_bone = "eye.L"                             # both cameras on one eye
    with pytest.raises(Exception, match="both eye cameras"):
        build_chain(armature, settings)
    settings.right_camera.parent_bone = "spine.004"                         # not below the head
    with pytest.raises(Exception, match="not below the head"):
        build_chain(armature, settings)


def test_live_playback_servoes_both_eyes(empty_scene, rigify):
    armature = _rigify_two_eyes()
    settings = armature.eye_servo
    camera = settings.camera
    ball = bpy.data.objects.new("Ball", None)
    bpy.context.scene.collection.objects.link(ball)
    ball.location = camera.matrix_world.translation + Matrix.Rotation(math.radians(-20), 3, "Z") @ (-camera.matrix_world.col[2].xyz) * 0.6
    ball.select_set(True)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.target_add(kind="POINT")
    settings.live = True
    scene = bpy.context.scene
    scene.frame_set(1)
    norms = []
    for frame in range(2, 40):
        scene.frame_set(frame)
        norms.append(settings.error_norm)
    assert settings.status == "", settings.status
    assert norms[0] > 0.05 and norms[-1] < 1e-3, norms
    views = [bpy_extras_view(scene, c, ball) for c in (settings.camera, settings.right_camera)]
    for view in views:
        assert abs(view[0] - 0.5) < 0.01 and abs(view[1] - 0.5) < 0.01, views     # each eye has the ball centred


def bpy_extras_view(scene, camera, obj):
    from bpy_extras.object_utils import world_to_camera_view
    view = world_to_camera_view(scene, camera, obj.matrix_world.translation)
    return view.x, view.y


def test_live_two_eyes_are_served_before_the_evaluation_and_a_right_eye_keyed_is_caught(empty_scene, rigify,
                                                                                       monkeypatch):
    """Both eyes' cameras are checked after the evaluation: a key on the right eye bone alone (which only
    the right camera shows) makes the step unconfirmed, and the rig is served after the evaluation."""
    from mathutils import Quaternion
    from test_live import _count_holds, _registered
    live = _registered("rig.live")
    armature = _rigify_two_eyes()
    settings = armature.eye_servo
    camera = settings.camera
    scene = bpy.context.scene
    ball = bpy.data.objects.new("Ball", None)
    scene.collection.objects.link(ball)
    forward = -camera.matrix_world.col[2].xyz
    for frame, angle in ((1, -20), (40, 10)):
        ball.location = camera.matrix_world.translation + Matrix.Rotation(math.radians(angle), 3, "Z") @ forward * 0.6
        ball.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, 60
    scene.frame_set(1)
    ball.select_set(True)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.target_add(kind="POINT")
    settings.live = True
    confirmed = _count_holds(monkeypatch)
    live.reset()
    for frame in range(1, 16):
        scene.frame_set(frame)
    assert confirmed == list(range(3, 16)), settings.status
    eye = armature.pose.bones[settings.right_camera.parent_bone]
    assert eye.rotation_mode == "QUATERNION"                # (the key, not a change of mode, moves it)
    eye.rotation_quaternion = Quaternion(eye.rotation_quaternion) @ Quaternion((1.0, 0.0, 0.0), 0.01)
    eye.keyframe_insert("rotation_quaternion", frame=16)
    scene.frame_set(16)
    assert confirmed == list(range(3, 16))                    # frame 16 not confirmed
    assert armature.as_pointer() in live._unpredictable
