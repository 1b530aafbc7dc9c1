"""Experiment 3 (section 5.1, Figure 6): looking closely at a distant ball by walking.

The 12-DoF humanoid, a sphere target with a desired apparent size it can only reach by
walking; the paper's two-phase strategy against the complete task from the start; the legs
stepped by the procedural walk, whose planted feet must not slide."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view

from sample_scenes import approach as A
from sample_scenes import scenarios as S


def leg_keys(armature):
    state = S.addon_module("rig.keys").channel_key_state(armature)
    return {c: rows.tobytes() for c, rows in state.items() if any(leg in c[0] for leg in ("thigh", "shin", "foot"))}


@pytest.fixture
def baked(empty_scene):
    setup = A.build_approach()
    direct = A.bake_approach(setup, "DIRECT")
    two = A.bake_approach(setup, "TWO_PHASE")
    stepped = leg_keys(setup.armature)                          # the operator's bake stepped the legs
    assert len(stepped) >= 12                                   # thigh, shin, foot quaternions, both sides
    walk = S.addon_module("rig.walk").step_feet(setup.scene, setup.armature, range(A.FRAMES[0], A.FRAMES[1] + 1))
    assert leg_keys(setup.armature) == stepped                  # planning again gives the same keys: its plan is the bake's
    return setup, two, direct, walk


def test_two_phase_walks_upright_and_sees_the_ball_as_big_as_asked(baked):
    setup, two, direct, walk = baked
    figures = A.figures_of(two, direct, walk)
    assert figures["error_frame1"] > 0.1
    assert figures["error_end"] < 1e-4
    assert 0 < figures["converged_frame"] < A.FRAMES[1]
    assert figures["walked_m"] > 3.0                          # it had to walk: 4.5 m away, 1 m wanted
    assert figures["lean_two_phase_deg"] < 10.0               # upright (only the look down at the ball)
    assert figures["lean_direct_deg"] > 15.0                  # the complete task at once leans over (22 deg measured)
    # Blender's own projection at the last frame: centred, and the size as asked
    scene, ball, camera = setup.scene, setup.ball, setup.camera
    scene.frame_set(A.FRAMES[1])
    centre = world_to_camera_view(scene, camera, ball.matrix_world.translation)
    assert np.hypot(centre.x - 0.5, centre.y - 0.5) < 1e-3
    eye = camera.matrix_world.translation
    distance = (ball.matrix_world.translation - eye).length
    from addon.servo.approach import viewing_distance
    intrinsics = S.addon_module("rig.targets").intrinsics_of(camera, scene)
    wanted = viewing_distance(A.BALL_RADIUS, intrinsics.normalized_length_from_width_fraction(A.BALL_SIZE))
    assert abs(distance - wanted) < 0.01


def test_root_speed_stays_within_the_walk_speed(baked):
    setup, two, _, _ = baked
    arm = setup.armature
    positions = []
    for frame in range(A.FRAMES[0], A.FRAMES[1] + 1):
        setup.scene.frame_set(frame)
        positions.append(np.array(arm.pose.bones["root"].location))
    speeds = np.linalg.norm(np.diff(np.array(positions), axis=0), axis=1) * setup.scene.render.fps
    assert speeds.max() <= A.WALK_SPEED * (1 + 1e-4)
    assert np.abs(np.array(positions)[:, 2]).max() < 1e-6     # on the ground: Z is pinned by Limit Location


def test_the_feet_step_without_sliding(baked):
    setup, two, _, walk = baked
    assert walk is not None and walk.unreached == 0
    assert walk.steps >= 10
    assert A.planted_slip(two, walk.plan) < 1e-3                # m: planted feet stay put
    assert max(np.abs(two["left"] - walk.plan.left).max(), np.abs(two["right"] - walk.plan.right).max()) < 1e-3
    # at every frame one foot at least is on the ground; they alternate
    both_up = ~walk.plan.left_planted & ~walk.plan.right_planted
    assert not both_up.any()
    feet = [foot for foot, _, _ in walk.plan.steps]
    assert all(a != b for a, b in zip(feet, feet[1:]))
    # the feet stay level: each foot bone's world rotation is its rest rotation at every frame
    arm = setup.armature
    for frame in (1, 40, 80, 120):
        setup.scene.frame_set(frame)
        for side in "LR":
            posed = (arm.matrix_world @ arm.pose.bones[f"foot.{side}"].matrix).to_3x3()
            rest = (arm.matrix_world @ arm.data.bones[f"foot.{side}"].matrix_local).to_3x3()
            assert np.abs(np.array(posed) - np.array(rest)).max() < 1e-4


def test_clear_removes_the_walk_too(baked):
    setup, _, _, _ = baked
    arm = setup.armature
    assert S.addon_module("rig.keys").find_fcurve(arm, 'pose.bones["thigh.L"].rotation_quaternion', 0) is not None
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.eye_servo.clear(frame_start=A.FRAMES[0], frame_end=A.FRAMES[1]) == {"FINISHED"}
    for bone in ("thigh.L", "shin.R", "foot.L", "root"):
        path = f'pose.bones["{bone}"].' + ("location" if bone == "root" else "rotation_quaternion")
        fcurve = S.addon_module("rig.keys").find_fcurve(arm, path, 0)
        assert fcurve is None or len(fcurve.keyframe_points) == 0


def test_a_leg_set_wrong_is_refused_before_anything_changes(empty_scene):
    setup = A.build_approach()
    arm = setup.armature
    arm.eye_servo.shin_left = "forearm.L"                       # not a child of thigh.L
    bpy.context.view_layer.objects.active = arm
    with pytest.raises(RuntimeError, match="child of"):
        bpy.ops.eye_servo.bake(frame_start=1, frame_end=10)
    assert arm.animation_data is None or arm.animation_data.action is None or \
        not len(S.addon_module("rig.keys").fcurves_of(arm))


def test_legs_with_keys_of_their_own_are_not_overwritten(empty_scene):
    setup = A.build_approach()
    arm = setup.armature
    thigh = arm.pose.bones["thigh.L"]
    thigh.rotation_quaternion = (0.98, 0.2, 0.0, 0.0)
    thigh.keyframe_insert("rotation_quaternion", frame=50)        # an animator's key (type KEYFRAME)
    before = S.addon_module("rig.keys").channel_key_state(arm)
    bpy.context.view_layer.objects.active = arm
    with pytest.raises(RuntimeError, match="would replace the leg keys of 'thigh.L' at frame 50"):
        bpy.ops.eye_servo.bake(frame_start=A.FRAMES[0], frame_end=A.FRAMES[1])
    after = S.addon_module("rig.keys").channel_key_state(arm)
    assert before.keys() == after.keys() and all(before[c].tobytes() == after[c].tobytes() for c in before)


def test_find_legs_says_so_when_there_are_none(empty_scene):
    from rigs import rig_with_ball
    armature, camera, ball = rig_with_ball(empty_scene)
    bpy.context.view_layer.objects.active = armature
    with pytest.raises(RuntimeError, match="no two-bone legs with the usual names"):
        bpy.ops.eye_servo.legs_find()
    assert not armature.eye_servo.thigh_left


def test_straight_legs_are_refused_before_anything_changes(empty_scene):
    setup = A.build_approach()
    arm = setup.armature
    with bpy.context.temp_override(active_object=arm, object=arm, selected_objects=[arm]):
        bpy.ops.object.mode_set(mode="EDIT")
        for side, x in (("L", 0.1), ("R", -0.1)):                  # knees straightened: hip, knee, ankle in a line
            arm.data.edit_bones[f"thigh.{side}"].tail = (x, 0.0, 0.5)
            arm.data.edit_bones[f"shin.{side}"].tail = (x, 0.0, 0.08)
        bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.view_layer.objects.active = arm
    with pytest.raises(RuntimeError, match="the legs are straight at rest"):
        bpy.ops.eye_servo.bake(frame_start=A.FRAMES[0], frame_end=A.FRAMES[1])
    assert arm.animation_data is None or not len(S.addon_module("rig.keys").fcurves_of(arm) or ())
