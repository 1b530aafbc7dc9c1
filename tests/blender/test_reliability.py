"""The failures a reliability sweep found (issue 11), each through the public contract: names that
need escaping in data paths, linked data, the gain against the frame rate, non-finite input,
animation renders, negative frame ranges and bad stored state."""

import math

import bpy
import numpy as np
import pytest

from addon.rig.keys import channel_key_state, fcurves_of
from rigs import add_ball, add_test_rig


def rig_named(scene, names):
    """The test rig with its bones renamed (``names``: old -> new), set up on a POINT target."""
    armature, camera = add_test_rig(scene)
    for old, new in names.items():
        armature.data.bones[old].name = new
    ball = add_ball(scene, (0.35, -1.5, 1.9))
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    root = names.get("spine", "spine")
    assert bpy.ops.eye_servo.setup(eye_bone=names.get("eye", "eye"), root_bone=root) == {"FINISHED"}
    armature.eye_servo.camera = camera
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind="POINT") == {"FINISHED"}
    scene.frame_start, scene.frame_end = 1, 40
    scene.render.fps = 30
    return armature, camera, ball


ESCAPED = {"spine": 'spine "low"', "neck": "neck\\back", "head": "hé\"ad\\"}


def _pose_values(armature, fcurve):
    """The value the pose shows now for an F-Curve's channel."""
    owner_path, _, attribute = fcurve.data_path.rpartition(".")
    owner = armature.path_resolve(owner_path)
    return getattr(owner, attribute)[fcurve.array_index]


def test_bone_names_that_need_escaping_are_keyed_on_paths_that_resolve_and_survive_a_reload(empty_scene, tmp_path):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, ESCAPED)
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=40) == {"FINISHED"}
    curves = list(fcurves_of(armature))
    assert curves
    for fcurve in curves:                                  # every path resolves on the armature
        armature.path_resolve(fcurve.data_path)
    keyed = {fcurve.data_path.split('"]')[0] for fcurve in curves if fcurve.data_path.startswith("pose.bones")}
    for name in ESCAPED.values():                          # and each renamed chain bone was keyed
        assert any(armature.pose.bones[name].path_from_id() in path + '"]' for path in keyed), name
    path = str(tmp_path / "escaped.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    armature = bpy.data.objects["Rig"]
    scene = bpy.context.scene
    for frame in (5, 20, 40):
        scene.frame_set(frame)
        for fcurve in fcurves_of(armature):
            if fcurve.data_path.startswith("pose.bones"):
                assert _pose_values(armature, fcurve) == pytest.approx(fcurve.evaluate(frame), abs=1e-6), \
                    (fcurve.data_path, frame)
    moved = [armature.pose.bones[name].matrix_basis for name in ESCAPED.values()]
    assert any(not np.allclose(np.array(m), np.eye(4), atol=1e-4) for m in moved)   # the bones do follow


def _library_with_rig(tmp_path, live=False):
    """A .blend holding the test rig (collection 'Character': rig and eye camera), set up on a POINT
    target on a ball (object 'Ball', outside the collection); its path."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    character = bpy.data.collections.new("Character")
    scene.collection.children.link(character)
    armature, camera, ball = rig_named(scene, {})
    for obj in list(armature.children) + [armature]:
        for collection in list(obj.users_collection):
            collection.objects.unlink(obj)
        character.objects.link(obj)
    armature.eye_servo.live = live
    path = str(tmp_path / "library.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return path


def _link_character(path):
    scene = bpy.context.scene
    with bpy.data.libraries.load(path, link=True) as (_, into):
        into.collections = ["Character"]
        into.objects = ["Ball"]
    scene.collection.children.link(bpy.data.collections["Character"])
    scene.collection.objects.link(bpy.data.objects["Ball"])
    scene.frame_start, scene.frame_end = 1, 40
    bpy.context.view_layer.update()
    return scene


def test_a_linked_rig_is_refused_in_plain_words_and_nothing_changes(empty_scene, tmp_path):
    _link_character(_library_with_rig(tmp_path))
    rig = bpy.data.objects["Rig"]
    assert rig.library is not None
    bpy.context.view_layer.objects.active = rig
    pose = [np.array(b.matrix_basis) for b in rig.pose.bones]
    for call in (lambda: bpy.ops.eye_servo.bake(frame_start=1, frame_end=10), lambda: bpy.ops.eye_servo.step()):
        with pytest.raises(RuntimeError, match="library override"):
            call()
    assert rig.animation_data is None or rig.animation_data.action is None
    assert all(np.array_equal(np.array(b.matrix_basis), m) for b, m in zip(rig.pose.bones, pose))


def test_live_on_a_linked_rig_says_why_it_does_nothing(empty_scene, tmp_path, capsys):
    scene = _link_character(_library_with_rig(tmp_path, live=True))
    rig = bpy.data.objects["Rig"]
    assert rig.eye_servo.live
    pose = [np.array(b.matrix_basis) for b in rig.pose.bones]
    for frame in range(1, 6):
        scene.frame_set(frame)                            # the handler must not raise
    assert all(np.array_equal(np.array(b.matrix_basis), m) for b, m in zip(rig.pose.bones, pose))
    assert "make a library override" in capsys.readouterr().out


def test_a_library_override_is_servoed_and_its_keys_survive_a_reload(empty_scene, tmp_path):
    scene = _link_character(_library_with_rig(tmp_path))
    character = bpy.data.collections["Character"]
    override = character.override_hierarchy_create(scene, bpy.context.view_layer, do_fully_editable=True)
    rig = next(o for o in override.objects if o.type == "ARMATURE")
    assert rig.library is None and rig.override_library is not None
    assert rig.eye_servo.camera is not None and rig.eye_servo.camera.library is None
    bpy.context.view_layer.objects.active = rig
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=30) == {"FINISHED"}
    keyed = channel_key_state(rig)
    assert keyed
    path = str(tmp_path / "shot.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    rig = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o.library is None)
    reloaded = channel_key_state(rig)
    assert reloaded.keys() == keyed.keys()
    for channel in keyed:
        assert np.allclose(reloaded[channel], keyed[channel]), channel


def _keyed_errors(armature):
    from addon.rig.keys import read_keys
    return read_keys(armature, '["eye_servo_error"]', 0)[1]


def _assert_never_rises(errors):
    for before, after in zip(errors[:-1], errors[1:]):
        assert after <= before * 1.05 + 1e-4, (before, after)


@pytest.mark.parametrize("gain", [48.0, 1e6])
def test_a_gain_above_the_frame_rate_is_bounded_the_error_never_rises_and_the_status_says_so(empty_scene, gain):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    scene.render.fps = 24
    armature.eye_servo.gain = gain
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=30) == {"FINISHED"}
    errors = _keyed_errors(armature)
    assert errors[0] > 0.05 and errors[-1] < 1e-3
    _assert_never_rises(errors)
    assert "uses 24/s" in armature.eye_servo.status


def test_live_at_one_frame_a_second_converges_instead_of_diverging(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    scene.render.fps = 1
    settings = armature.eye_servo
    settings.live = True
    norms = []
    for frame in range(1, 12):
        scene.frame_set(frame)
        norms.append(settings.error_norm)
    assert norms[0] > 0.05 and norms[-1] < 1e-3, norms
    _assert_never_rises(norms)
    assert "uses 1/s" in settings.status


def _unchanged(armature, before):
    after = channel_key_state(armature)
    assert after.keys() == before.keys()
    for channel in before:
        assert after[channel].tobytes() == before[channel].tobytes(), channel


@pytest.mark.parametrize("setting, value, words", [
    ("gain", math.nan, "Gain (gain) is not a number"),
    ("gain", math.inf, "Gain (gain) is infinite"),
    ("eye_speed", math.nan, "Eye Speed (eye_speed) is not a number"),
    ("desired", (math.nan, 0.5), "Desired (desired) is not a number"),
    ("weight", math.inf, "Weight (weight) is infinite"),
])
def test_a_non_finite_setting_is_refused_naming_the_property_and_nothing_changes(empty_scene, setting, value, words):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    owner = armature.eye_servo.targets[0] if setting in ("desired", "weight") else armature.eye_servo
    setattr(owner, setting, value)
    before = channel_key_state(armature)
    pose = [np.array(b.matrix_basis) for b in armature.pose.bones]
    for call in (lambda: bpy.ops.eye_servo.bake(frame_start=1, frame_end=10), lambda: bpy.ops.eye_servo.step()):
        with pytest.raises(RuntimeError, match=words.replace("(", r"\(").replace(")", r"\)")):
            call()
    _unchanged(armature, before)
    assert all(np.array_equal(np.array(b.matrix_basis), m) for b, m in zip(armature.pose.bones, pose))
    armature.eye_servo.live = True
    scene.frame_set(2)                                     # the handler says it too, and never raises
    assert words in armature.eye_servo.status


@pytest.mark.parametrize("location, words", [
    ((-math.inf, -1.5, 1.9), "m from the world origin, too far"),     # stored as -3.4e38
    ((math.inf, -1.5, 1.9), "m from the world origin, too far"),
    ((1e30, -1.5, 1.9), "m from the world origin, too far"),
])
def test_a_target_at_infinity_is_refused_as_too_far_not_as_behind_the_eye(empty_scene, location, words):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    ball.location = location
    before = channel_key_state(armature)
    with pytest.raises(RuntimeError, match=words) as raised:
        bpy.ops.eye_servo.bake(frame_start=1, frame_end=10)
    assert "behind" not in str(raised.value)
    _unchanged(armature, before)


def test_an_animation_render_with_live_and_record_on_changes_nothing(empty_scene, tmp_path):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    settings = armature.eye_servo
    settings.live = settings.record = True
    scene.frame_set(1)
    before = channel_key_state(armature)
    pose = [np.array(b.matrix_basis) for b in armature.pose.bones]
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x = scene.render.resolution_y = 16
    scene.render.filepath = str(tmp_path / "frame_")
    scene.camera = camera
    scene.frame_start, scene.frame_end = 1, 4
    bpy.ops.render.render(animation=True)
    _unchanged(armature, before)
    assert all(np.allclose(np.array(b.matrix_basis), m) for b, m in zip(armature.pose.bones, pose))
    scene.frame_set(2)                                     # after the render, Live servoes again
    assert channel_key_state(armature).keys() != before.keys() or \
        any(not np.allclose(np.array(b.matrix_basis), m) for b, m in zip(armature.pose.bones, pose))


def _keyed_frames(armature):
    from addon.rig.keys import read_keys
    return list(read_keys(armature, 'pose.bones["neck"].rotation_quaternion', 0)[0])


def test_a_bake_from_a_negative_frame_keys_from_that_frame(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    assert bpy.ops.eye_servo.bake(frame_start=-20, frame_end=10) == {"FINISHED"}
    assert _keyed_frames(armature) == list(range(-20, 11))


def test_a_bake_without_frames_takes_the_preview_range_when_it_is_on(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    scene.use_preview_range = True
    scene.frame_preview_start, scene.frame_preview_end = -5, 12
    assert bpy.ops.eye_servo.bake() == {"FINISHED"}
    assert _keyed_frames(armature) == list(range(-5, 13))
    assert bpy.ops.eye_servo.clear() == {"FINISHED"}
    assert _keyed_frames(armature) == []
    scene.use_preview_range = False
    assert bpy.ops.eye_servo.bake() == {"FINISHED"}           # not remembered: the scene's range
    assert _keyed_frames(armature) == list(range(scene.frame_start, scene.frame_end + 1))


def test_a_damaged_passive_state_resets_to_idle_with_a_warning(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_named(scene, {})
    settings = armature.eye_servo
    settings.behavior.enabled = True
    settings.behavior.state = "[" * 100000 + "]" * 100000          # nested far too deep to read
    settings.live = True
    scene.frame_set(2)
    assert "starts again from Idle" in settings.status
    assert "internal error" not in settings.status
    assert settings.behavior.mode in ("IDLE", "ATTEND")
    scene.frame_set(3)                                              # and it keeps playing
    assert "internal error" not in settings.status
