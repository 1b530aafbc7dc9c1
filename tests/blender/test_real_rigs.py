"""Rigs the servo did not build: Rigify's human metarig; the own-kinematics bake path against
the exact depsgraph path; a file saved and loaded while live."""

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view

from addon.rig.bake import Bake
from addon.rig.keys import channel_key_state
from rigs import add_ball, rig_with_ball


def test_rigify_metarig_centres_the_ball(empty_scene, rigify):
    scene = empty_scene
    bpy.ops.object.armature_human_metarig_add()
    metarig = bpy.context.active_object
    assert metarig.pose.bones["spine.006"].rotation_mode == "QUATERNION"
    head = metarig.matrix_world @ metarig.pose.bones["spine.006"].head
    ball = add_ball(scene, (head.x + 0.3, head.y - 1.5, head.z + 0.25))
    bpy.context.view_layer.objects.active = metarig
    assert bpy.ops.eye_servo.setup(eye_bone="spine.006", root_bone="spine.001") == {"FINISHED"}
    camera = metarig.eye_servo.camera
    bpy.context.view_layer.update()
    # the new camera looks where the character faces (-Y), image up = world up, from between the eyes
    world = np.array(camera.matrix_world)
    np.testing.assert_allclose(world[:3, 2], [0, 1, 0], atol=1e-5)
    np.testing.assert_allclose(world[:3, 1], [0, 0, 1], atol=1e-5)
    eyes = [np.array(metarig.matrix_world @ metarig.data.bones[n].head_local) for n in ("eye.L", "eye.R")]
    np.testing.assert_allclose(world[:3, 3], (eyes[0] + eyes[1]) / 2, atol=1e-5)
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind="SPHERE_CENTRE")
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    scene.frame_set(60)
    v = world_to_camera_view(scene, camera, ball.matrix_world.translation)
    assert abs(v.x - 0.5) < 1e-3 and abs(v.y - 0.5) < 1e-3, (v.x, v.y)


def baked_values(scene, armature, exact):
    bake = Bake(scene, armature, 1, 40, bpy.context.evaluated_depsgraph_get, exact=exact)
    while not bake.done:
        bake.advance()
    bake.finish()
    assert bake.use_model is (not exact)
    return channel_key_state(armature)


def test_own_kinematics_bake_equals_the_exact_depsgraph_bake(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    fast = baked_values(scene, armature, exact=False)
    exact = baked_values(scene, armature, exact=True)
    assert fast.keys() == exact.keys()
    for channel in fast:
        np.testing.assert_allclose(fast[channel][:, 1], exact[channel][:, 1], atol=1e-4, err_msg=str(channel))  # float32 depsgraph


def test_a_target_that_depends_on_the_chain_takes_the_exact_path(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    copy = ball.constraints.new("COPY_LOCATION")
    copy.target, copy.subtarget = armature, "hips"
    copy.use_offset = True
    bake = Bake(scene, armature, 1, 10, bpy.context.evaluated_depsgraph_get)
    assert not bake.use_model and "moves with the chain" in bake.blocker


def test_live_survives_saving_and_loading_the_file(empty_scene, tmp_path):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.live = True
    scene.frame_set(1)
    scene.frame_set(2)
    path = str(tmp_path / "live.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    armature = bpy.data.objects["Rig"]
    assert armature.eye_servo.live and armature.eye_servo.targets[0].object.name == "Ball"
    before = [tuple(b.rotation_quaternion) for b in armature.pose.bones]
    for frame in range(2, 12):
        scene.frame_set(frame)
    assert armature.eye_servo.status == ""
    assert [tuple(b.rotation_quaternion) for b in armature.pose.bones] != before


def test_rigify_metarig_walks_up_to_a_distant_ball_without_sliding_its_feet(empty_scene, rigify):
    """The walk on a rig it was not made for: the metarig's root 'spine' translates, its legs
    (thigh.L, shin.L, foot.L ...) are found by name and stepped; its knees are almost straight at
    rest, so the steps are shortened to what the legs can reach."""
    scene = empty_scene
    bpy.ops.object.armature_human_metarig_add()
    metarig = bpy.context.active_object
    head = metarig.matrix_world @ metarig.pose.bones["spine.006"].head
    ball = add_ball(scene, (head.x + 0.5, head.y - 4.5, head.z - 0.5))
    ball.scale = (1.2, 1.2, 1.2)
    bpy.context.view_layer.objects.active = metarig
    assert bpy.ops.eye_servo.setup(eye_bone="spine.006", root_bone="spine") == {"FINISHED"}
    settings = metarig.eye_servo
    settings.use_root_translation = True
    settings.walk_speed = 0.9
    assert bpy.ops.eye_servo.legs_find() == {"FINISHED"} and settings.thigh_left == "thigh.L"
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind="SPHERE")
    settings.targets[0].desired_radius = 0.12
    bake = Bake(scene, metarig, 1, 200, bpy.context.evaluated_depsgraph_get)
    while not bake.done:
        bake.advance()
    bake.finish()
    assert np.linalg.norm(bake.errors[-1]) < 1e-4 and bake.session.phase == "COMPLETE"
    walk = bake.walk
    assert walk.travel > 3.0 and walk.steps >= 10 and walk.unreached == 0
    assert walk.step_length < settings.step_length                 # shortened to the metarig's reach
    ankles = []
    for frame in range(1, 201):
        scene.frame_set(frame)
        ankles.append([np.array(metarig.matrix_world @ metarig.pose.bones[f"shin.{s}"].tail) for s in "LR"])
    ankles = np.array(ankles)
    for side, planted in enumerate((walk.plan.left_planted, walk.plan.right_planted)):
        still = planted[1:] & planted[:-1]
        moves = np.linalg.norm(np.diff(ankles[:, side], axis=0), axis=1)
        assert moves[still].max() < 1e-3                          # m: planted feet stay put
