"""``addon.rig.keys``: bulk F-Curve keys that leave every other key bit for bit as it was.

Runs the same on bpy 4.2 (legacy actions), 4.5 (slotted actions with the legacy proxy) and
5.0 (channelbags only).
"""


import numpy as np
import pytest

import bpy

from addon.rig.errors import RigError
from addon.rig.keys import (
    FRAME_TOLERANCE, KEY_COLUMNS, KeyState, channel_key_state, ensure_action, ensure_fcurve,
    fcurve_key_state, fcurves_of, find_fcurve, read_keys, remove_keys, replace_keys,
)

SLOTTED = hasattr(bpy.types, "ActionSlot")
COLUMN = {name: i for i, name in enumerate(KEY_COLUMNS)}
QUAT = 'pose.bones["{}"].rotation_quaternion'


def _enum(attribute, identifier):
    return bpy.types.Keyframe.bl_rna.properties[attribute].enum_items[identifier].value


GENERATED = _enum("type", "GENERATED")
LINEAR = _enum("interpolation", "LINEAR")
AUTO_CLAMPED = _enum("handle_left_type", "AUTO_CLAMPED")


def _empty(scene, name="Thing"):
    obj = bpy.data.objects.new(name, None)
    scene.collection.objects.link(obj)
    return obj


def _armature(scene, bones=("spine", "neck", "head")):
    arm = bpy.data.armatures.new("Body")
    obj = bpy.data.objects.new("Body", arm)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for i, name in enumerate(bones):
        bone = arm.edit_bones.new(name)
        bone.head, bone.tail = (0, 0, i), (0, 0, i + 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    for bone in obj.pose.bones:
        bone.rotation_mode = "QUATERNION"
    return obj


def _user_keys(obj, data_path, index, frames_values, set_value):
    """Keys made the way a user makes them: ``keyframe_insert``."""
    for frame, value in frames_values:
        set_value(value)
        obj.keyframe_insert(data_path, index=index, frame=frame)


def _vary_user_keys(fcurve):
    """Give the user keys all kinds of attributes so that 'untouched' means something."""
    points = fcurve.keyframe_points
    kinds = [("BEZIER", "AUTO_CLAMPED", "KEYFRAME", "AUTO", True),
             ("CONSTANT", "VECTOR", "BREAKDOWN", "EASE_IN", False),
             ("ELASTIC", "ALIGNED", "EXTREME", "EASE_OUT", True),
             ("BACK", "FREE", "JITTER", "EASE_IN_OUT", False),
             ("BEZIER", "AUTO", "MOVING_HOLD", "AUTO", False)]
    for i, point in enumerate(points):
        interpolation, handle, key_type, easing, select = kinds[i % len(kinds)]
        point.interpolation, point.type, point.easing = interpolation, key_type, easing
        point.handle_left_type = point.handle_right_type = handle
        point.select_control_point = select
        point.select_left_handle = not select
        point.back, point.amplitude, point.period = 1.5 + i, 0.5 + i, 3.0 + i
    fcurve.update()


def _rows(state, frames):
    """The rows of a key state at the given frames (exact float32 frames)."""
    wanted = np.asarray(frames, dtype=np.float32).astype(np.float64)
    return state[np.isin(state[:, 0], wanted)]


def _col(state, name):
    return state[:, COLUMN[name]]


def _same(a, b):
    """Bit for bit: same shape and every number equal (float64 holds them exactly)."""
    return a.dtype == b.dtype == np.float64 and a.shape == b.shape \
        and a.tobytes() == b.tobytes()


@pytest.fixture
def scene(empty_scene):
    return empty_scene


# ----------------------------------------------------------------------------------------

def test_nothing_to_read_without_animation(scene):
    obj = _empty(scene)
    assert obj.animation_data is None
    assert fcurves_of(obj) is None
    assert find_fcurve(obj, "location", 0) is None
    frames, values = read_keys(obj, "location", 0)
    assert frames.shape == values.shape == (0,)
    assert channel_key_state(obj) == {}
    assert remove_keys(obj, "location", 0, -1e6, 1e6, only_type=None) == 0
    assert obj.animation_data is None                  # reading made nothing


def test_object_without_animation_data(scene):
    obj = _empty(scene)
    frames = np.arange(1, 26, dtype=float)
    values = np.sin(frames / 5.0)
    fcurve = replace_keys(obj, "location", 2, frames, values)

    action = obj.animation_data.action
    assert action is not None and action is ensure_action(obj)
    if SLOTTED:
        slot = obj.animation_data.action_slot
        assert slot is not None and list(slot.users()) == [obj]
        assert slot.target_id_type == "OBJECT"
        bags = [strip.channelbag(slot) for layer in action.layers for strip in layer.strips]
        assert any(bag is not None and fcurve in list(bag.fcurves) for bag in bags)
    assert find_fcurve(obj, "location", 2) == fcurve
    assert [(f.data_path, f.array_index) for f in fcurves_of(obj)] == [("location", 2)]

    got_frames, got_values = read_keys(obj, "location", 2)
    np.testing.assert_array_equal(got_frames, frames)
    np.testing.assert_array_equal(got_values, values.astype(np.float32))
    state = channel_key_state(obj)[("location", 2)]
    assert state.shape == (len(frames), len(KEY_COLUMNS))
    assert np.all(_col(state, "type") == GENERATED)
    assert np.all(_col(state, "interpolation") == LINEAR)
    assert np.all(_col(state, "handle_left_type") == AUTO_CLAMPED)
    assert np.all(_col(state, "handle_right_type") == AUTO_CLAMPED)
    for name in ("select_control_point", "select_left_handle", "select_right_handle"):
        assert not _col(state, name).any()
    assert all(point.type == "GENERATED" for point in fcurve.keyframe_points)

    # the values at the keys and, linearly, between them
    for frame, value in zip(frames, values):
        assert fcurve.evaluate(frame) == pytest.approx(value, abs=1e-6)
    middle = 0.5 * (values[3] + values[4])
    assert fcurve.evaluate(4.5) == pytest.approx(middle, abs=1e-6)
    scene.frame_set(7)
    assert obj.location.z == pytest.approx(values[6], abs=1e-6)


def test_new_keys_get_the_defaults_keyframe_insert_gives(scene):
    obj = _empty(scene)
    obj.keyframe_insert("location", index=0, frame=1)
    replace_keys(obj, "location", 1, [1.0, 2.0], [0.0, 1.0])
    state = channel_key_state(obj)
    user, generated = state[("location", 0)][0], state[("location", 1)]
    for name in ("back", "amplitude", "period", "easing"):
        assert np.all(_col(generated, name) == user[COLUMN[name]]), name


def test_user_keys_outside_the_range_are_untouched(scene):
    obj = _empty(scene)
    user = [(1, 0.3), (5, -1.0), (10, 2.0), (17, 4.0), (30, 1.0), (30.5, 1.5), (45, -2.0)]
    for index in range(3):
        _user_keys(obj, "location", index, user,
                   lambda v, i=index: obj.location.__setitem__(i, v + i))
    _user_keys(obj, "scale", 1, [(3, 2.0), (20, 0.5)], lambda v: setattr(obj.scale, "y", v))
    for fcurve in fcurves_of(obj):
        _vary_user_keys(fcurve)
    before = channel_key_state(obj)

    frames = np.arange(10, 31, dtype=float)              # keys at 10, 17, 30 are inside
    values = np.cos(frames)
    replace_keys(obj, "location", 1, frames, values, group_name="Object Transforms")
    after = channel_key_state(obj)

    assert set(after) == set(before)
    for key in before:                                   # other channels: every byte
        if key != ("location", 1):
            assert _same(after[key], before[key]), key
    outside = [1, 5, 30.5, 45]
    assert _same(_rows(after[("location", 1)], outside), _rows(before[("location", 1)], outside))

    new = after[("location", 1)]
    inside = (new[:, 0] >= 10) & (new[:, 0] <= 30)
    np.testing.assert_array_equal(new[inside, 0], frames)
    np.testing.assert_array_equal(new[inside, 1], values.astype(np.float32))
    assert np.all(_col(new, "type")[inside] == GENERATED)
    assert np.all(_col(new, "interpolation")[inside] == LINEAR)
    assert len(new) == len(frames) + len(outside)
    assert np.all(np.diff(new[:, 0]) > 0)                # sorted

    fcurve = find_fcurve(obj, "location", 1)
    for frame, value in zip(frames, values):
        assert fcurve.evaluate(frame) == pytest.approx(value, abs=1e-6)


def test_range_ends_use_a_small_tolerance(scene):
    obj = _empty(scene)
    # (keyframe_insert merges keys closer than 0.01 frame, so the user keys are 0.05 apart)
    _user_keys(obj, "location", 0, [(9.95, 1.0), (10 - FRAME_TOLERANCE / 2, 2.0),
                                    (20 + FRAME_TOLERANCE / 2, 3.0), (20.05, 4.0)],
               lambda v: setattr(obj.location, "x", v))
    before = channel_key_state(obj)[("location", 0)]
    replace_keys(obj, "location", 0, np.arange(10, 21), np.zeros(11))
    after = channel_key_state(obj)[("location", 0)]
    assert len(after) == 11 + 2
    assert len(before) == 4
    assert _same(after[[0, -1]], before[[0, -1]])        # 9.95 and 20.05 kept


def test_pose_bone_quaternion_channels(scene):
    obj = _armature(scene)
    head = obj.pose.bones["head"]
    for frame, w in [(1, 1.0), (12, 0.9), (40, 0.8)]:
        head.rotation_quaternion = (w, 0.1, 0.2, 0.3)
        head.keyframe_insert("rotation_quaternion", frame=frame, group="head")
    neck_user = obj.pose.bones["neck"]
    neck_user.rotation_quaternion = (1, 0, 0, 0)
    neck_user.keyframe_insert("rotation_quaternion", frame=60, group="neck")
    before = channel_key_state(obj)

    frames = np.arange(1, 51, dtype=float)
    angles = np.linspace(0, 0.8, len(frames))
    quats = np.stack([np.cos(angles / 2), np.sin(angles / 2), 0 * angles, 0 * angles], 1)
    for index in range(4):
        fcurve = replace_keys(obj, QUAT.format("neck"), index, frames, quats[:, index],
                              group_name="neck")
        assert fcurve.group is not None and fcurve.group.name == "neck"
    after = channel_key_state(obj)

    for index in range(4):
        assert _same(after[(QUAT.format("head"), index)], before[(QUAT.format("head"), index)])
        neck = after[(QUAT.format("neck"), index)]
        assert _same(_rows(neck, [60]), _rows(before[(QUAT.format("neck"), index)], [60]))
        np.testing.assert_array_equal(neck[:-1, 0], frames)
        assert np.all(_col(neck, "type")[:-1] == GENERATED)
        np.testing.assert_array_equal(read_keys(obj, QUAT.format("neck"), index)[1][:-1],
                                      quats[:, index].astype(np.float32))
    groups = {f.group.name for f in fcurves_of(obj) if f.data_path == QUAT.format("neck")}
    assert groups == {"neck"}

    scene.frame_set(25)
    np.testing.assert_allclose(tuple(obj.pose.bones["neck"].rotation_quaternion), quats[24],
                               atol=1e-6)
    fcurve = find_fcurve(obj, QUAT.format("neck"), 1)
    assert fcurve.evaluate(25.5) == pytest.approx(0.5 * (quats[24, 1] + quats[25, 1]), abs=1e-6)


def test_group_of_a_new_curve_and_existing_curve_kept(scene):
    obj = _armature(scene)
    first = ensure_fcurve(obj, QUAT.format("spine"), 0, group_name="spine")
    second = ensure_fcurve(obj, QUAT.format("spine"), 1, group_name="spine")
    assert first.group.name == second.group.name == "spine"
    assert first.group == second.group                   # one group, not "spine.001"
    again = ensure_fcurve(obj, QUAT.format("spine"), 0, group_name="other")
    assert again == first and again.group.name == "spine"
    assert ensure_fcurve(obj, QUAT.format("head"), 2).group is None


def test_regenerating_a_range(scene):
    obj = _empty(scene)
    replace_keys(obj, "rotation_euler", 0, np.arange(1, 101), np.ones(100))
    replace_keys(obj, "rotation_euler", 0, np.arange(1, 101), np.full(100, 2.0))
    frames, values = read_keys(obj, "rotation_euler", 0)
    np.testing.assert_array_equal(frames, np.arange(1, 101))
    assert np.all(values == 2.0)
    # an overlapping later range replaces only its part; unsorted input is sorted
    before = channel_key_state(obj)[("rotation_euler", 0)]
    later = np.arange(150, 50, -1, dtype=float)
    replace_keys(obj, "rotation_euler", 0, later, later / 10)
    frames, values = read_keys(obj, "rotation_euler", 0)
    np.testing.assert_array_equal(frames, np.arange(1, 151))
    after = channel_key_state(obj)[("rotation_euler", 0)]
    assert _same(after[:50], before[:50])
    np.testing.assert_array_equal(values[50:], (np.arange(51, 151) / 10).astype(np.float32))


def test_remove_keys_only_generated_in_the_range(scene):
    obj = _empty(scene)
    replace_keys(obj, "location", 0, np.arange(1, 31), np.arange(30) * 0.1)
    fcurve = find_fcurve(obj, "location", 0)
    _user_keys(obj, "location", 0, [(12.5, 7.0), (40, 9.0)],
               lambda v: setattr(obj.location, "x", v))
    next(p for p in fcurve.keyframe_points if p.co.x == 15).type = "KEYFRAME"   # a user's
    _user_keys(obj, "location", 1, [(12, 1.0)], lambda v: setattr(obj.location, "y", v))
    before = channel_key_state(obj)
    generated = _col(before[("location", 0)], "type") == GENERATED
    frames_before = before[("location", 0)][:, 0]
    doomed = generated & (frames_before >= 10) & (frames_before <= 20)

    removed = remove_keys(obj, "location", 0, 20, 10)    # ends in either order
    assert removed == int(doomed.sum()) == 10
    after = channel_key_state(obj)
    assert _same(after[("location", 0)], before[("location", 0)][~doomed])
    assert _same(after[("location", 1)], before[("location", 1)])
    assert find_fcurve(obj, "location", 0) == fcurve

    assert remove_keys(obj, "location", 0, 10, 20) == 0  # nothing generated left there
    assert remove_keys(obj, "location", 0, 10, 20, only_type=None) == 2   # 12.5 and 15
    frames, _ = read_keys(obj, "location", 0)
    assert not np.any((frames >= 10) & (frames <= 20))
    assert remove_keys(obj, "location", 0, 100, 200, only_type=None) == 0


def test_remove_keys_drops_or_keeps_the_empty_curve(scene):
    obj = _empty(scene)
    replace_keys(obj, "location", 0, np.arange(1, 11), np.zeros(10))
    replace_keys(obj, "location", 1, np.arange(1, 11), np.zeros(10), group_name="Mine")
    replace_keys(obj, "location", 2, np.arange(1, 11), np.zeros(10), group_name="Shared")
    replace_keys(obj, "scale", 2, np.arange(1, 11), np.zeros(10), group_name="Shared")
    assert remove_keys(obj, "location", 0, 1, 10, drop_empty=False) == 10
    fcurve = find_fcurve(obj, "location", 0)
    assert fcurve is not None and len(fcurve.keyframe_points) == 0
    assert remove_keys(obj, "location", 1, 1, 10) == 10
    assert find_fcurve(obj, "location", 1) is None
    assert find_fcurve(obj, "location", 0) is not None
    assert remove_keys(obj, "location", 2, 1, 10) == 10
    groups = {f.group.name for f in fcurves_of(obj) if f.group is not None}
    assert groups == {"Shared"}                          # "Mine" went with its last curve
    owner = obj.animation_data.action
    if SLOTTED:
        owner = next(strip.channelbag(obj.animation_data.action_slot)
                     for layer in owner.layers for strip in layer.strips)
    assert sorted(g.name for g in owner.groups) == ["Shared"]


def test_pre_existing_action_with_user_keys(scene):
    obj = _empty(scene, "Walker")
    _user_keys(obj, "location", 0, [(1, 0.0), (100, 10.0)],
               lambda v: setattr(obj.location, "x", v))
    action = obj.animation_data.action
    slot = obj.animation_data.action_slot if SLOTTED else None
    before = channel_key_state(obj)
    replace_keys(obj, "location", 0, [40, 50, 60], [1, 2, 3])
    assert obj.animation_data.action == action
    assert len(bpy.data.actions) == 1
    if SLOTTED:
        assert obj.animation_data.action_slot == slot and len(action.slots) == 1
    state = channel_key_state(obj)[("location", 0)]
    assert _same(state[[0, -1]], before[("location", 0)])
    np.testing.assert_array_equal(state[1:-1, :2], [[40, 1], [50, 2], [60, 3]])


@pytest.mark.skipif(not SLOTTED, reason="slots exist from Blender 4.4 on")
def test_slots_of_an_assigned_or_shared_action(scene):
    first, second = _empty(scene, "First"), _empty(scene, "Second")
    action = bpy.data.actions.new("Shared")
    first.animation_data_create().action = action
    assert first.animation_data.action_slot is None
    replace_keys(first, "location", 0, [1, 2], [0.5, 1.5])
    slot = first.animation_data.action_slot
    assert slot is not None and slot.name_display == "First"
    before = channel_key_state(first)

    second.animation_data_create().action = action       # another object, same action
    assert ensure_action(second) == action
    other = second.animation_data.action_slot
    assert other is not None and other != slot and other.name_display == "Second"
    replace_keys(second, "location", 0, [1, 2], [7.0, 8.0])
    assert _same(channel_key_state(first)[("location", 0)], before[("location", 0)])
    np.testing.assert_array_equal(read_keys(second, "location", 0)[1], [7.0, 8.0])
    np.testing.assert_array_equal(read_keys(first, "location", 0)[1], [0.5, 1.5])

    # unassigning and assigning again reuses the object's slot
    first.animation_data.action = None
    first.animation_data.action = action
    ensure_action(first)
    assert first.animation_data.action_slot == slot and len(action.slots) == 2


def test_ensure_action_names_and_keeps(scene):
    obj = _empty(scene, "Named")
    action = ensure_action(obj, "MyTake")
    assert action.name == "MyTake" and obj.animation_data.action == action
    assert ensure_action(obj, "Other") == action
    assert fcurves_of(obj) is None or len(fcurves_of(obj)) == 0


def test_bad_input_is_refused(scene):
    obj = _empty(scene)
    with pytest.raises(RigError, match="values"):
        replace_keys(obj, "location", 0, [1, 2, 3], [1, 2])
    with pytest.raises(RigError, match="finite"):
        replace_keys(obj, "location", 0, [1, 2], [1, np.nan])
    with pytest.raises(RigError, match="same frame"):
        replace_keys(obj, "location", 0, [1, 2, 2], [1, 2, 3])
    with pytest.raises(RigError, match="GENERATED"):
        replace_keys(obj, "location", 0, [1], [1], key_type="NOPE")
    with pytest.raises(RigError, match="LINEAR"):
        replace_keys(obj, "location", 0, [1], [1], interpolation="NOPE")
    frames, _ = read_keys(obj, "location", 0)
    assert len(frames) == 0


def test_key_type_and_interpolation_choices(scene):
    obj = _empty(scene)
    fcurve = replace_keys(obj, "location", 0, [1, 5], [0, 1], key_type="BREAKDOWN",
                          interpolation="CONSTANT")
    assert {p.type for p in fcurve.keyframe_points} == {"BREAKDOWN"}
    assert fcurve.evaluate(4.9) == pytest.approx(0.0)
    assert remove_keys(obj, "location", 0, 0, 10) == 0             # none GENERATED
    assert remove_keys(obj, "location", 0, 0, 10, only_type="BREAKDOWN") == 2


def test_fcurve_key_state_matches_the_python_view(scene):
    obj = _empty(scene)
    _user_keys(obj, "location", 0, [(1, 0.0), (8, 3.0), (20, -1.0)],
               lambda v: setattr(obj.location, "x", v))
    fcurve = find_fcurve(obj, "location", 0)
    _vary_user_keys(fcurve)
    state = fcurve_key_state(fcurve)
    assert state.shape == (3, len(KEY_COLUMNS)) and state.dtype == np.float64
    for row, point in zip(state, fcurve.keyframe_points):
        column = {name: row[i] for i, name in enumerate(KEY_COLUMNS)}
        assert (column["frame"], column["value"]) == tuple(point.co)
        assert (column["handle_left_frame"], column["handle_left_value"]) == tuple(point.handle_left)
        assert (column["handle_right_frame"], column["handle_right_value"]) == \
            tuple(point.handle_right)
        for name in ("interpolation", "type", "easing", "handle_left_type", "handle_right_type"):
            assert column[name] == _enum(name, getattr(point, name)), name
        for name in ("select_control_point", "select_left_handle", "select_right_handle"):
            assert column[name] == float(getattr(point, name)), name
        for name in ("back", "amplitude", "period"):
            assert column[name] == getattr(point, name), name


def test_rewriting_250_frames_of_40_channels_replaces_them_all(scene):
    # (the speed of this is measured by bench/bake.py, not asserted here)
    obj = _armature(scene, bones=[f"b{i}" for i in range(10)])
    channels = [(QUAT.format(f"b{i}"), index, f"b{i}") for i in range(10) for index in range(4)]
    frames = np.arange(1, 251, dtype=float)
    for phase in range(3):
        for data_path, index, group in channels:
            replace_keys(obj, data_path, index, frames, np.sin(frames / 9 + index + phase), group_name=group)
    assert len(channel_key_state(obj)) == 40
    for data_path, index, _ in channels:
        keyed_frames, values = read_keys(obj, data_path, index)
        np.testing.assert_array_equal(keyed_frames, frames)
        np.testing.assert_allclose(values, np.sin(frames / 9 + index + 2), atol=1e-6)


def test_a_key_state_is_a_plain_array_that_also_takes_names(scene):
    obj = _empty(scene)
    replace_keys(obj, "location", 0, [1, 2, 3], [4, 5, 6])
    state = channel_key_state(obj)[("location", 0)]
    assert isinstance(state, KeyState) and state.shape == (3, len(KEY_COLUMNS))
    np.testing.assert_array_equal(state[:, 0], [1, 2, 3])
    np.testing.assert_array_equal(state["co"], state[:, :2])
    np.testing.assert_array_equal(state["value"], [4, 5, 6])
    np.testing.assert_array_equal(state["type"], [GENERATED] * 3)
    later = state[state[:, 0] > 1]                       # masks keep the names
    assert isinstance(later, KeyState) and later["frame"].tolist() == [2, 3]
    assert state[0]["value"] == 4 and state[0]["handle_left"].shape == (2,)
    assert type(state.sum()) is np.float64 and type(state == state) is np.ndarray
    with pytest.raises(KeyError, match="not a key attribute"):
        state["nope"]
