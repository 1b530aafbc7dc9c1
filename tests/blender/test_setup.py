"""Set Up Eye with no bone names (issue 12): the chain, the eyes and where the face looks found from
the rig itself, on Rigify's metarig and a CMU motion-capture skeleton, also turned, parented to a
turned and scaled empty, and mirrored; then a ball 30 degrees to the side is centred."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from addon.rig.keys import channel_key_state
from rigs import add_ball

def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


def _set_up_and_centre(scene, armature, expected_forward, distance=2.0, layer=False, kind="POINT"):
    """setup() with no names; the camera looks within 10 degrees of ``expected_forward``; a ball
    ``distance`` away, 30 degrees to the side, is centred by a 60-frame bake (error < 0.01), over the
    rig's own motion with ``layer``."""
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    camera = armature.eye_servo.camera
    bpy.context.view_layer.update()
    world = np.array(camera.matrix_world)
    forward = -world[:3, 2] / np.linalg.norm(world[:3, 2])
    assert _angle(forward, expected_forward) < 10.0, (forward, expected_forward)
    up = world[:3, 1] / np.linalg.norm(world[:3, 1])
    assert _angle(up, (0, 0, 1)) < 1e-3
    turn = np.array(Matrix.Rotation(math.radians(30), 3, "Z"))
    ball = add_ball(scene, tuple(world[:3, 3] + distance * (turn @ forward)))
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind=kind) == {"FINISHED"}
    armature.eye_servo.gain = 6.0
    armature.eye_servo.use_layer = layer
    start = scene.frame_current
    assert bpy.ops.eye_servo.bake(frame_start=start, frame_end=start + 60) == {"FINISHED"}
    last = armature.eye_servo.error_norm                    # the Status: the last baked frame's error
    errors = []
    for frame in (start, start + 60):                       # the keyed error (the action's or the layer's)
        scene.frame_set(frame)
        errors.append(armature["eye_servo_error"])
    scene.frame_set(start)
    assert errors[0] > 0.1 and errors[1] < 0.01, errors
    assert last == pytest.approx(errors[1], rel=1e-5)
    return armature.eye_servo


def _metarig():
    bpy.ops.object.armature_human_metarig_add()
    return bpy.context.active_object


@pytest.mark.parametrize("kind", ["POINT", "SPHERE_CENTRE"])
def test_rigify_metarig_set_up_with_no_names_finds_the_head_the_spine_and_the_eyes(empty_scene, rigify, kind):
    metarig = _metarig()
    settings = _set_up_and_centre(empty_scene, metarig, (0, -1, 0), kind=kind)
    assert (settings.eye_bone, settings.root_bone) == ("spine.006", "spine.001")
    camera = np.array(settings.camera.matrix_world)[:3, 3]
    eyes = [np.array(metarig.matrix_world @ metarig.data.bones[n].head_local) for n in ("eye.L", "eye.R")]
    np.testing.assert_allclose(camera, (eyes[0] + eyes[1]) / 2, atol=1e-4)     # between the eyes


@pytest.mark.parametrize("variant", ["turned", "parented", "mirrored"])
def test_rigify_metarig_set_up_faces_where_the_rig_faces_in_the_world(empty_scene, rigify, variant):
    scene = empty_scene
    metarig = _metarig()
    if variant == "turned":                                     # 180 degrees about Z: it faces +Y
        metarig.rotation_euler = (0.0, 0.0, math.pi)
        expected = (0, 1, 0)
    elif variant == "parented":                                 # an importer's turned, scaled empty
        empty = bpy.data.objects.new("Import", None)
        scene.collection.objects.link(empty)
        empty.rotation_euler = (0.0, 0.0, math.radians(90))
        empty.scale = (0.01, 0.01, 0.01)
        metarig.parent = empty
        metarig.scale = (100.0, 100.0, 100.0)
        expected = (1, 0, 0)                                    # -Y turned 90 degrees about Z
    else:                                                       # mirrored left to right: still faces -Y
        metarig.scale = (-1.0, 1.0, 1.0)
        expected = (0, -1, 0)
    _set_up_and_centre(scene, metarig, expected)


def test_a_cmu_skeleton_set_up_with_no_names_looks_out_of_its_face(bvh):
    scene = bpy.context.scene
    scene.render.fps = 30                                    # (the clip's 120 fps: 60 frames would be 0.5 s)
    scene.frame_set(100)
    armature = bvh
    pose = armature.pose.bones
    # independently of the add-on: the face looks along (left shoulder - right shoulder) x up
    left, right = (np.array(armature.matrix_world @ pose[n].head) for n in ("LeftArm", "RightArm"))
    across = left - right
    across[2] = 0.0
    expected = np.cross(across, (0, 0, 1))
    clip = channel_key_state(armature)
    settings = _set_up_and_centre(scene, armature, expected, distance=6.0, layer=True)
    after = channel_key_state(armature)
    for channel, rows in clip.items():                       # the clip's own keys, byte for byte
        assert after[channel].tobytes() == rows.tobytes(), channel
    assert (settings.eye_bone, settings.root_bone) == ("Head", "LowerBack")


MIXAMO = {"spine": "mixamorig:Hips", "spine.001": "mixamorig:Spine", "spine.002": "mixamorig:Spine1",
          "spine.003": "mixamorig:Spine2", "spine.004": "mixamorig:Neck", "spine.005": "mixamorig:Neck1",
          "spine.006": "mixamorig:Head", "eye.L": "mixamorig:LeftEye", "eye.R": "mixamorig:RightEye",
          "shoulder.L": "mixamorig:LeftShoulder", "shoulder.R": "mixamorig:RightShoulder"}


def test_mixamo_names_are_found(empty_scene, rigify):
    metarig = _metarig()
    for old, new in MIXAMO.items():
        metarig.data.bones[old].name = new
    settings = _set_up_and_centre(empty_scene, metarig, (0, -1, 0))
    assert (settings.eye_bone, settings.root_bone) == ("mixamorig:Head", "mixamorig:Spine")


def test_with_names_that_say_nothing_the_centre_line_of_the_hierarchy_is_found(empty_scene, rigify):
    metarig = _metarig()
    renamed = {}
    for index, bone in enumerate(list(metarig.data.bones)):
        renamed[bone.name] = f"b{index:03d}"
    for old, new in renamed.items():
        metarig.data.bones[old].name = new
    settings = _set_up_and_centre(empty_scene, metarig, (0, -1, 0))
    assert (settings.eye_bone, settings.root_bone) == (renamed["spine.006"], renamed["spine.001"])


def test_rigify_metarig_without_eye_bones_puts_the_camera_where_the_eyes_are(empty_scene, rigify):
    """No mesh, no eye bones (renamed so that nothing tells): the eyes from the stature, within 3 cm."""
    metarig = _metarig()
    for side in "LR":
        metarig.data.bones[f"eye.{side}"].name = f"ball_{'ab'['LR'.index(side)]}"
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    bpy.context.view_layer.update()
    camera = np.array(metarig.eye_servo.camera.matrix_world)[:3, 3]
    truth = sum(np.array(metarig.matrix_world @ metarig.data.bones[n].head_local) for n in ("ball_a", "ball_b")) / 2
    assert np.linalg.norm(camera - truth) < 0.03, camera - truth


def test_an_eye_bone_of_its_own_carries_the_camera_at_its_centre(empty_scene, rigify):
    """Rigify's metarig with an ``eye`` bone added under the head (sample_scenes/gaze_shift.py): the
    camera turns about the eye's centre (the bone's head), looking out of the face."""
    from sample_scenes.gaze_shift import RIGS
    metarig = RIGS["rigify"](empty_scene)
    settings = metarig.eye_servo
    assert settings.found.endswith("camera at the eye bone's head, facing as told by the eye pair eye.L / eye.R")
    bpy.context.view_layer.update()
    world = np.array(settings.camera.matrix_world)
    eye = np.array(metarig.matrix_world @ metarig.data.bones["eye"].head_local)
    np.testing.assert_allclose(world[:3, 3], eye, atol=1e-5)
    assert _angle(-world[:3, 2], (0, -1, 0)) < 1e-3
