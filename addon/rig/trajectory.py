"""Objects' world matrices over a frame range from their own F-Curves, without changing frame.

A bake on the chain's own kinematics (``ChainModel``) still needs, every frame, where the
targets are. When a target moves only by its own action (no constraint, driver, NLA strip or
physics), its world matrix at frame f is W0 B(f), with B(f) the basis T(location) R(rotation)
S(scale) (delta transforms included, as Blender composes them) from its F-Curves at f and
W0 = world B^-1 at the current frame, constant. Under a parent (parent type Object) that itself
moves so, it is W_parent(f) P B(f), P the object's parent inverse, as Blender solves parenting,
the parent's W_parent(f) found the same way (a parent chain of any depth). ``Trajectory`` then
gives every frame's world matrix, and the bake need not call ``scene.frame_set`` per frame.

``unsupported`` says why an object's motion cannot be computed that way (the caller then
changes frame, the exact path); ``Trajectory.build`` also checks its result against the
depsgraph at the current frame and refuses if they differ.
"""

import math
import os
import sys

import bpy
import numpy as np
from mathutils import Euler, Matrix, Quaternion

from .keys import fcurves_of
from .kinematics import affine_inverse

#: The transform channels of an object and their default values.
TRANSFORM_PATHS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale",
                   "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale",
                   "rotation_mode")

#: Largest difference (metres, or matrix entries) allowed between the computed and the evaluated
#: world matrix at the current frame (Blender evaluates in single precision).
CHECK_TOLERANCE = 1e-4


#: The add-on's ``addon`` folder: handlers defined in its files are its own (whatever the package is called).
OWN_FOLDER = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))


def _is_own(handler):
    module = sys.modules.get(getattr(handler, "__module__", None) or "")
    path = getattr(module, "__file__", None)
    return bool(path) and os.path.realpath(path).startswith(OWN_FOLDER + os.sep)


def foreign_frame_handlers():
    """Frame-change and depsgraph handlers of other add-ons or scripts: they may move anything on a frame change."""
    handlers = bpy.app.handlers
    lists = (handlers.frame_change_pre, handlers.frame_change_post,
             handlers.depsgraph_update_pre, handlers.depsgraph_update_post)
    return [getattr(h, "__name__", repr(h)) for items in lists for h in items if not _is_own(h)]


def animation_reason(obj):
    """Why ``obj``'s animation is more than its own action at full influence (drivers, NLA strips,
    a blended action), or None."""
    anim = obj.animation_data
    if anim is None:
        return None
    if len(anim.drivers):
        return "has drivers"
    if any(len(track.strips) and not track.mute for track in anim.nla_tracks):
        return "has NLA strips"
    if anim.action is not None and (anim.action_influence != 1.0 or anim.action_blend_type != "REPLACE"
                                    or getattr(anim, "use_tweak_mode", False)):
        return "blends its action"
    return None


def _parent_reason(obj):
    """Why ``obj``'s parenting may move it otherwise than by its parent's object transform, or None."""
    parent = obj.parent
    if parent is None:
        return None
    if obj.parent_type != "OBJECT":
        return f"'{obj.name}' is parented to a {obj.parent_type.lower()} of '{parent.name}'"
    if parent.type == "CURVE" and parent.data.use_path:
        return f"'{obj.name}' follows the path of '{parent.name}'"
    return None


def _is_static(obj, seen):
    """True when nothing in ``obj``'s own transform or its parents' changes with the frame."""
    while obj is not None:
        if obj.name_full in seen:
            return True
        seen.add(obj.name_full)
        if any(not c.mute for c in obj.constraints):
            return False
        if obj.rigid_body is not None or animation_reason(obj) or _parent_reason(obj):
            return False
        if any(f.data_path in TRANSFORM_PATHS for f in fcurves_of(obj) or ()):
            return False
        obj = obj.parent
    return True


def unsupported(obj):
    """None when ``obj``'s world matrix follows from its own F-Curves alone, else why not."""
    if any(not c.mute for c in obj.constraints):
        return f"'{obj.name}' has constraints"
    if obj.rigid_body is not None:
        return f"'{obj.name}' is a rigid body"
    reason = animation_reason(obj) or _parent_reason(obj)
    if reason:
        return reason if reason.startswith("'") else f"'{obj.name}' {reason}"
    if any(f.data_path == "rotation_mode" for f in fcurves_of(obj) or ()):
        return f"'{obj.name}' has its rotation mode keyed"
    if moving_parent(obj) is not None:
        reason = unsupported(obj.parent)          # a parent moved by its own F-Curves is composed
        if reason:
            return f"the parent of '{obj.name}' moves otherwise than by its own F-Curves: {reason}"
    return None


def moving_parent(obj):
    """``obj``'s parent when anything in its transform or its own parents' changes with the frame, else None."""
    parent = obj.parent
    return parent if parent is not None and not _is_static(parent, set()) else None


def _channel(obj, curves, path, width, frames):
    """(values (frames, width), animated) of one transform channel: its F-Curves where it has some, else its value
    (then a read-only view of it, repeated)."""
    value = np.array(getattr(obj, path), dtype=float).reshape(width)
    driving = [(index, fcurve) for index, fcurve in ((index, curves.get((path, index))) for index in range(width))
               if fcurve is not None and not fcurve.mute and not (fcurve.group is not None and fcurve.group.mute)]
    if not driving:
        return np.broadcast_to(value, (len(frames), width)), False
    values = np.tile(value, (len(frames), 1))
    for index, fcurve in driving:
        values[:, index] = list(map(fcurve.evaluate, frames))
    return values, True


def _rotation_matrix(mode, euler, quaternion, axis_angle):
    """Blender's rotation matrix of an object's rotation channels in ``mode`` (quaternions normalized)."""
    if mode == "QUATERNION":
        return Quaternion(quaternion).normalized().to_matrix()
    if mode == "AXIS_ANGLE":
        angle, *axis = axis_angle
        length = math.sqrt(sum(a * a for a in axis))
        return Matrix.Rotation(angle, 3, [a / length for a in axis]) if length > 0.0 else Matrix.Identity(3)
    return Euler(euler, mode).to_matrix()


def basis_matrices(obj, frames):
    """(frames, 4, 4) basis matrices T R S of ``obj`` (delta transforms included) from its F-Curves,
    as Blender composes them: R = R_delta R, S = scale * delta_scale, T = location + delta_location."""
    curves = {(f.data_path, f.array_index): f for f in fcurves_of(obj) or () if f.data_path in TRANSFORM_PATHS}
    channels = {path: _channel(obj, curves, path, width, frames) for path, width in (
        ("location", 3), ("rotation_euler", 3), ("rotation_quaternion", 4), ("rotation_axis_angle", 4), ("scale", 3),
        ("delta_location", 3), ("delta_rotation_euler", 3), ("delta_rotation_quaternion", 4), ("delta_scale", 3))}
    mode = obj.rotation_mode
    delta_mode = "QUATERNION" if mode == "QUATERNION" else mode
    rotation_paths = ("rotation_euler", "rotation_quaternion", "rotation_axis_angle",
                      "delta_rotation_euler", "delta_rotation_quaternion")
    turning = any(channels[path][1] for path in rotation_paths)
    values = {path: channels[path][0] for path in rotation_paths}

    def rotation(row):
        main = _rotation_matrix(mode, values["rotation_euler"][row], values["rotation_quaternion"][row],
                                values["rotation_axis_angle"][row])
        if mode == "AXIS_ANGLE":          # an axis-angle object has no delta rotation Blender applies
            return np.array(main)
        delta = _rotation_matrix(delta_mode, values["delta_rotation_euler"][row],
                                 values["delta_rotation_quaternion"][row], None)
        return np.array(delta @ main)

    count = len(frames)
    rotations = np.array([rotation(row) for row in range(count)]) if turning else np.tile(rotation(0), (count, 1, 1))
    scale = channels["scale"][0] * channels["delta_scale"][0]
    bases = np.zeros((count, 4, 4))
    bases[:, :3, :3] = rotations * scale[:, None, :]
    bases[:, :3, 3] = channels["location"][0] + channels["delta_location"][0]
    bases[:, 3, 3] = 1.0
    return bases


def _add_worlds(obj, frames, depsgraph, worlds, now):
    """Put ``obj``'s world matrices over ``frames`` in ``worlds`` and its world at the current frame in
    ``now`` (both by name, its moving parents' first); None, or why its motion could not be reproduced.
    ``obj`` is ``unsupported``-free."""
    evaluated = obj.evaluated_get(depsgraph)
    world_now = np.array(evaluated.matrix_world)
    bases = basis_matrices(obj, frames)
    current = depsgraph.scene.frame_current
    row = current - frames[0] if len(frames) else -1
    # (the current frame's basis: its row of the range's when it is one of them, computed the same way)
    basis_now = bases[row] if 0 <= row < len(frames) and frames[row] == current else basis_matrices(obj, [current])[0]
    if np.abs(basis_now - np.array(evaluated.matrix_basis)).max() > CHECK_TOLERANCE:
        return f"the motion of '{obj.name}' could not be reproduced from its F-Curves"
    parent = moving_parent(obj)
    if parent is None:
        try:
            fixed = world_now @ affine_inverse(basis_now)
        except ZeroDivisionError:
            return f"'{obj.name}' has a zero scale"
        worlds[obj.name_full] = fixed @ bases
        now[obj.name_full] = world_now
        return None
    if parent.name_full not in now:
        reason = _add_worlds(parent, frames, depsgraph, worlds, now)
        if reason:
            return reason
    parent_inverse = np.array(obj.matrix_parent_inverse)
    computed_now = now[parent.name_full] @ parent_inverse @ basis_now
    if np.abs(computed_now - world_now).max() > CHECK_TOLERANCE:     # Blender solved the parenting otherwise
        return f"the motion of '{obj.name}' under its parent '{parent.name}' could not be reproduced"
    worlds[obj.name_full] = worlds[parent.name_full] @ parent_inverse @ bases
    now[obj.name_full] = computed_now
    return None


class Trajectory:
    """World matrices of some objects at every frame of a range, from their own F-Curves."""

    def __init__(self, frames, worlds):
        self.frames = list(frames)
        self._index = {frame: i for i, frame in enumerate(self.frames)}
        self._worlds = worlds            # name_full -> (frames, 4, 4)

    @classmethod
    def build(cls, objects, frames, depsgraph):
        """(Trajectory, None), or (None, why not) when an object's motion needs frame changes.

        ``depsgraph`` shows the scene at the current frame: it gives each object's fixed
        frame W0 and the check of the computed matrices.
        """
        worlds, now = {}, {}
        for obj in objects:
            if obj.name_full in worlds:
                continue
            reason = unsupported(obj)
            if reason:
                return None, reason
            reason = _add_worlds(obj, frames, depsgraph, worlds, now)
            if reason:
                return None, reason
        return cls(frames, worlds), None

    def world(self, obj, frame):
        """The 4x4 world matrix of ``obj`` at ``frame`` (one of the range's)."""
        return self._worlds[obj.name_full][self._index[frame]]

    def worlds(self, obj):
        """(frames, 4, 4) world matrices of ``obj`` over the range."""
        return self._worlds[obj.name_full]

    def origins(self, obj):
        """(frames, 3) world positions of ``obj``'s origin over the range."""
        return self._worlds[obj.name_full][:, :3, 3]
