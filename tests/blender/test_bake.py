"""Bake and live servo end to end on a scripted rig: the ball is centred, keys are written
where they should be and nowhere else, limits hold, undo and clear work."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view

from addon.rig.keys import channel_key_state, read_keys
from rigs import add_test_rig


def add_ball(scene, location, name="Ball"):
    mesh = bpy.data.meshes.new(name)
    import bmesh
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=0.1)
    bm.to_mesh(mesh)
    bm.free()
    ball = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(ball)
    ball.location = location
    return ball


def rig_with_ball(scene, ball_location=(0.35, -1.5, 1.9), kind="POINT"):
    armature, camera = add_test_rig(scene)
    ball = add_ball(scene, ball_location)
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="spine")
    armature.eye_servo.camera = camera
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind=kind)
    scene.frame_start, scene.frame_end = 1, 60
    scene.render.fps = 30
    return armature, camera, ball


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
