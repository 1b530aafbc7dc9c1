"""Gaze layered over motion capture (the next issue's locomotion as an external module): the CMU
clip plays, the character looks at a ball while it walks, the clip's keys stay byte-identical
and muting the gaze track gives the untouched clip back."""


import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view

from addon.rig.bake import Bake
from addon.rig.keys import channel_key_state
from addon.rig.layer import TRACK_NAME
from rigs import add_ball



def gaze_rig(armature, root_bone, ball_offset):
    """The clip at 30 fps (4 clip frames a scene frame: a brisk walk), a ball at ``ball_offset`` from
    the hips at frame 100, the eye on 'Head' from ``root_bone`` (the operators), a point target on it."""
    scene = bpy.context.scene
    scene.render.fps = 30
    scene.frame_set(100)
    hips = armature.matrix_world @ armature.pose.bones["Hips"].head
    ball = add_ball(scene, tuple(h + o for h, o in zip(hips, ball_offset)))
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup(eye_bone="Head", root_bone=root_bone) == {"FINISHED"}
    settings = armature.eye_servo
    settings.gain = 6.0
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind="POINT")
    return scene, armature, settings, ball


def test_gaze_over_mocap_converges_and_keeps_the_clip(bvh):
    scene, armature, settings, ball = gaze_rig(bvh, "LowerBack", (0.4, -4.0, 0.5))
    clip_keys = channel_key_state(armature)
    bake = Bake(scene, armature, 100, 220, bpy.context.evaluated_depsgraph_get, layer=True)
    while not bake.done:
        bake.advance()
    bake.finish()
    # the clip's own keys: byte-identical
    after = channel_key_state(armature)
    assert after.keys() == clip_keys.keys()
    for channel, rows in clip_keys.items():
        assert after[channel].tobytes() == rows.tobytes(), channel
    # the gaze converges while the body walks under it
    camera = settings.camera
    errors = []
    for frame in range(100, 221, 5):
        scene.frame_set(frame)
        v = world_to_camera_view(scene, camera, ball.matrix_world.translation)
        errors.append(np.hypot(v.x - 0.5, v.y - 0.5))
    assert errors[0] > 0.02
    assert max(errors[-8:]) < 5e-3, errors
    # muting the gaze track gives the untouched clip back
    track = armature.animation_data.nla_tracks[TRACK_NAME]
    scene.frame_set(200)
    with_gaze = np.array([np.array(b.matrix) for b in armature.pose.bones])
    track.mute = True
    scene.frame_set(199)
    scene.frame_set(200)
    muted = np.array([np.array(b.matrix) for b in armature.pose.bones])
    action = armature.animation_data.action
    expected = {fc.data_path + str(fc.array_index): fc.evaluate(200) for fc in keyed_fcurves(armature, action)}
    got = {fc.data_path + str(fc.array_index): armature.path_resolve(fc.data_path)[fc.array_index] for fc in keyed_fcurves(armature, action)}
    assert all(abs(expected[k] - got[k]) < 1e-6 for k in expected)
    head = [b.name for b in armature.pose.bones].index("Head")
    assert np.abs(muted[head] - with_gaze[head]).max() > 1e-3      # the gaze had turned the head


def keyed_fcurves(armature, action):
    from addon.rig.keys import fcurves_of
    return [fc for fc in fcurves_of(armature) if fc.data_path.startswith("pose.bones")]


def test_layer_bake_and_clear_from_the_operators(bvh):
    """What the panel does: Layer Over Motion on, Bake Gaze, then Clear Gaze Keys takes the layer away."""
    scene = bpy.context.scene
    armature = bvh
    scene.frame_set(100)
    hips = armature.matrix_world @ armature.pose.bones["Hips"].head
    ball = add_ball(scene, (hips.x - 0.5, hips.y - 4.0, hips.z + 0.4))
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup(eye_bone="Head", root_bone="Spine") == {"FINISHED"}
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind="POINT")
    armature.eye_servo.use_layer = True
    armature.eye_servo.gain = 6.0
    scene.render.fps = 30
    clip_keys = channel_key_state(armature)
    action = armature.animation_data.action
    assert bpy.ops.eye_servo.bake(frame_start=100, frame_end=160) == {"FINISHED"}
    track = armature.animation_data.nla_tracks.get(TRACK_NAME)
    assert track is not None and len(track.strips) == 1
    assert armature.animation_data.action == action
    assert all(channel_key_state(armature)[c].tobytes() == rows.tobytes() for c, rows in clip_keys.items())
    scene.frame_set(160)
    v = world_to_camera_view(scene, armature.eye_servo.camera, ball.matrix_world.translation)
    assert np.hypot(v.x - 0.5, v.y - 0.5) < 5e-3
    assert bpy.ops.eye_servo.clear(frame_start=100, frame_end=160) == {"FINISHED"}
    assert armature.animation_data.nla_tracks.get(TRACK_NAME) is None
    after = channel_key_state(armature)
    assert after.keys() == clip_keys.keys()
    assert all(after[c].tobytes() == rows.tobytes() for c, rows in clip_keys.items())


def test_gaze_from_the_hips_follows_the_walking_root(bvh):
    """The chain from 'Hips', whose location the clip animates: the servo must see the root walk
    (its own kinematics would keep the root where it was: the exact path is taken)."""
    scene, armature, settings, ball = gaze_rig(bvh, "Hips", (0.3, -4.0, 0.6))
    clip_keys = channel_key_state(armature)
    bake = Bake(scene, armature, 100, 180, bpy.context.evaluated_depsgraph_get, layer=True)
    assert not bake.use_model and "location of bone 'Hips' is animated" in bake.blocker
    while not bake.done:
        bake.advance()
    bake.finish()
    after = channel_key_state(armature)
    assert after.keys() == clip_keys.keys() and all(after[c].tobytes() == clip_keys[c].tobytes() for c in clip_keys)
    errors = []
    for frame in range(150, 181, 5):
        scene.frame_set(frame)
        v = world_to_camera_view(scene, settings.camera, ball.matrix_world.translation)
        errors.append(np.hypot(v.x - 0.5, v.y - 0.5))
    assert max(errors) < 5e-3, errors     # without the exact path: 0.055 (the root walked away from the model)
