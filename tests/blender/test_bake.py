"""Bake and live servo end to end on a scripted rig: the ball is centred, keys are written
where they should be and nowhere else, limits hold, undo and clear work."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view

from addon.rig.keys import channel_key_state, read_keys
from rigs import rig_with_ball


def view_fraction(scene, camera, obj):
    bpy.context.view_layer.update()
    v = world_to_camera_view(scene, camera, obj.matrix_world.translation)
    return np.array([v.x, v.y])


def test_bake_centres_a_static_ball_within_60_frames(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    start = view_fraction(scene, camera, ball)
    assert np.linalg.norm(start - 0.5) > 0.05          # not centred to begin with
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    scene.frame_set(60)
    end = view_fraction(scene, camera, ball)
    assert np.max(np.abs(end - 0.5)) < 1e-3, end
    frames, values = read_keys(armature, 'pose.bones["neck"].rotation_quaternion', 0)
    assert list(frames) == list(range(1, 61))
    errors = read_keys(armature, '["eye_servo_error"]', 0)[1]
    assert errors[0] > 0.05 and errors[-1] < 1e-3


def user_keys(armature):
    """Keys an animator made by hand: on a chain bone outside the bake range, on a bone
    outside the chain inside the range, and on the armature object itself."""
    neck, hips = armature.pose.bones["neck"], armature.pose.bones["hips"]
    neck.rotation_quaternion = (1, 0.1, 0, 0)
    neck.keyframe_insert("rotation_quaternion", frame=100)
    for frame, z in ((1, 0.0), (30, 0.2), (60, 0.0)):
        hips.location = (0, 0, z)
        hips.keyframe_insert("location", frame=frame)
    armature.keyframe_insert("location", frame=10)
    neck.rotation_quaternion = (1, 0, 0, 0)


CHAIN = ("spine", "neck", "head", "eye")


def in_chain(channel):
    return any(channel[0].startswith(f'pose.bones["{name}"]') for name in CHAIN)


def outside_range(rows, start, end):
    frames = rows[:, 0]
    return rows[(frames < start - 0.5) | (frames > end + 0.5)]


def test_bake_and_clear_leave_every_other_key_exactly_as_it_was(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    user_keys(armature)
    before = channel_key_state(armature)
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    after = channel_key_state(armature)
    for channel, rows in before.items():
        if in_chain(channel):      # a chain channel: only its keys outside the range are kept as they were
            assert outside_range(after[channel], 1, 60).tobytes() == outside_range(rows, 1, 60).tobytes(), channel
        else:                      # any other channel (another bone, the object): untouched
            assert after[channel].tobytes() == rows.tobytes(), channel
    frames, _ = read_keys(armature, 'pose.bones["neck"].rotation_quaternion', 0)
    assert len(frames) == 61 and frames[-1] == 100.0
    # clear removes exactly what the bake wrote
    assert bpy.ops.eye_servo.clear(frame_start=1, frame_end=60) == {"FINISHED"}
    cleared = channel_key_state(armature)
    for channel, rows in before.items():
        assert cleared[channel].tobytes() == rows.tobytes(), channel
    assert all(channel in before for channel in cleared)


def test_bake_is_undone_by_one_undo(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    user_keys(armature)
    bpy.ops.ed.undo_push(message="before bake")
    before = channel_key_state(armature)
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    assert "UNDO" in bpy.types.EYE_SERVO_OT_bake.bl_options
    bpy.ops.ed.undo_push(message="Bake Gaze")   # what the window manager does after an UNDO operator
    assert len(channel_key_state(bpy.data.objects["Rig"])) > len(before)
    bpy.ops.ed.undo()
    restored = channel_key_state(bpy.data.objects["Rig"])
    assert restored.keys() == before.keys()
    for channel in before:
        assert restored[channel].tobytes() == before[channel].tobytes(), channel


def keyed_q(armature, chain, frames):
    from addon.rig.pose import ChainState
    qs = []
    for frame in frames:
        bpy.context.scene.frame_set(int(frame))
        qs.append(ChainState.read(chain).q)
    return np.array(qs)


@pytest.mark.parametrize("method", ["NONE", "GRADIENT", "REDUNDANCY"])
def test_raw_keyed_values_never_leave_the_limits(empty_scene, method):
    from addon.rig.chain import build_chain
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene, ball_location=(1.5, -1.0, 2.4))   # far up and to the side
    armature.eye_servo.limit_method = method
    for name in CHAIN:                                   # narrow limits, so the chain runs into them
        for c in armature.pose.bones[name].constraints:
            for axis in "xyz":
                setattr(c, f"min_{axis}", -0.15)
                setattr(c, f"max_{axis}", 0.15)
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    chain = build_chain(armature, armature.eye_servo)
    # read the raw channel values the keys hold (constraints muted, so nothing clamps them)
    for name in chain.bones:
        for c in armature.pose.bones[name].constraints:
            c.mute = True
    q = keyed_q(armature, chain, range(1, 61))
    assert np.all(q >= chain.lower - 1e-6) and np.all(q <= chain.upper + 1e-6)
    assert np.any(np.isclose(q, chain.upper, atol=0.05) | np.isclose(q, chain.lower, atol=0.05)), "the test should reach a limit"


def moving_ball(scene, ball):
    ball.location = (0.1, -1.5, 1.7)
    ball.keyframe_insert("location", frame=1)
    ball.keyframe_insert("location", frame=20)
    ball.location = (0.9, -1.5, 1.9)
    ball.keyframe_insert("location", frame=60)
    for fcurve in ball.animation_data.action.fcurves if hasattr(ball.animation_data.action, "fcurves") else []:
        for point in fcurve.keyframe_points:
            point.interpolation = "LINEAR"


def steady_lag(scene, armature, camera, ball, feedforward):
    from addon.rig.keys import fcurves_of
    armature.eye_servo.feedforward = feedforward
    for fcurve in fcurves_of(ball):
        for point in fcurve.keyframe_points:
            point.interpolation = "LINEAR"
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    lags = []
    for frame in range(45, 60):
        scene.frame_set(frame)
        lags.append(np.linalg.norm(view_fraction(scene, camera, ball) - 0.5))
    return float(np.mean(lags))


def test_a_moving_ball_is_tracked_and_feedforward_removes_the_lag(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    moving_ball(scene, ball)
    plain = steady_lag(scene, armature, camera, ball, False)
    compensated = steady_lag(scene, armature, camera, ball, True)
    assert plain < 0.2                           # tracked, with the lag v / gain of a first-order loop
    assert compensated < 0.2 * plain, (plain, compensated)
