"""F-Curve keys in bulk, the same on Blender 4.2 LTS, 4.5 LTS and 5.0.

The rig layer writes what the servo computed as keys of an ID's (usually an armature
object's) action, and reads keys back. Everything here goes through ``foreach_get`` /
``foreach_set`` on whole channels, never key by key, and touches only the keys it is asked
to: a range of one channel is replaced (``replace_keys``) or cleared (``remove_keys``), and
every other key, of that channel or any other, keeps every attribute bit for bit (frame,
value, handles, handle types, interpolation, easing, keyframe type, selection...). Keys the
servo writes are of keyframe type ``'GENERATED'`` so users can tell them apart.

Where the F-Curves live depends on the version; the difference is detected by feature,
not by version number:

* 4.2: legacy actions, ``AnimData.action`` and ``Action.fcurves`` / ``Action.groups``.
* 4.4+ (4.5): slotted actions. The ID animates ``AnimData.action`` through
  ``AnimData.action_slot``; the curves are in the channelbag of that slot on the first
  keyframe strip: ``action.layers[0].strips[0].channelbag(slot, ensure=True).fcurves``.
  ``Action.fcurves`` still exists but is a slot-unaware proxy for the first slot, so it is
  not used. ``ActionChannelbagFCurves.new(data_path, index=)`` has no group argument:
  the group is found or made in ``channelbag.groups`` and set on ``FCurve.group``.
* 5.0: ``Action.fcurves``/``groups``/``id_root`` are gone; channelbags only, and
  ``ActionChannelbagFCurves.new(data_path, index=, group_name=)`` makes the group.
"""

import math

import numpy as np

import bpy

from .errors import RigError

# Blender's own lookups where it has them (imported with the add-on: Blender writes no bytecode, a first
# bake would compile them): the channelbag of a slot from 4.4 (4.5 has it), made when missing from 5.0
try:
    from bpy_extras.anim_utils import action_get_channelbag_for_slot
except ImportError:
    action_get_channelbag_for_slot = None
try:
    from bpy_extras.anim_utils import action_ensure_channelbag_for_slot
except ImportError:
    action_ensure_channelbag_for_slot = None

#: Keys closer than this (in frames) to the ends of a range count as inside it.
FRAME_TOLERANCE = 1e-3

#: Per-key attributes, as (name, numpy dtype, components). Enum attributes are stored as
#: their RNA integer values (what ``foreach_get`` returns for an enum).
KEY_ATTRIBUTES = (
    ("co", np.float32, 2),
    ("handle_left", np.float32, 2),
    ("handle_right", np.float32, 2),
    ("interpolation", np.int32, 1),
    ("easing", np.int32, 1),
    ("type", np.int32, 1),
    ("handle_left_type", np.int32, 1),
    ("handle_right_type", np.int32, 1),
    ("back", np.float32, 1),
    ("amplitude", np.float32, 1),
    ("period", np.float32, 1),
    ("select_control_point", np.bool_, 1),
    ("select_left_handle", np.bool_, 1),
    ("select_right_handle", np.bool_, 1),
)

#: The columns of a key state (``fcurve_key_state``, ``channel_key_state``): one row per
#: key, float64. Every stored value converts exactly (float32 numbers, enum integers,
#: booleans as 0/1), so two states are equal exactly when the keys are bit for bit equal.
KEY_COLUMNS = (
    "frame", "value", "handle_left_frame", "handle_left_value",
    "handle_right_frame", "handle_right_value",
    "interpolation", "easing", "type", "handle_left_type", "handle_right_type",
    "back", "amplitude", "period",
    "select_control_point", "select_left_handle", "select_right_handle",
)


def _field_columns():
    fields, column = {}, 0
    for name, _, n in KEY_ATTRIBUTES:
        fields[name] = slice(column, column + n) if n > 1 else column
        column += n
    assert column == len(KEY_COLUMNS)
    for i, name in enumerate(KEY_COLUMNS):
        fields.setdefault(name, i)
    return fields


_FIELDS = _field_columns()


class KeyState(np.ndarray):
    """A key state: a plain (keys, ``KEY_COLUMNS``) float64 array that also takes names.

    ``state[:, 0]`` are the frames; ``state["co"]`` (keys x 2), ``state["type"]``,
    ``state["frame"]``... name the columns like the Keyframe attributes (or
    ``KEY_COLUMNS``), on the whole state or on one row. Any other indexing is numpy's
    (and keeps the names); arithmetic and reductions give plain arrays and scalars.
    """

    def __getitem__(self, key):
        if isinstance(key, str):
            try:
                column = _FIELDS[key]
            except KeyError:
                raise KeyError(f"{key!r} is not a key attribute; expected one of "
                               + ", ".join(_FIELDS)) from None
            value = np.asarray(self)[..., column]
            return value[()] if value.ndim == 0 else value
        return super().__getitem__(key)

    def __array_wrap__(self, array, context=None, return_scalar=False):
        # Results of arithmetic and reductions are plain arrays or scalars.
        array = np.asarray(array)
        return array[()] if array.ndim == 0 else array


# What a new generated key gets besides its frame, value, type and interpolation: the
# values ``keyframe_insert`` gives a key (Blender's BezTriple defaults); not selected, so
# the user's selection is left alone.
_NEW_KEY_DEFAULTS = {
    "easing": "AUTO",
    "handle_left_type": "AUTO_CLAMPED",
    "handle_right_type": "AUTO_CLAMPED",
    "back": 1.70158,
    "amplitude": 0.8,
    "period": 4.1,
    "select_control_point": False,
    "select_left_handle": False,
    "select_right_handle": False,
}

_DTYPES = {name: dtype for name, dtype, _ in KEY_ATTRIBUTES}
_ENUM_CACHE = {}


def _enum_value(attribute, identifier):
    """The RNA integer of a Keyframe enum item, e.g. ('type', 'GENERATED') -> 5."""
    key = (attribute, identifier)
    value = _ENUM_CACHE.get(key)
    if value is None:
        items = bpy.types.Keyframe.bl_rna.properties[attribute].enum_items
        item = items.get(identifier)
        if item is None:
            raise RigError(f"{identifier!r} is not a keyframe {attribute}; expected one of "
                           + ", ".join(i.identifier for i in items))
        value = _ENUM_CACHE[key] = item.value
    return value


# --------------------------------------------------------------------------- action + slot

def _has_slots(action):
    """True for slotted (layered) actions, Blender 4.4+."""
    return hasattr(action, "slots") and hasattr(action, "layers")


def _find_slot_for(id_block, anim_data, action):
    """A slot of ``action`` the ID should use when none is assigned, or None to make one.

    Like Blender's keyframing: the slot the ID last used (``last_slot_identifier``), else
    an unused slot named after the ID, else the action's only slot if it was never used.
    """
    suitable = list(anim_data.action_suitable_slots)
    last = anim_data.last_slot_identifier
    if last:
        for slot in suitable:
            if slot.identifier == last:
                return slot
    for slot in suitable:
        if slot.name_display == id_block.name and not slot.users():
            return slot
    if len(action.slots) == 1 and suitable and not suitable[0].users() \
            and suitable[0].target_id_type == "UNSPECIFIED":
        return suitable[0]
    return None


def ensure_action(id_block, name=None):
    """The action animating ``id_block`` (an Object, usually), made and assigned if missing.

    Creates the animation data and an action named ``name`` (default: ``"<name>Action"``,
    as Blender does) when there is none. On 4.4+ also makes sure a slot is assigned: the
    slot the ID last used, an unused one named after it, or a new slot
    ``action.slots.new(id_type=..., name=id_block.name)``; then ``AnimData.action_slot``
    is set to it. An existing action is kept (``name`` is then ignored).
    """
    anim_data = id_block.animation_data or id_block.animation_data_create()
    action = anim_data.action
    if action is None:
        action = bpy.data.actions.new(name or f"{id_block.name}Action")
        anim_data.action = action
    if _has_slots(action) and anim_data.action_slot is None:
        slot = _find_slot_for(id_block, anim_data, action)
        if slot is None:
            slot = action.slots.new(id_type=id_block.id_type, name=id_block.name)
        anim_data.action_slot = slot
    return action


def _channelbag(action, slot, create):
    """The channelbag of ``slot`` in ``action`` (4.4+), made on the first strip if asked."""
    if action_get_channelbag_for_slot is not None:
        bag = action_get_channelbag_for_slot(action, slot)
    else:
        bag = next((strip.channelbag(slot) for layer in action.layers for strip in layer.strips
                    if strip.type == "KEYFRAME" and strip.channelbag(slot) is not None), None)
    if bag is not None or not create:
        return bag
    if action_ensure_channelbag_for_slot is not None:
        return action_ensure_channelbag_for_slot(action, slot)
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


def _container(id_block, create):
    """What holds the F-Curves (and groups): the legacy action, or the slot's channelbag."""
    if create:
        action = ensure_action(id_block)
    else:
        anim_data = id_block.animation_data
        action = anim_data.action if anim_data is not None else None
        if action is None:
            return None
    if not _has_slots(action):
        return action
    slot = id_block.animation_data.action_slot
    if slot is None:
        return None
    return _channelbag(action, slot, create)


def fcurves_of(id_block):
    """The F-Curve collection of the ID's current action and slot, or None.

    None when there is no action, or (4.4+) no slot assigned or no channelbag for it yet.
    Read-only: nothing is created (``ensure_fcurve`` creates).
    """
    container = _container(id_block, create=False)
    return None if container is None else container.fcurves


def find_fcurve(id_block, data_path, index=0):
    """The F-Curve animating ``data_path[index]`` on the ID's action and slot, or None."""
    fcurves = fcurves_of(id_block)
    return None if fcurves is None else fcurves.find(data_path, index=index)


def _group(container, name):
    """The channel group ``name`` of a channelbag (4.4+), made if missing."""
    for group in container.groups:
        if group.name == name:
            return group
    return container.groups.new(name)


def ensure_fcurve(id_block, data_path, index=0, group_name=None):
    """The F-Curve of ``data_path[index]``, made (with action, slot and group) if missing.

    ``group_name`` (e.g. the bone's name, as Blender groups bone channels) is used only
    when the curve is created; an existing curve keeps its group.
    """
    return _ensure_fcurve_in(_container(id_block, create=True), data_path, index, group_name)


_NEW_TAKES_GROUP = {}


def _ensure_fcurve_in(container, data_path, index, group_name):
    """``ensure_fcurve`` in a container of ``_container``."""
    fcurves = container.fcurves
    fcurve = fcurves.find(data_path, index=index)
    if fcurve is not None:
        return fcurve
    if isinstance(container, bpy.types.Action):       # 4.2 legacy Action
        return fcurves.new(data_path, index=index, action_group=group_name or "")
    if not group_name:
        return fcurves.new(data_path, index=index)
    takes_group = _NEW_TAKES_GROUP.get("new")
    if takes_group is None:
        takes_group = _NEW_TAKES_GROUP["new"] = "group_name" in fcurves.bl_rna.functions["new"].parameters
    if takes_group:                                   # 5.0
        return fcurves.new(data_path, index=index, group_name=group_name)
    fcurve = fcurves.new(data_path, index=index)      # 4.4 / 4.5
    fcurve.group = _group(container, group_name)
    return fcurve


# --------------------------------------------------------------------------- bulk points

def _read_points(points):
    """Every attribute of every key point, as {name: flat numpy array}."""
    count = len(points)
    arrays = {}
    for name, dtype, n in KEY_ATTRIBUTES:
        array = np.empty(count * n, dtype=dtype)
        if count:
            points.foreach_get(name, array)
        arrays[name] = array
    return arrays


#: What ``keyframe_points.add`` gives every new key, whatever the user's preferences (Blender's
#: ``ED_keyframes_add``): Bezier, auto-clamped handles, keyframe type 'KEYFRAME', easing 'AUTO'.
#: Writing an enum through ``foreach_set`` costs about 9 us per 250 keys, so a new curve skips
#: the attributes that already have their value, and its handles (``fcurve.update()`` sets
#: automatic handles).
_ADDED_DEFAULTS = {"interpolation": "BEZIER", "type": "KEYFRAME", "easing": "AUTO",
                   "handle_left_type": "AUTO_CLAMPED", "handle_right_type": "AUTO_CLAMPED"}


def _is_added_default(name, values):
    if name in ("handle_left", "handle_right"):
        return True
    default = _ADDED_DEFAULTS.get(name)
    return default is not None and bool(np.all(values == _enum_value(name, default)))


def _write_points(fcurve, arrays, count, kept_rows=None, kept_handles=None, written=None):
    """Make ``fcurve``'s keys exactly ``arrays`` (``count`` keys, sorted by frame).

    ``fcurve.update()`` then sorts and recomputes automatic handles; the handles of the
    rows ``kept_rows`` (keys that were there before) are put back to ``kept_handles``
    afterwards so they stay bit for bit as they were. ``written``: the attributes that differ
    from what ``keyframe_points.add`` gives (found here when not given), for keys all new.
    """
    points = fcurve.keyframe_points
    points.clear()
    if count:
        points.add(count)
        if kept_rows is None or not len(kept_rows):
            if written is None:
                written = [name for name, _, _ in KEY_ATTRIBUTES if not _is_added_default(name, arrays[name])]
        else:
            written = [name for name, _, _ in KEY_ATTRIBUTES]
        for name in written:
            points.foreach_set(name, arrays[name])
    fcurve.update()
    if count and kept_rows is not None and len(kept_rows):
        for name in ("handle_left", "handle_right"):
            handles = np.empty(2 * count, dtype=np.float32)
            points.foreach_get(name, handles)
            handles = handles.reshape(count, 2)
            handles[kept_rows] = kept_handles[name]
            points.foreach_set(name, handles.ravel())


def _in_range(frames, lo, hi):
    return (frames >= lo - FRAME_TOLERANCE) & (frames <= hi + FRAME_TOLERANCE)


def _rewrite(fcurve, old, keep, new=None, new_count=0):
    """Write the old keys of mask ``keep`` plus the ``new`` ones, sorted by frame.

    When the old keys are sorted (as Blender keeps them) and the dropped ones are one run,
    the new keys go in their place by slicing; otherwise by a stable sort on the frame.
    """
    old_count = len(keep)
    dropped = np.flatnonzero(~keep)
    old_frames = old["co"][0::2]
    if len(dropped) and dropped[-1] - dropped[0] + 1 == len(dropped) \
            and np.all(old_frames[1:] >= old_frames[:-1]):
        start, stop = int(dropped[0]), int(dropped[-1]) + 1
        arrays = {}
        for name, _, n in KEY_ATTRIBUTES:
            pieces = [old[name][:start * n], old[name][stop * n:]]
            if new is not None:
                pieces.insert(1, new[name])
            arrays[name] = np.concatenate(pieces)
        count = old_count - (stop - start) + new_count
        kept_rows = np.r_[0:start, start + new_count:count]
        kept_handles = {name: np.concatenate([old[name][:start * 2], old[name][stop * 2:]])
                        .reshape(-1, 2) for name in ("handle_left", "handle_right")}
    else:
        kept_count = int(keep.sum())
        parts = {}
        for name, _, n in KEY_ATTRIBUTES:
            kept = old[name].reshape(-1, n)[keep]
            parts[name] = kept if new is None else \
                np.concatenate([kept, new[name].reshape(-1, n)])
        count = len(parts["co"])
        order = np.argsort(parts["co"][:, 0], kind="stable")
        arrays = {name: value[order].ravel() for name, value in parts.items()}
        kept_rows = np.flatnonzero(order < kept_count)         # where the old keys went
        kept_handles = {name: parts[name][order[kept_rows]]
                        for name in ("handle_left", "handle_right")}
    _write_points(fcurve, arrays, count, kept_rows, kept_handles)


_NEW_KEY_CACHE = {}


def _new_key_constants(count, type_value, interpolation_value):
    """(read-only arrays of the constant attributes of ``count`` new keys, the attributes a curve of
    only such keys writes, and the values it writes for them but co), cached."""
    key = (count, type_value, interpolation_value)
    constants = _NEW_KEY_CACHE.get(key)
    if constants is None:
        if len(_NEW_KEY_CACHE) > 16:
            _NEW_KEY_CACHE.clear()
        constants = {"interpolation": np.full(count, interpolation_value, np.int32),
                     "type": np.full(count, type_value, np.int32)}
        for name, default in _NEW_KEY_DEFAULTS.items():
            if isinstance(default, str):
                default = _enum_value(name, default)
            constants[name] = np.full(count, default, _DTYPES[name])
        for array in constants.values():
            array.flags.writeable = False
        # what a curve of only these keys must write after ``keyframe_points.add``: co, and the
        # constants that are not what ``add`` gives; enums as lists (``foreach_set`` takes a list
        # of ints about three times faster than an int32 array there)
        written = ["co"] + [name for name, _, _ in KEY_ATTRIBUTES
                            if name in constants and not _is_added_default(name, constants[name])]
        fresh = {name: constants[name].tolist() if constants[name].dtype == np.int32 else constants[name]
                 for name in written[1:]}
        constants = _NEW_KEY_CACHE[key] = (constants, written, fresh)
    return constants


def _as_keys(frames, values):
    frames = np.asarray(frames, dtype=np.float64).ravel()
    values = np.asarray(values, dtype=np.float64).ravel()
    if frames.shape != values.shape:
        raise RigError(f"{len(frames)} frames but {len(values)} values: one value per frame")
    if not math.isfinite(float(frames.sum()) + float(values.sum())):
        raise RigError("frames and values must be finite numbers (no NaN or infinity)")
    if len(frames) > 1:
        steps = np.diff(frames)
        if float(steps.min()) <= FRAME_TOLERANCE:        # unsorted, or two keys at one frame
            order = np.argsort(frames, kind="stable")
            frames, values = frames[order], values[order]
            if float(np.diff(frames).min()) <= FRAME_TOLERANCE:
                raise RigError("two keys at the same frame: give each frame once")
    return frames, values


def replace_keys(id_block, data_path, index, frames, values, group_name=None,
                 key_type="GENERATED", interpolation="LINEAR"):
    """Replace the keys of ``data_path[index]`` within [min(frames), max(frames)] by new ones.

    Keys of that channel whose frame lies in the range (inclusive, ``FRAME_TOLERANCE``) are
    dropped and one key per (frame, value) is written, of keyframe type ``key_type`` and
    interpolation ``interpolation``, with auto-clamped handles, not selected. Every key
    outside the range keeps all its attributes exactly (its handles too, even when its
    automatic handles would have been recomputed against its new neighbours). The action,
    slot, F-Curve and group (``group_name``, for a new curve) are created when missing.
    Written in bulk; ``fcurve.update()`` is called. Returns the F-Curve.
    """
    return replace_channel_keys(id_block, [(data_path, index, values, group_name)], frames, key_type, interpolation)[0]


def replace_channel_keys(id_block, channels, frames, key_type="GENERATED", interpolation="LINEAR"):
    """``replace_keys`` for several channels of one ID keyed on the same ``frames``: ``channels``
    holds (data_path, index, values, group_name) tuples. The action, slot and channelbag are
    found (or made) once. Returns the F-Curves."""
    checked = [(data_path, index, *_as_keys(frames, values), group_name)      # all checked before any is written
               for data_path, index, values, group_name in channels]
    type_value = _enum_value("type", key_type)
    interpolation_value = _enum_value("interpolation", interpolation)
    container = _container(id_block, create=True)
    written_curves = []
    for data_path, index, frames_now, values, group_name in checked:
        fcurve = _ensure_fcurve_in(container, data_path, index, group_name)
        if len(frames_now):
            _replace_points(fcurve, frames_now, values, type_value, interpolation_value)
        written_curves.append(fcurve)
    return written_curves


def _replace_points(fcurve, frames, values, type_value, interpolation_value):
    """``replace_keys`` on one F-Curve, the frames and values checked (``_as_keys``)."""
    count = len(frames)
    co = np.empty(2 * count, dtype=np.float32)
    co[0::2], co[1::2] = frames, values
    constants, written, fresh = _new_key_constants(count, type_value, interpolation_value)
    points = fcurve.keyframe_points
    if len(points):
        # Read the frames first: when every old key is in the range (re-generating the
        # same range), nothing else needs reading.
        co_old = np.empty(2 * len(points), dtype=np.float32)
        points.foreach_get("co", co_old)
        keep = ~_in_range(co_old[0::2], frames[0], frames[-1])
        if keep.any():
            new = dict(constants)
            new.update(co=co, handle_left=co, handle_right=co)         # handles: set by update()
            _rewrite(fcurve, _read_points(points), keep, new, count)
            return
    _write_points(fcurve, dict(fresh, co=co), count, written=written)


def remove_keys(id_block, data_path, index, frame_start, frame_end, only_type="GENERATED",
                drop_empty=True):
    """Remove the keys of ``data_path[index]`` in [frame_start, frame_end]; returns how many.

    Only keys of keyframe type ``only_type`` are removed (all keys in the range if None);
    every other key keeps all its attributes exactly. When ``drop_empty`` and the curve has
    no key left after removing some, the F-Curve itself is removed, and its group too if
    that leaves the group empty (as channelbags do by themselves on 4.4+).
    """
    container = _container(id_block, create=False)
    fcurve = None if container is None else container.fcurves.find(data_path, index=index)
    if fcurve is None or len(fcurve.keyframe_points) == 0:
        return 0
    points = fcurve.keyframe_points
    co = np.empty(2 * len(points), dtype=np.float32)
    points.foreach_get("co", co)
    lo, hi = sorted((float(frame_start), float(frame_end)))
    remove = _in_range(co[0::2], lo, hi)
    if only_type is not None:
        types = np.empty(len(points), dtype=np.int32)
        points.foreach_get("type", types)
        remove &= types == _enum_value("type", only_type)
    removed = int(remove.sum())
    if removed == 0:
        return 0
    if removed == len(remove) and drop_empty:
        group = fcurve.group
        container.fcurves.remove(fcurve)
        # A channelbag (4.4+) drops a group left empty; a legacy action (4.2) keeps it.
        if isinstance(container, bpy.types.Action) and group is not None \
                and len(group.channels) == 0:
            container.groups.remove(group)
        return removed
    _rewrite(fcurve, _read_points(points), ~remove)
    return removed


def read_keys(id_block, data_path, index=0):
    """(frames, values) of the keys of ``data_path[index]``, float64 arrays (empty if none)."""
    fcurve = find_fcurve(id_block, data_path, index)
    if fcurve is None or len(fcurve.keyframe_points) == 0:
        return np.empty(0), np.empty(0)
    co = np.empty(2 * len(fcurve.keyframe_points), dtype=np.float32)
    fcurve.keyframe_points.foreach_get("co", co)
    co = co.astype(np.float64).reshape(-1, 2)
    return co[:, 0].copy(), co[:, 1].copy()


def fcurve_key_state(fcurve):
    """Every attribute of every key of one F-Curve: a ``KeyState``, (keys, 17) float64.

    Column 0 is the frame and 1 the value (see ``KEY_COLUMNS``); enum attributes are their
    RNA integers (``Keyframe.bl_rna.properties[name].enum_items[identifier].value``).
    """
    arrays = _read_points(fcurve.keyframe_points)
    count = len(fcurve.keyframe_points)
    state = np.concatenate([arrays[name].reshape(count, n).astype(np.float64)
                            for name, _, n in KEY_ATTRIBUTES], axis=1)
    return state.view(KeyState)


def channel_key_state(id_block):
    """{(data_path, index): ``fcurve_key_state``} of every F-Curve of the ID's action/slot.

    Meant for comparing before and after: ``np.array_equal(a, b)`` for a channel means its
    keys are bit for bit the same. Empty dict without animation.
    """
    fcurves = fcurves_of(id_block)
    if fcurves is None:
        return {}
    return {(fcurve.data_path, fcurve.array_index): fcurve_key_state(fcurve)
            for fcurve in fcurves}
