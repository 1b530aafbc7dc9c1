"""The bake's one-point loop (rig/point_servo.py) against the general path (RigSession.step):
the same keys for every avoidance method, feed-forward, weights, limits reached and root
translation; the same error for a target that goes behind the eye; the loop only where it applies."""

import bpy
import numpy as np
import pytest

from addon.rig import point_servo
from addon.rig.bake import Bake
from addon.rig.errors import RigError
from addon.rig.keys import channel_key_state
from rigs import add_ball, rig_with_ball

FRAMES = (1, 60)


def _key(obj, path, frame, value):
    setattr(obj, path, value)
    obj.keyframe_insert(path, frame=frame)


def _scene(case):
    """A fresh scene of the test rig tracking a keyed ball, set up for ``case``."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    armature, camera, ball = rig_with_ball(scene)
    settings = armature.eye_servo
    start, end = (0.35, -1.5, 1.9), (-0.3, -1.4, 1.5)
    settings.limit_method, settings.feedforward = "REDUNDANCY", True
    if case == "gradient":
        settings.limit_method, settings.feedforward = "GRADIENT", False
    elif case == "no avoidance, weights":
        settings.limit_method = "NONE"
        settings.body_weight, settings.eye_weight = 0.2, 5.0
        settings.targets[0].weight = 2.0
    elif case == "limits reached":
        start, end = (1.6, -0.6, 2.4), (-1.7, -0.5, 0.6)      # far to the sides: the joints reach their limits
    elif case == "root translation":
        settings.use_root_translation = True
    elif case == "mirrored armature":
        armature.scale = (-1.0, 1.0, 1.0)                    # a left-handed copy of the character
        start, end = (-0.75, -1.5, 1.9), (0.1, -1.4, 1.5)
    _key(ball, "location", FRAMES[0], start)
    _key(ball, "location", FRAMES[1], end)
    scene.frame_set(FRAMES[0])
    return scene, armature


def _bake(case, point_loop):
    scene, armature = _scene(case)
    bake = Bake(scene, armature, *FRAMES, bpy.context.evaluated_depsgraph_get, point_loop=point_loop)
    while not bake.done:
        bake.advance()
    bake.finish()
    return bake, channel_key_state(armature)


CASES = ["redundancy, feed-forward", "gradient", "no avoidance, weights", "limits reached", "root translation",
         "mirrored armature"]


@pytest.mark.parametrize("case", CASES)
def test_the_point_loop_keys_what_the_general_path_keys(case, monkeypatch):
    general, expected = _bake(case, point_loop=False)
    assert general.point_servo is None
    fallbacks = []
    original = point_servo.servo_step
    monkeypatch.setattr(point_servo, "servo_step", lambda *args: fallbacks.append(1) or original(*args))
    loop, keys = _bake(case, point_loop=True)
    assert loop.point_servo is not None and loop.trajectory is not None
    # the joint coordinates of every frame: both paths compute in mathutils' single precision, in
    # another order (measured: within 1e-8)
    np.testing.assert_allclose(np.array(loop.eulers, dtype=float), np.array(general.eulers, dtype=float), atol=1e-6)
    np.testing.assert_allclose(np.array(loop.locations, dtype=float), np.array(general.locations, dtype=float), atol=1e-6)
    np.testing.assert_allclose(np.array(loop.errors, dtype=float), np.array(general.errors, dtype=float), atol=1e-6)
    assert set(keys) == set(expected)
    for channel, state in keys.items():
        reference = expected[channel]
        assert state.shape == reference.shape == (FRAMES[1] - FRAMES[0] + 1, reference.shape[1]), channel
        # key values: the single-precision conversion to the bones' own modes can magnify the above
        # (an axis-angle axis near a small angle: 4e-9 in the Euler angles gave 1.5e-5)
        np.testing.assert_allclose(state[:, 1], reference[:, 1], atol=1e-4, err_msg=str(channel))
        assert np.array_equal(state[:, 0], reference[:, 0])                                         # frames
        assert np.array_equal(state[:, 6:], reference[:, 6:]), channel     # interpolation, type, selection...
    errors = keys[('["eye_servo_error"]', 0)][:, 1]
    assert errors[0] > 0.05 and errors[10] < 0.8 * errors[0], errors       # it servoed
    if case == "limits reached":
        assert len(fallbacks) > 5          # frames the plain step left to servo_step (a joint braked or held)
    elif case == "redundancy, feed-forward":
        assert not fallbacks
    if case == "root translation":
        assert any("location" in path for path, _ in keys)


def _behind_the_eye(point_loop):
    scene, armature = _scene("redundancy, feed-forward")
    ball = bpy.data.objects["Ball"]
    ball.animation_data_clear()
    _key(ball, "location", 1, (0.35, -1.5, 1.9))
    _key(ball, "location", 30, (0.3, 1.5, 1.6))          # passes through the head to behind it
    scene.frame_set(1)
    bake = Bake(scene, armature, 1, 30, bpy.context.evaluated_depsgraph_get, point_loop=point_loop)
    assert (bake.point_servo is not None) == point_loop
    with pytest.raises(RigError) as caught:
        while not bake.done:
            bake.advance()
    frame = bake.position
    bake.cancel()
    return str(caught.value), frame


def test_a_target_behind_the_eye_stops_both_paths_with_the_same_words():
    general = _behind_the_eye(False)
    loop = _behind_the_eye(True)
    assert loop == general
    assert "behind the eye" in loop[0] and "'Ball'" in loop[0], loop


def test_the_loop_takes_only_one_point_target(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene, kind="SPHERE")
    _key(ball, "location", 1, (0.35, -1.5, 1.9))
    _key(ball, "location", 60, (-0.3, -1.4, 1.5))
    scene.frame_set(1)

    def loop():
        bake = Bake(scene, armature, *FRAMES, bpy.context.evaluated_depsgraph_get)
        bake.cancel()
        return bake.trajectory is not None, bake.point_servo is not None

    assert loop() == (True, False)                    # a sphere: the general path
    armature.eye_servo.targets[0].kind = "POINT"
    assert loop() == (True, True)
    other = add_ball(scene, (-0.2, -1.5, 1.6), name="Other")
    for obj in scene.objects:
        obj.select_set(obj == other)
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    bpy.ops.eye_servo.target_add(kind="POINT")
    assert len(armature.eye_servo.targets) == 2
    assert loop() == (True, False)                    # two points: the general path
    armature.eye_servo.targets[1].enabled = False
    assert loop() == (True, True)
    ball.constraints.new("LIMIT_LOCATION")            # its motion needs the depsgraph: no trajectory, no loop
    assert loop() == (False, False)


def test_a_target_deleted_during_the_bake_stops_both_paths_with_the_same_words():
    messages = []
    for point_loop in (False, True):
        scene, armature = _scene("redundancy, feed-forward")
        bake = Bake(scene, armature, *FRAMES, bpy.context.evaluated_depsgraph_get, point_loop=point_loop)
        assert (bake.point_servo is not None) == point_loop
        with pytest.raises(RigError) as caught:
            while not bake.done:
                if bake.position == 10:
                    bpy.data.objects.remove(bpy.data.objects["Ball"])
                bake.advance()
        messages.append((str(caught.value), bake.position))
        bake.cancel()
    assert messages[0] == messages[1] == ("target 1's object was deleted", 10), messages
