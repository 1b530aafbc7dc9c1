"""How the gaze layer's values blend with the base motion's, per channel kind, and the layer values
that give the totals the servo wants (``offset_values``; back: ``compose_values``). ``layer.py`` makes
the NLA track and its strip and writes the keys.

How Blender blends (checked on 4.2, 4.5 and 5.0, identical), per channel kind (influence f; a
channel starts from its default, 0 or the identity quaternion -- axis-angle from (0, 0, 0, 0)):

* Combine: Euler angles, locations and axis-angle (all four numbers) add,
  ``lower + f * upper``; scale multiplies; quaternions compose
  ``normalize(lower) @ pow(normalize(upper), f)`` -- the lower one on the left.
* Add: ``lower + f * upper`` component by component, quaternions too (then normalized).
* Replace: ``lower + f * (upper - lower)`` (quaternions then normalized).
* Combine's quaternion ``pow`` (``pow_qt_fl_normalized``) is done even at influence 1,
  in float32, taking the angle from ``acos(w)``: a rotation within about 1e-3 rad of the
  identity moves by up to 8.5e-4 rad (offsets below ~3e-4 rad vanish). This hits the upper
  quaternion of every Combine blend that has something under it: the gaze offsets with a
  Combine strip, and the base's own quaternions when the base is the active action in
  Combine over an unmuted track. Add has no such step: the layer's quaternions are exact
  to float precision (measured on the CMU clip: chain error 9.6e-6 with Combine, 2.2e-6
  with Add over the active clip, 3e-7 with Add over the clip pushed down; a prototype
  layered servo, gain 10, over frames 200-400 of the clip: image error up to 1.6e-3
  with Combine, 9e-5 with Add). For
  Euler, axis-angle and location channels Add and Combine are the same formula.
"""

import numpy as np

from .errors import RigError
from .quaternions import IDENTITY, conjugate, normalized, one_hemisphere, product

#: The blend of a new layer: Add (exact quaternions; the same as Combine for the rest).
DEFAULT_BLEND = "ADD"

EULER_MODES = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
#: What a channel block is, from its data path's attribute.
_MODE_OF_ATTRIBUTE = {"rotation_quaternion": "QUATERNION", "rotation_axis_angle": "AXIS_ANGLE",
                      "rotation_euler": "EULER", "location": "LOCATION"}
#: The values NLA starts a channel from (what a channel no base animates combines with).
CHANNEL_DEFAULTS = {"QUATERNION": (1.0, 0.0, 0.0, 0.0), "AXIS_ANGLE": (0.0, 0.0, 0.0, 0.0),
             "EULER": (0.0, 0.0, 0.0), "LOCATION": (0.0, 0.0, 0.0)}


# --------------------------------------------------------------------------- channels

def channel_mode(data_path):
    """'QUATERNION', 'AXIS_ANGLE', 'EULER' or 'LOCATION', from a pose channel's data path."""
    attribute = data_path.rsplit(".", 1)[-1]
    mode = _MODE_OF_ATTRIBUTE.get(attribute)
    if mode is None:
        raise RigError(f"the gaze layer keys rotations and locations only, not '{data_path}'")
    return mode


def _kind(mode):
    """Normalize a rotation mode ('ZYX', 'QUATERNION', ...) or channel kind to a channel kind."""
    if mode in EULER_MODES:
        return "EULER"
    if mode in CHANNEL_DEFAULTS:
        return mode
    raise RigError(f"unknown channel mode '{mode}': expected an Euler order, 'QUATERNION', "
                   "'AXIS_ANGLE' or 'LOCATION'")


def channel_width(mode):
    """How many values a channel of this mode has (4 for quaternion and axis-angle, else 3)."""
    return 4 if _kind(mode) in ("QUATERNION", "AXIS_ANGLE") else 3


def _blocks(modes, columns):
    """[(start, stop, kind)] of the channel blocks of a row of ``columns`` values."""
    blocks, start = [], 0
    for mode in modes:
        kind = _kind(mode)
        stop = start + channel_width(kind)
        blocks.append((start, stop, kind))
        start = stop
    if start != columns:
        raise RigError(f"the channel modes give {start} values per frame but the rows have {columns}")
    return blocks


def _per_block(flag, count, name):
    if np.ndim(flag) == 0:
        return [bool(flag)] * count
    flags = [bool(f) for f in flag]
    if len(flags) != count:
        raise RigError(f"{name}: {len(flags)} flags for {count} channels")
    return flags


# --------------------------------------------------------------------------- Euler turns

def _unwrap(angles, previous):
    """Shift (frames, 3) Euler offsets by whole turns: the first row within (-pi, pi] (or
    nearest ``previous``), each next row nearest the one before. A whole turn on one Euler
    angle is the same rotation."""
    angles = angles.copy()
    reference = previous if previous is not None else np.zeros(angles.shape[1])
    two_pi = 2.0 * np.pi
    for row in range(len(angles)):
        angles[row] -= two_pi * np.round((angles[row] - reference) / two_pi)
        reference = angles[row]
    return angles


# --------------------------------------------------------------------------- offsets

_IDENTITY = IDENTITY
BLENDS = ("COMBINE", "ADD")


def check_blend(blend):
    if blend not in BLENDS:
        raise RigError(f"the gaze layer blends with 'COMBINE' or 'ADD', not {blend!r}")


def offset_values(base, total, modes, layer_below=True, previous=None, blend=DEFAULT_BLEND):
    """The gaze layer's channel values that, blended with ``base``, give ``total``.

    ``base`` and ``total`` are (frames, columns) arrays (or one row): consecutive channel
    blocks, one per entry of ``modes`` (a bone's rotation mode -- any Euler order,
    'QUATERNION', 'AXIS_ANGLE' -- or 'LOCATION'), 3 or 4 values each; ``base`` as the
    F-Curves give it (``base_channels``). ``layer_below`` (one flag, or one per block; see
    ``combine_below``) says whether the layer is evaluated under the base (the base is the
    active action) or over it; ``blend`` is the strip's blend type. Both matter for
    quaternions only. ``previous`` (one row of earlier layer values) keeps the new ones
    continuous with it.

    * Euler and location: ``total - base`` (Combine and Add both add them); Euler offsets
      are moved by whole turns so the first row is within (-pi, pi] (or nearest
      ``previous``) and every next one nearest the row before (the same rotations, keys
      that do not jump);
    * axis-angle: both add the four numbers, so ``total - base``, after turning ``total``
      into its equal (-angle, -axis) when its axis points away from ``base``'s;
    * quaternion, Combine: the rotation offset ``total @ base^-1`` (layer below) or
      ``base^-1 @ total`` (above), kept in one hemisphere from frame to frame;
    * quaternion, Add: ``total @ base^-1 - (1, 0, 0, 0)`` (below: Add starts from the
      identity), or ``total - base`` with ``total`` in ``base``'s hemisphere (above); Blender
      normalizes the sum. Exact to float precision, where Combine's offset goes through
      Blender's float32 ``pow_qt_fl_normalized`` (angle from ``acos(w)``), which loses
      offsets below about 1e-3 rad (error up to 8.5e-4 rad, measured).
    """
    check_blend(blend)
    one = np.ndim(total) == 1
    base = np.atleast_2d(np.asarray(base, dtype=np.float64))
    total = np.atleast_2d(np.asarray(total, dtype=np.float64))
    if base.shape != total.shape:
        raise RigError(f"base {base.shape} and total {total.shape} channel rows differ in shape")
    if not (np.all(np.isfinite(base)) and np.all(np.isfinite(total))):
        raise RigError("channel values must be finite numbers (no NaN or infinity)")
    blocks = _blocks(modes, total.shape[1])
    below = _per_block(layer_below, len(blocks), "layer_below")
    prior = None if previous is None else np.asarray(previous, dtype=np.float64).ravel()
    out = np.empty_like(total)
    for (start, stop, kind), is_below in zip(blocks, below):
        b, t = base[:, start:stop], total[:, start:stop]
        p = None if prior is None else prior[start:stop]
        if kind == "QUATERNION":
            nb, t = normalized(b), normalized(t)
            if blend == "ADD" and not is_below:
                t = np.where(np.sum(t * b, axis=1, keepdims=True) < 0.0, -t, t)
                out[:, start:stop] = t - b
                continue
            layer = product(t, conjugate(nb)) if is_below else product(conjugate(nb), t)
            if blend == "ADD":
                out[:, start:stop] = one_hemisphere(layer, None if p is None else p + _IDENTITY) - _IDENTITY
            else:
                out[:, start:stop] = one_hemisphere(layer, p)
        elif kind == "AXIS_ANGLE":
            t = t.copy()
            away = np.sum(t[:, 1:] * b[:, 1:], axis=1) < 0.0
            t[away] = -t[away]
            out[:, start:stop] = t - b
        elif kind == "EULER":
            out[:, start:stop] = _unwrap(t - b, p)
        else:
            out[:, start:stop] = t - b
    return out[0] if one else out


def compose_values(base, layer, modes, layer_below=True, blend=DEFAULT_BLEND):
    """What Blender shows for ``base`` blended with ``layer`` (influence 1, float64): the
    inverse of ``offset_values``. Same shapes and arguments."""
    check_blend(blend)
    base = np.asarray(base, dtype=np.float64)
    layer = np.asarray(layer, dtype=np.float64)
    one = base.ndim == 1
    base, layer = np.atleast_2d(base), np.atleast_2d(layer)
    if base.shape != layer.shape:
        raise RigError(f"base {base.shape} and layer {layer.shape} channel rows differ in shape")
    blocks = _blocks(modes, base.shape[1])
    below = _per_block(layer_below, len(blocks), "layer_below")
    out = np.empty_like(base)
    for (start, stop, kind), is_below in zip(blocks, below):
        b, g = base[:, start:stop], layer[:, start:stop]
        if kind == "QUATERNION":
            if blend == "ADD":
                out[:, start:stop] = product(normalized(_IDENTITY + g), normalized(b)) if is_below \
                    else normalized(b + g)
            else:
                b, g = normalized(b), normalized(g)
                out[:, start:stop] = product(g, b) if is_below else product(b, g)
        else:
            out[:, start:stop] = b + g
    return out[0] if one else out
