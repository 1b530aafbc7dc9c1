"""Set Up Eye on third-party humanoids (issue 12), fetched at test time (``tests/third_party_rigs.py``)
and imported with Blender's own importers: CMU BVH clips, BCN_Epileptic (glTF, eye bones), the
Minetest player (glTF, faces +Y, a cube head), SOMA as USD (under a turned, scaled importer empty)
and as BVH (its rest pose lies flat). Each as imported, turned 180 degrees about Z, parented to a
turned and scaled empty, and mirrored: set up with no bone names, the camera looks within 10 degrees
of where the face truly looks (``third_party.true_forward``: the toes, or the face texture), and a
ball 30 degrees to the side is centred by a 60-frame bake (error < 0.01) over the rig's own motion
(Layer Over Motion), whose keys stay byte for byte the same. A rig that cannot be fetched is skipped
with the reason."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix

import third_party
from addon.rig.keys import channel_key_state
from rigs import add_ball

VARIANTS = ("as_imported", "turned", "parented", "mirrored")


def _angle(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


def _place(scene, armature, variant):
    """The rig moved as ``variant`` says, by its topmost object (an importer's empty, or itself)."""
    top = third_party.top_object(armature)
    if variant == "turned":
        top.matrix_world = Matrix.Rotation(math.pi, 4, "Z") @ top.matrix_world
    elif variant == "parented":
        empty = bpy.data.objects.new("Import", None)
        scene.collection.objects.link(empty)
        empty.rotation_euler = (0.0, 0.0, math.radians(90))
        empty.scale = (0.5, 0.5, 0.5)
        top.parent = empty
    elif variant == "mirrored":
        top.matrix_world = Matrix.Diagonal((-1.0, 1.0, 1.0, 1.0)) @ top.matrix_world


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("name", sorted(third_party.RIGS))
def test_set_up_with_no_names_looks_out_of_the_face_and_centres_a_ball(empty_scene, name, variant):
    scene = empty_scene
    armature = third_party.import_rig(name)
    _place(scene, armature, variant)
    scene.render.fps = min(scene.render.fps, 30)          # (the clips' 100-120 fps: 60 frames would be 0.5 s)
    scene.frame_set(scene.frame_start)
    bpy.context.view_layer.update()
    truth = third_party.true_forward(name, armature)
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    settings = armature.eye_servo
    assert (settings.eye_bone, settings.root_bone) == third_party.RIGS[name][3]
    assert settings.found.startswith(f"head '{settings.eye_bone}', chain from '{settings.root_bone}'")
    assert f"camera {third_party.RIGS[name][4]}, facing as told by " in settings.found, settings.found
    bpy.context.view_layer.update()
    world = np.array(settings.camera.matrix_world)
    forward = -world[:3, 2] / np.linalg.norm(world[:3, 2])
    assert _angle(forward, truth) < 10.0, (forward, truth)
    assert _angle(world[:3, 1], (0, 0, 1)) < 0.01               # the image's up is the world's up
    bones = armature.pose.bones
    height = max((armature.matrix_world @ b.tail).z for b in bones) - min((armature.matrix_world @ b.head).z for b in bones)
    turn = np.array(Matrix.Rotation(math.radians(30), 3, "Z"))
    ball = add_ball(scene, tuple(world[:3, 3] + 1.2 * height * (turn @ forward)))
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind="POINT") == {"FINISHED"}
    settings.gain = 6.0
    settings.use_layer = armature.animation_data is not None and armature.animation_data.action is not None
    clip = channel_key_state(armature)
    start = scene.frame_current
    assert bpy.ops.eye_servo.bake(frame_start=start, frame_end=start + 60) == {"FINISHED"}
    assert settings.status == ""                                # nothing to warn about
    errors = []
    for frame in (start, start + 60):                          # the keyed error (the action's or the layer's)
        scene.frame_set(frame)
        errors.append(armature["eye_servo_error"])
    assert errors[0] > 0.1 and errors[1] < 0.01, errors
    assert settings.error_norm == pytest.approx(errors[1], rel=1e-5)
    after = channel_key_state(armature)
    for channel, rows in clip.items():                         # the rig's own keys, byte for byte
        assert after[channel].tobytes() == rows.tobytes(), channel


def _hide_eye_bones(armature, eyes):
    """The eye bones renamed so that nothing tells they are eyes; their (left, right) new names."""
    names = []
    for index, old in enumerate(eyes):
        armature.data.bones[old].name = f"Bone_{index}"
        names.append(f"Bone_{index}")
    return names


@pytest.mark.parametrize("name, how", [("soma_usd", "head mesh"), ("bcn_epileptic", "head mesh"),
                                       ("soma_bvh", "stature")])
def test_without_eye_bones_the_camera_is_put_where_the_eyes_are(empty_scene, name, how):
    """From the head's mesh when one is skinned to it, else from the stature: within 3 cm of the eyes
    (the eye bones, renamed so that setup cannot know them) on a 1.7 m tall rig, in proportion on
    others (Blender 4.2's USD importer leaves SOMA in centimetres)."""
    armature = third_party.import_rig(name)
    empty_scene.frame_set(empty_scene.frame_start)
    eyes = {"soma_usd": ("LeftEye", "RightEye"), "soma_bvh": ("LeftEye", "RightEye"),
            "bcn_epileptic": ("B_Eye_Left", "B_Eye_Right")}[name]
    hidden = _hide_eye_bones(armature, eyes)
    has_mesh = any(m.type == "ARMATURE" and m.object == armature for o in empty_scene.objects
                   if o.type == "MESH" for m in o.modifiers)
    assert has_mesh == (how == "head mesh")
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    bpy.context.view_layer.update()
    camera = np.array(armature.eye_servo.camera.matrix_world)[:3, 3]
    world = armature.matrix_world
    truth = sum(np.array(world @ armature.pose.bones[n].head) for n in hidden) / 2.0
    heights = [(world @ b.head).z for b in armature.pose.bones] + [(world @ b.tail).z for b in armature.pose.bones]
    stature = max(heights) - min(heights)
    assert np.linalg.norm(camera - truth) < 0.03 * stature / 1.7, (camera - truth, stature)


@pytest.mark.parametrize("name", ["soma_usd", "bcn_epileptic"])
@pytest.mark.parametrize("variant", ["as_imported", "turned"])
def test_with_no_sides_in_the_names_the_head_mesh_tells_where_the_face_looks(empty_scene, name, variant):
    """Every Left/Right marker renamed away (Port/Starboard): no pair says where the face is, the mesh
    skinned to the head does (its middle lies forward of the neck), not the feet or the armature's axes."""
    armature = third_party.import_rig(name)
    _place(empty_scene, armature, variant)
    empty_scene.frame_set(empty_scene.frame_start)
    bpy.context.view_layer.update()
    truth = third_party.true_forward(name, armature)
    for bone in list(armature.data.bones):
        new = bone.name.replace("Left", "Port").replace("Right", "Starboard")
        if new != bone.name:
            bone.name = new
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    settings = armature.eye_servo
    assert "facing as told by the head's mesh" in settings.found, settings.found
    bpy.context.view_layer.update()
    world = np.array(settings.camera.matrix_world)
    assert _angle(-world[:3, 2], truth) < 10.0


@pytest.mark.parametrize("name", sorted(third_party.RIGS))
def test_live_served_before_the_evaluation_moves_as_served_after_it(empty_scene, name, monkeypatch):
    """Each third-party rig, its clip cleared, live on a ball keyed to move: served before Blender's
    evaluation (every frame that plays on, the prediction confirmed after it) it moves as served after the
    evaluation, and it servoes."""
    from test_live import _count_holds, _played_through
    scene = empty_scene
    armature = third_party.import_rig(name)
    for obj in scene.objects:                                  # its own motion gone: only the servo moves it
        obj.animation_data_clear()
    scene.render.fps = min(scene.render.fps, 30)
    scene.frame_start, scene.frame_end = 1, 40
    scene.frame_set(1)
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup() == {"FINISHED"}
    settings = armature.eye_servo
    bpy.context.view_layer.update()
    world = np.array(settings.camera.matrix_world)
    forward = -world[:3, 2] / np.linalg.norm(world[:3, 2])
    bones = armature.pose.bones
    height = max((armature.matrix_world @ b.tail).z for b in bones) - min((armature.matrix_world @ b.head).z for b in bones)
    turn = np.array(Matrix.Rotation(math.radians(20), 3, "Z"))
    ball = add_ball(scene, tuple(world[:3, 3] + 1.2 * height * (turn @ forward)))
    ball.keyframe_insert("location", frame=1)
    ball.location = tuple(world[:3, 3] + 1.2 * height * (np.array(Matrix.Rotation(math.radians(-15), 3, "Z")) @ forward))
    ball.keyframe_insert("location", frame=30)
    scene.frame_set(1)
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind="POINT") == {"FINISHED"}
    settings.gain = 6.0
    settings.live = True
    start = {b.name: (tuple(b.rotation_quaternion), tuple(b.rotation_euler), tuple(b.location)) for b in bones}
    frames = range(1, 31)
    confirmed = _count_holds(monkeypatch)
    after = _played_through(scene, armature, settings.camera, None, frames, predict=False)
    assert confirmed == []
    for bone in bones:
        bone.rotation_quaternion, bone.rotation_euler, bone.location = start[bone.name]
    before = _played_through(scene, armature, settings.camera, None, frames, predict=True)
    assert confirmed == list(frames[2:]), settings.status
    for ours, theirs in zip(before[:2], after[:2]):         # poses and error norms
        np.testing.assert_allclose(ours, theirs, atol=1e-4)
    assert settings.status == ""
    assert before[1][-1] < 0.2 * before[1][1], before[1]      # it does servo
