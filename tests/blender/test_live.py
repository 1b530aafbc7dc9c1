"""The frame-change handler: playback servoes, jumps re-read without integrating, errors go
to the rig's status and never raise; registering twice leaves nothing behind."""

import bpy
import numpy as np
import pytest

from addon.rig.keys import read_keys
from rigs import rig_with_ball
from test_bake import view_fraction


def pose_of(armature):
    return np.array([v for b in armature.pose.bones for v in (*b.rotation_quaternion, *b.rotation_euler, *b.rotation_axis_angle)])


def test_playback_servoes_and_jumps_only_reread(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.live = True
    scene.frame_set(1)
    rest = pose_of(armature)
    start_error = np.linalg.norm(view_fraction(scene, camera, ball) - 0.5)
    for frame in range(2, 61):              # 59 steps of (1 - gain dt) = 0.9: 0.2 % of the error left
        scene.frame_set(frame)
    assert not np.allclose(pose_of(armature), rest)
    assert np.linalg.norm(view_fraction(scene, camera, ball) - 0.5) < 0.01 * start_error
    assert armature.eye_servo.status == ""
    assert armature.eye_servo.error_norm < 1e-2
    held = pose_of(armature)
    scene.frame_set(90)                       # a jump: read the pose there, do not integrate
    np.testing.assert_array_equal(pose_of(armature), held)
    scene.frame_set(10)                       # scrubbing back: the same
    np.testing.assert_array_equal(pose_of(armature), held)
    scene.frame_set(11)                       # playing on from there integrates again
    assert not np.array_equal(pose_of(armature), held) or armature.eye_servo.error_norm < 1e-9


def test_record_keys_each_played_frame(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    settings = armature.eye_servo
    settings.live = settings.record = True
    for frame in range(1, 21):
        scene.frame_set(frame)
    frames, _ = read_keys(armature, 'pose.bones["eye"].rotation_axis_angle', 0)
    assert list(frames) == list(range(2, 21))
    frames, errors = read_keys(armature, '["eye_servo_error"]', 0)
    assert list(frames) == list(range(2, 21)) and errors[-1] < errors[0]


def test_handler_errors_go_to_the_status_once_and_never_raise(empty_scene, capsys):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.live = True
    bpy.context.view_layer.update()
    ball.location = camera.matrix_world.translation     # on the eye itself: nothing to look at
    for frame in range(1, 6):
        scene.frame_set(frame)                # must not raise
    assert "on the eye" in armature.eye_servo.status
    printed = capsys.readouterr().out
    assert printed.count("on the eye") == 1
    ball.location = (0.3, -1.5, 1.9)
    scene.frame_set(6)
    assert armature.eye_servo.status == ""


def test_register_twice_leaves_nothing_behind(addon):
    frame_handlers = len(bpy.app.handlers.frame_change_post)
    load_handlers = len(bpy.app.handlers.load_post)
    for _ in range(2):
        addon.unregister()
        assert not hasattr(bpy.types.Object, "eye_servo")
        assert not hasattr(bpy.types, "EYE_SERVO_OT_bake") and not hasattr(bpy.types, "EYE_SERVO_PT_rig")
        assert len(bpy.app.handlers.frame_change_post) == frame_handlers - 1
        assert len(bpy.app.handlers.load_post) == load_handlers - 1
        addon.register()
        assert hasattr(bpy.types.Object, "eye_servo") and hasattr(bpy.ops.eye_servo, "bake")
        assert len(bpy.app.handlers.frame_change_post) == frame_handlers
        assert len(bpy.app.handlers.load_post) == load_handlers


def _played(case):
    """Euler-angle state and keyed error of a live, recording rig played over frames 1-40 with the
    ball keyed moving (one general step a frame)."""
    import importlib
    live = importlib.import_module("eye_servo.addon.rig.live")       # the registered add-on's handler
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    armature, camera, ball = rig_with_ball(scene)
    settings = armature.eye_servo
    settings.live = settings.record = True
    settings.feedforward = True
    for frame, location in ((1, (0.35, -1.5, 1.9)), (40, (-0.3, -1.4, 1.5))):
        ball.location = location
        ball.keyframe_insert("location", frame=frame)
    if case == "weights, gradient":
        settings.limit_method, settings.body_weight, settings.eye_weight = "GRADIENT", 0.2, 5.0
        settings.targets[0].weight = 2.0
    states, errors = [], []
    for frame in range(1, 41):
        if case == "jump" and frame == 20:
            scene.frame_set(30)              # a jump in the middle: re-read, then play on
        scene.frame_set(frame)
        states.append(live._rigs[armature.as_pointer()].state.euler.copy())
        errors.append(settings.error_norm)
    return np.array(states), np.array(errors), read_keys(armature, '["eye_servo_error"]', 0)


def test_live_play_servoes_a_moving_point_and_keys_each_frame():
    for case in ("default", "weights, gradient", "jump"):
        states, errors, keyed = _played(case)
        assert np.ptp(states, axis=0).max() > 0.05, case              # the chain moved
        assert errors[-1] < 0.5 * errors[1], (case, errors)            # it servoed
        assert 40.0 in keyed[0] and 2.0 in keyed[0], case              # recorded as it played
        played = dict(zip(keyed[0], keyed[1]))
        assert played[40.0] == pytest.approx(errors[-1], abs=1e-6), case


def test_a_bake_s_checks_do_not_servo_a_live_recording_rig(empty_scene):
    # the bake's last guard changes frame before it starts: the live handler must already keep off
    import importlib
    bake_module = importlib.import_module("eye_servo.addon.rig.bake")      # the registered add-on's
    from addon.rig.keys import channel_key_state
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    for frame, location in ((1, (0.35, -1.5, 1.9)), (40, (-0.3, -1.4, 1.5))):
        ball.location = location
        ball.keyframe_insert("location", frame=frame)
    scene.frame_set(1)
    armature.eye_servo.live = armature.eye_servo.record = True
    rest = pose_of(armature)
    bake = bake_module.Bake(scene, armature, 1, 3, bpy.context.evaluated_depsgraph_get)
    assert bake.trajectory is not None            # the guard did change frame (to 2 and 3: playing, then back)
    assert channel_key_state(armature) == {}      # nothing recorded meanwhile
    np.testing.assert_array_equal(pose_of(armature), rest)
    bake.cancel()


def test_a_bake_dropped_unfinished_gives_the_rig_back_to_the_live_handler(empty_scene):
    import gc
    import importlib
    bake_module = importlib.import_module("eye_servo.addon.rig.bake")
    live = importlib.import_module("eye_servo.addon.rig.live")
    armature, camera, ball = rig_with_ball(empty_scene)
    bake = bake_module.Bake(empty_scene, armature, 1, 10, bpy.context.evaluated_depsgraph_get)
    bake.advance()
    assert armature.as_pointer() in live.baking
    del bake                                       # a script's bake, neither finished nor cancelled
    gc.collect()
    assert armature.as_pointer() not in live.baking
    live.baking.add(12345)                         # a modal bake cut short by loading a file
    live.reset()                                   # (what the load_post handler calls)
    assert not live.baking


def test_a_target_edited_during_playback_is_servoed_from_the_next_frame(empty_scene):
    """Live reads the targets' settings once a session; an edit (a new desired position, as a drag in
    the panel) makes a new session, so it takes effect at once."""
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.gain = 8.0
    armature.eye_servo.live = True
    for frame in range(1, 40):
        scene.frame_set(frame)
    assert np.max(np.abs(view_fraction(scene, camera, ball) - 0.5)) < 1e-3
    armature.eye_servo.targets[0].desired = (0.6, 0.45)
    for frame in range(40, 80):
        scene.frame_set(frame)
    assert np.max(np.abs(view_fraction(scene, camera, ball) - (0.6, 0.45))) < 1e-3
