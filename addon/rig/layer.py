"""The gaze layer: the servo's rotations as an NLA layer over motion that is already there.

A walk keyed by hand or a motion-capture clip stays as it is; what the servo adds goes to
its own action ``"<armature> Gaze"``, played by the NLA track ``"Eye Servo Gaze"`` (one
strip, blend Add by default, or Combine). Muting that track (``track.mute = True``) gives
back the base motion bit for bit; unmuting gives base and gaze together. The base
action's keys are never written.

How Blender stacks it (checked on 4.2, 4.5 and 5.0, identical):

* NLA tracks are evaluated from ``nla_tracks[0]`` (bottom) up; ``nla_tracks.new()``
  appends at the top, ``nla_tracks.new(prev=track)`` just above ``track``. The active
  action (``AnimData.action``) is evaluated *last, on top of every track*, with
  ``action_blend_type`` and ``action_influence``. With the default Replace it hides
  whatever the tracks below did to the channels it animates, so a layer under it could
  not show; in Combine it is blended over them. The active action is evaluated without
  time mapping (its F-Curve extrapolation and Cycles modifiers apply at every frame),
  tracks or not. With nothing playing under it (no track, or all muted) the active
  action gives exactly its own values, in Replace or in Combine.
* How each channel kind blends (Combine, Add, Replace), and the layer values that give the totals
  wanted: ``layer_blend.py``.
* Slots (4.4+): an NLA strip plays one slot of its action, ``NlaStrip.action_slot``;
  ``track.strips.new(name, start, action)`` assigns the action's slot for the ID when it
  has one. An action may have only one layer (``Action.layers.new`` refuses a second
  one, 4.5 and 5.0), so the NLA is the only layering there is.

The arrangement made here (``gaze_layer``): the gaze track is the top NLA track. The base
motion stays the active action; where it animates a channel of the layer it is switched
to Combine (only where that changes nothing: no enabled track under it animates a
channel it animates, influence 1), and for those channels the layer is *below* the base:
a quaternion shows ``gaze @ base`` (the offset on the parent's side), an Euler,
axis-angle or location channel ``base + gaze``. Where the active action does not animate
the channel -- the base pushed down into a track (``push_down_base``), or no motion at
all (the base is then the channel's default value) -- the layer is *above* it:
``base @ gaze``. ``combine_below`` says which, per channel; ``offset_values`` computes
the layer's values from the totals wanted, ``compose_values`` the other way. For
quaternion rigs, ``push_down_base`` and blend Add are exact everywhere; the active
action in Combine moves the base's near-identity quaternions while the layer plays.

The F-Curves of the gaze action are written with ``keys.replace_keys`` and friends, which
work on an ID's current action and slot; ``layer_keys_target`` gives a stand-in ID that
points them at the gaze action and its slot instead.
"""

from contextlib import contextmanager
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

import bpy

from .errors import RigError
from .keys import channel_key_state, fcurves_of, read_keys, remove_keys, replace_keys
from .paths import bone_of
from .layer_blend import BLENDS, DEFAULT_BLEND, CHANNEL_DEFAULTS, check_blend, channel_mode, channel_width, offset_values
from .layer_blend import compose_values  # noqa: F401  (the other way: part of this module's interface)

TRACK_NAME = "Eye Servo Gaze"
ACTION_SUFFIX = " Gaze"
#: Kept on the gaze action: the active action's blend type before the layer was made.
BASE_BLEND_PROPERTY = "eye_servo_base_blend"

class GazeLayer(NamedTuple):
    action: object      # bpy.types.Action "<armature> Gaze"
    track: object       # bpy.types.NlaTrack "Eye Servo Gaze"
    strip: object       # its (single) strip, blend type Combine
    slot: object        # the strip's ActionSlot (4.4+), None on 4.2


class _ActionTarget:
    """Stands in for an ID so that ``keys``' functions read and write ``action``/``slot``.

    ``keys`` looks only at ``id_block.animation_data.action`` and ``.action_slot`` when
    both are set (``ensure_action`` then returns at once).
    """

    def __init__(self, action, slot):
        self.animation_data = SimpleNamespace(action=action, action_slot=slot)
        self.name = action.name


# --------------------------------------------------------------------------- NLA arrangement

def _has_slots(action):
    return hasattr(action, "slots") and hasattr(action, "layers")


def _strip_channels(strip, found):
    if strip.mute:
        return
    if strip.type == "META":
        for inner in strip.strips:
            _strip_channels(inner, found)
        return
    action = strip.action
    if action is None:
        return
    if _has_slots(action):
        slot = strip.action_slot
        fcurves = fcurves_of(_ActionTarget(action, slot)) if slot is not None else None
    else:
        fcurves = action.fcurves
    for fcurve in fcurves or ():
        if not fcurve.mute:
            found.setdefault(fcurve.data_path, strip.name)


def track_channels(anim_data, skip=None):
    """{data_path: strip name} animated by the enabled NLA tracks (but ``skip``)."""
    found = {}
    solo = [t for t in anim_data.nla_tracks if t.is_solo]
    for track in anim_data.nla_tracks:
        if track == skip or track.mute or (solo and not track.is_solo):
            continue
        for strip in track.strips:
            _strip_channels(strip, found)
    return found


def _action_channels(armature):
    """Data paths the active action animates (its assigned slot), muted curves left out."""
    fcurves = fcurves_of(armature)
    out = set()
    for fcurve in fcurves or ():
        if not fcurve.mute and not (fcurve.group is not None and fcurve.group.mute):
            out.add(fcurve.data_path)
    return out


def _find_track(anim_data):
    if anim_data is None:
        return None
    for track in anim_data.nla_tracks:
        if track.name == TRACK_NAME:
            return track
    return None


def _layer_of(track):
    strip = track.strips[0] if len(track.strips) else None
    if strip is None or strip.action is None:
        return None
    return GazeLayer(strip.action, track, strip,
                     strip.action_slot if _has_slots(strip.action) else None)


def _check_arrangement(armature, anim_data, track, switch):
    """Raise if the base motion would change, or the layer not show, once it is made.

    ``switch``: the active action is to go from its blend type to Combine.
    """
    if anim_data.use_tweak_mode:
        raise RigError(f"'{armature.name}' is in NLA tweak mode: leave it (Tab in the NLA editor) "
                       "before putting a gaze layer over its motion")
    solo = [t.name for t in anim_data.nla_tracks if t.is_solo and t != track]
    if solo:
        raise RigError(f"the NLA track '{solo[0]}' of '{armature.name}' is solo: the gaze layer "
                       "would not play; turn solo off")
    others = [t for t in anim_data.nla_tracks if t != track]
    if not anim_data.use_nla and others:
        raise RigError(f"the NLA of '{armature.name}' is off (its tracks are not played): turn it on "
                       "in the NLA editor, or remove the tracks, before putting a gaze layer over its motion")
    if not switch:
        return
    action = anim_data.action
    if anim_data.action_influence != 1.0:
        raise RigError(f"the action '{action.name}' of '{armature.name}' plays with influence "
                       f"{anim_data.action_influence:.2f} and blend {anim_data.action_blend_type.title()}: "
                       "the gaze layer needs it in Combine, which would change its motion; set its "
                       "influence to 1 or its blend to Combine")
    below = track_channels(anim_data, skip=track)
    shared = _action_channels(armature) & set(below)
    if shared:
        path = sorted(shared)[0]
        raise RigError(f"the action '{action.name}' of '{armature.name}' and the NLA strip '{below[path]}' "
                       f"both animate {path}: the gaze layer needs the action in Combine, which would "
                       "add them instead of the action replacing the strip; push the action down "
                       "or mute that track first")


def _new_action(armature):
    action = bpy.data.actions.new(f"{armature.name}{ACTION_SUFFIX}")
    if hasattr(action, "id_root"):
        action.id_root = "OBJECT"            # 4.2 legacy actions (gone in 5.0)
    return action


def _slot_for(action, armature):
    """The gaze action's slot for ``armature`` (4.4+): its own slot, made if missing."""
    if not _has_slots(action):
        return None
    identifier = "OB" + armature.name
    for slot in action.slots:
        if slot.identifier == identifier:
            return slot
    if len(action.slots) == 1 and action.slots[0].target_id_type in ("OBJECT", "UNSPECIFIED"):
        return action.slots[0]
    return action.slots.new(id_type="OBJECT", name=armature.name)


def _setup_strip(strip, slot, blend):
    if strip.blend_type != blend:
        strip.blend_type = blend
    strip.extrapolation = "HOLD"
    strip.use_auto_blend = False
    strip.blend_in = strip.blend_out = 0.0
    strip.use_animated_influence = False
    strip.use_reverse = False
    if slot is not None and strip.action_slot != slot:
        strip.action_slot = slot


def _layer_paths(layer):
    if layer is None:
        return set()
    fcurves = fcurves_of(_ActionTarget(layer.action, layer.slot)) if _has_slots(layer.action) \
        else layer.action.fcurves
    return {fcurve.data_path for fcurve in fcurves or ()}


def gaze_layer(armature, create=True, blend=None, data_paths=()):
    """The armature's gaze layer: ``GazeLayer(action, track, strip, slot)``, or None.

    Without ``create``, finds the track ``"Eye Servo Gaze"`` and its strip (None when
    there is none, or its strip has no action) and changes nothing.

    With ``create``, also makes what is missing and puts it in order: the action
    ``"<armature> Gaze"`` (a slot for the armature on 4.4+), the track as the top NLA
    track (a track left below others is moved up: recreated on top, keeping its mute
    state and action), one strip playing the action with blend ``blend`` (a new layer:
    ``DEFAULT_BLEND``, Add; else the layer's own is kept; see the module notes),
    extrapolation Hold, no blend in/out, influence 1. If the active action (the base
    motion) animates a channel of the layer (``data_paths`` or the layer's curves) it is
    set to blend Combine, so that the layer under it shows (the blend it had is kept on
    the gaze action, ``BASE_BLEND_PROPERTY``, for ``remove_gaze_layer``). Raises RigError,
    changing nothing, when that would change the base motion or the layer would not play:
    tweak mode, a solo track, the NLA off with tracks, a Replace action over tracks that
    animate the same channels or with an influence below 1; or when ``blend`` differs
    from the blend of a layer that already has keys (they would mean something else).
    """
    anim_data = armature.animation_data
    track = _find_track(anim_data)
    if not create:
        return None if track is None else _layer_of(track)
    if blend is not None:
        check_blend(blend)
    if anim_data is None:
        anim_data = armature.animation_data_create()
    layer = None if track is None else _layer_of(track)
    if layer is not None and blend is not None and layer.strip.blend_type != blend \
            and _has_keys(layer.action, layer.slot):
        raise RigError(f"the gaze layer of '{armature.name}' has keys made for blend "
                       f"{layer.strip.blend_type.title()}, not {blend.title()}: clear them first")
    paths = set(data_paths) | _layer_paths(layer)
    switch = anim_data.action is not None and anim_data.action_blend_type != "COMBINE" and \
        bool(paths & _action_channels(armature))
    _check_arrangement(armature, anim_data, track, switch)

    if blend is None:
        blend = layer.strip.blend_type if layer is not None and layer.strip.blend_type in BLENDS \
            else DEFAULT_BLEND
    action = layer.action if layer is not None else _new_action(armature)
    slot = _slot_for(action, armature) if layer is None or layer.slot is None else layer.slot

    if not anim_data.use_nla:
        anim_data.use_nla = True           # no other track: nothing else starts playing
    if switch:
        if BASE_BLEND_PROPERTY not in action:
            action[BASE_BLEND_PROPERTY] = anim_data.action_blend_type
        anim_data.action_blend_type = "COMBINE"

    tracks = anim_data.nla_tracks
    muted = track.mute if track is not None else False
    if track is not None and track != tracks[len(tracks) - 1]:
        tracks.remove(track)
        track = None
    if track is None:
        track = tracks.new()
        track.name = TRACK_NAME
        track.mute = muted
    strip = track.strips[0] if len(track.strips) else None
    if strip is not None and strip.action != action:
        track.strips.remove(strip)
        strip = None
    if strip is None:
        start = int(np.floor(action.frame_range[0])) if _has_keys(action, slot) \
            else bpy.context.scene.frame_current
        strip = track.strips.new(TRACK_NAME, start, action)
    _setup_strip(strip, slot, blend)
    layer = GazeLayer(action, track, strip, slot)
    sync_strip(layer)
    return layer


def push_down_base(armature, scene=None):
    """Move the active action (the base motion) into its own NLA track; returns the track.

    The track (named after the action) goes on top of the existing ones, where the active
    action was evaluated; its strip plays the action at the scene's own frames (scale 1,
    start = action start) over the scene's range and the action's key range together, with
    the action's blend type and Hold extrapolation, so what plays does not change inside that
    range (F-Curve extrapolation and Cycles modifiers included; outside it the ends are
    held). The action and its keys are not touched; ``AnimData.action`` is then empty.
    With the base below it, a gaze layer is above every channel: with blend Add its
    quaternions are exact (``offset_values``) and nothing else is blended at all.
    """
    anim_data = armature.animation_data
    action = anim_data.action if anim_data is not None else None
    if action is None:
        raise RigError(f"'{armature.name}' has no action to push down")
    if anim_data.use_tweak_mode:
        raise RigError(f"'{armature.name}' is in NLA tweak mode: leave it first")
    if anim_data.action_influence != 1.0:
        raise RigError(f"the action '{action.name}' plays with influence {anim_data.action_influence:.2f}: "
                       "a pushed-down strip would play it differently; set its influence to 1")
    layer = gaze_layer(armature, create=False)
    if layer is not None and _has_keys(layer.action, layer.slot):
        raise RigError(f"the gaze layer of '{armature.name}' has keys made over the action as it "
                       "plays now: clear them before pushing the action down")
    scene = scene or bpy.context.scene
    first, last = (float(v) for v in action.frame_range)
    start = float(min(scene.frame_start, np.floor(first)))
    end = float(max(scene.frame_end, np.ceil(last), start + 1.0))
    slot = anim_data.action_slot if _has_slots(action) else None
    blend = anim_data.action_blend_type
    if layer is not None and BASE_BLEND_PROPERTY in layer.action:
        blend = layer.action[BASE_BLEND_PROPERTY]      # as it was before the layer
        del layer.action[BASE_BLEND_PROPERTY]
    track = anim_data.nla_tracks.new()
    track.name = action.name
    anim_data.action = None
    strip = track.strips.new(action.name, int(start), action)
    strip.use_sync_length = False
    strip.scale = 1.0
    strip.repeat = 1.0
    strip.action_frame_end = end
    strip.action_frame_start = start
    strip.frame_start_ui = start
    strip.blend_type = blend
    strip.extrapolation = "HOLD"
    strip.use_auto_blend = False
    strip.blend_in = strip.blend_out = 0.0
    if slot is not None and strip.action_slot != slot:
        strip.action_slot = slot
    if layer is not None:
        gaze_layer(armature, create=True)          # back on top
    return track


def _has_keys(action, slot):
    fcurves = fcurves_of(_ActionTarget(action, slot)) if _has_slots(action) else action.fcurves
    return bool(fcurves) and any(len(f.keyframe_points) for f in fcurves)


def sync_strip(layer):
    """Make the strip play the gaze action's whole key range at its own frames (scale 1)."""
    if not _has_keys(layer.action, layer.slot):
        return
    start, end = (float(v) for v in layer.action.frame_range)
    strip = layer.strip
    strip.scale = 1.0
    strip.repeat = 1.0
    if start > strip.action_frame_end:
        strip.action_frame_end = end
        strip.action_frame_start = start
    else:
        strip.action_frame_start = start
        strip.action_frame_end = end
    strip.frame_start_ui = start


def combine_below(armature, data_paths):
    """Per data path: True when the gaze layer is evaluated *under* the base for it.

    True where the active action animates the channel (the active action is evaluated on
    top of every NLA track), False where it does not (the base, if any, comes from tracks
    below the layer). Raises RigError for a quaternion channel animated both by the active
    action and by a track below: its layer could not be written as one offset.
    """
    anim_data = armature.animation_data
    if anim_data is None:
        return [False] * len(data_paths)
    action_paths = _action_channels(armature) if anim_data.action is not None else set()
    track_paths = track_channels(anim_data, skip=_find_track(anim_data))
    out = []
    for path in data_paths:
        below = path in action_paths
        if below and path in track_paths and channel_mode(path) == "QUATERNION":
            raise RigError(f"{path} is animated both by the action '{anim_data.action.name}' and by the "
                           f"NLA strip '{track_paths[path]}': the gaze layer cannot go between them; "
                           "push the action down or merge the motion into one action")
        out.append(below)
    return out


@contextmanager
def gaze_muted(armature, mute=True):
    """Within the block the gaze track is muted (or unmuted); its state is put back after."""
    track = _find_track(armature.animation_data)
    if track is None:
        yield None
        return
    before = track.mute
    track.mute = mute
    try:
        yield track
    finally:
        track.mute = before


# --------------------------------------------------------------------------- the base motion

def _default(kind, index):
    return CHANNEL_DEFAULTS[kind][index]


def base_channels(armature, data_paths, frames, scene=None, exact=False):
    """The base motion's values of ``data_paths`` at ``frames``: (frames, columns) float64.

    What the layer combines with: the evaluated channels with the gaze track muted, where
    a channel no base animates has its default value (0, or the identity quaternion; the
    static pose the user set shows only while the layer is muted). When the base of every
    channel is the active action alone (influence 1), its F-Curves are evaluated directly
    (``FCurve.evaluate``: the same numbers Blender shows, checked bit for bit); otherwise,
    or with ``exact``, each frame is evaluated with the gaze track muted (the scene's frame
    is put back afterwards).
    """
    frames = np.asarray(frames, dtype=np.float64).ravel()
    kinds = [channel_mode(path) for path in data_paths]
    widths = [channel_width(kind) for kind in kinds]
    out = np.empty((len(frames), sum(widths)))
    column = 0
    defaults = []
    for kind, width in zip(kinds, widths):
        defaults.extend(_default(kind, i) for i in range(width))
    out[:] = np.array(defaults)

    anim_data = armature.animation_data
    if anim_data is None:
        return out
    track_paths = track_channels(anim_data, skip=_find_track(anim_data))
    action_paths = _action_channels(armature) if anim_data.action is not None else set()
    animated = [path in track_paths or path in action_paths for path in data_paths]
    fast = not exact and anim_data.action_influence == 1.0 and \
        not any(path in track_paths for path in data_paths)
    if fast:
        fcurves = fcurves_of(armature)
        for path, width in zip(data_paths, widths):
            if path in action_paths:
                for index in range(width):
                    fcurve = fcurves.find(path, index=index)
                    if fcurve is not None and not fcurve.mute:
                        out[:, column + index] = [fcurve.evaluate(f) for f in frames]
            column += width
        return out

    scene = scene or bpy.context.scene
    original = (scene.frame_current, scene.frame_subframe)
    try:
        with gaze_muted(armature):
            for row, frame in enumerate(frames):
                whole = int(np.floor(frame))
                scene.frame_set(whole, subframe=float(frame - whole))
                evaluated = armature.evaluated_get(bpy.context.evaluated_depsgraph_get())
                column = 0
                for path, width, is_animated in zip(data_paths, widths, animated):
                    if is_animated:
                        out[row, column:column + width] = tuple(evaluated.path_resolve(path))
                    column += width
    finally:
        scene.frame_set(original[0], subframe=original[1])
    return out


def base_pose_at(armature, frame, scene=None, bones=None):
    """{bone: 4x4 armature-space matrix} of the base motion at ``frame`` (gaze track muted).

    Evaluates the scene at ``frame`` with the gaze track muted and leaves the scene there
    (the track's mute state is put back, the pose is not re-evaluated).
    """
    scene = scene or bpy.context.scene
    with gaze_muted(armature):
        whole = int(np.floor(frame))
        scene.frame_set(whole, subframe=float(frame - whole))
        evaluated = armature.evaluated_get(bpy.context.evaluated_depsgraph_get())
        names = bones if bones is not None else [b.name for b in evaluated.pose.bones]
        return {name: np.array(evaluated.pose.bones[name].matrix) for name in names}


# --------------------------------------------------------------------------- keys

def _columns(data_paths, values, frames):
    values = np.atleast_2d(np.asarray(values, dtype=np.float64))
    widths = [channel_width(channel_mode(path)) for path in data_paths]
    if values.shape != (len(frames), sum(widths)):
        raise RigError(f"{values.shape[0]} x {values.shape[1]} values for {len(frames)} frames and "
                       f"{sum(widths)} channel values ({len(data_paths)} channels)")
    return widths, values


def write_layer_keys(armature, data_paths, frames, values, group_names=None,
                     key_type="GENERATED", interpolation="LINEAR", blend=None):
    """Key the layer's ``values`` (frames x columns, as ``offset_values`` gives) in the gaze action.

    One channel block per data path (3 or 4 columns); within [min(frames), max(frames)]
    the layer's keys of those channels are replaced (``keys.replace_keys``: keys outside
    the range keep every bit), grouped by bone (or ``group_names``, one per path). Makes
    the layer if missing and puts it in order (``gaze_layer``, with ``blend``), then fits
    the strip to the action's key range. The base action is not touched. Returns the
    ``GazeLayer``.
    """
    frames = np.asarray(frames, dtype=np.float64).ravel()
    widths, values = _columns(data_paths, values, frames)
    layer = gaze_layer(armature, create=True, blend=blend, data_paths=data_paths)
    target = _ActionTarget(layer.action, layer.slot)
    names = list(group_names) if group_names is not None else [bone_of(p) for p in data_paths]
    column = 0
    for path, width, group in zip(data_paths, widths, names):
        for index in range(width):
            replace_keys(target, path, index, frames, values[:, column], group_name=group,
                         key_type=key_type, interpolation=interpolation)
            column += 1
    sync_strip(layer)
    return layer


def key_totals(armature, data_paths, frames, totals, base=None, group_names=None, previous=None,
               blend=None):
    """Key the gaze layer so that the armature shows ``totals`` at ``frames``.

    ``totals`` (frames x columns) are the channel values wanted (e.g. the servo's), in each
    channel's own mode; ``base`` the base motion's at the same frames (default:
    ``base_channels``). The layer values come from ``offset_values`` with the stacking
    order of ``combine_below`` and the layer's blend (``blend`` for a new layer, default
    ``DEFAULT_BLEND``). Returns (``GazeLayer``, layer values).
    """
    frames = np.asarray(frames, dtype=np.float64).ravel()
    # the arrangement first: it decides the order
    layer = gaze_layer(armature, create=True, blend=blend, data_paths=data_paths)
    if base is None:
        base = base_channels(armature, data_paths, frames)
    modes = [channel_mode(path) for path in data_paths]
    values = offset_values(base, totals, modes, combine_below(armature, data_paths), previous,
                           blend=layer.strip.blend_type)
    layer = write_layer_keys(armature, data_paths, frames, values, group_names)
    return layer, values


def layer_keys_target(layer):
    """A stand-in ID for ``keys``' functions (``replace_keys``, ``remove_keys``,
    ``read_keys``, ``channel_key_state``...) that reads and writes the gaze action and its
    slot, e.g. to key other curves (the image error) into the layer instead of the base."""
    return _ActionTarget(layer.action, layer.slot)


def layer_key_state(armature):
    """``keys.channel_key_state`` of the gaze action ({} without a layer)."""
    layer = gaze_layer(armature, create=False)
    if layer is None:
        return {}
    return channel_key_state(_ActionTarget(layer.action, layer.slot))


def read_layer_keys(armature, data_path, index=0):
    """(frames, values) of one channel of the gaze action (empty arrays if none)."""
    layer = gaze_layer(armature, create=False)
    if layer is None:
        return np.empty(0), np.empty(0)
    return read_keys(_ActionTarget(layer.action, layer.slot), data_path, index)


def remove_layer_keys(armature, data_paths, frame_start, frame_end, only_type="GENERATED"):
    """Remove the layer's keys of ``data_paths`` in [frame_start, frame_end]; returns how many.

    When the gaze action is left without keys the whole layer goes (``remove_gaze_layer``).
    """
    layer = gaze_layer(armature, create=False)
    if layer is None:
        return 0
    target = _ActionTarget(layer.action, layer.slot)
    removed = 0
    for path in data_paths:
        width = 1 if path.startswith("[") else channel_width(channel_mode(path))     # a custom property: one number
        for index in range(width):
            removed += remove_keys(target, path, index, frame_start, frame_end, only_type=only_type)
    if not _has_keys(layer.action, layer.slot):
        remove_gaze_layer(armature)
    else:
        sync_strip(layer)
    return removed


def remove_gaze_layer(armature):
    """Remove the gaze track, and its action if nothing else uses it; give the active action
    back the blend type it had. Returns True if there was a layer."""
    anim_data = armature.animation_data
    track = _find_track(anim_data)
    if track is None:
        return False
    layer = _layer_of(track)
    blend = None
    if layer is not None:
        blend = layer.action.get(BASE_BLEND_PROPERTY)
    anim_data.nla_tracks.remove(track)
    if blend and anim_data.action is not None:
        anim_data.action_blend_type = blend
    if layer is not None and layer.action.users == 0:
        bpy.data.actions.remove(layer.action)
    return True
