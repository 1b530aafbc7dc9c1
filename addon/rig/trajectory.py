"""Objects' world matrices over a frame range from their own F-Curves, without changing frame.

A bake on the chain's own kinematics (``ChainModel``) still needs, every frame, where the
targets are. When a target moves only by its own action (no constraint, driver, NLA strip,
physics, or moving parent), its world matrix at frame f is W0 B(f), with B(f) the basis
T(location) R(rotation) S(scale) (delta transforms included, as Blender composes them) from
its F-Curves at f and W0 = world B^-1 at the current frame, constant. ``Trajectory`` then
gives every frame's world matrix, and the bake need not call ``scene.frame_set`` per frame.

``unsupported`` says why an object's motion cannot be computed that way (the caller then
changes frame, the exact path); ``Trajectory.build`` also checks its result against the
depsgraph at the current frame and refuses if they differ.
"""

import bpy
import numpy as np
from mathutils import Euler, Matrix, Quaternion

from .keys import fcurves_of

#: The transform channels of an object and their default values.
TRANSFORM_PATHS = ("location", "rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale",
                   "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale")

#: Largest difference (metres, or matrix entries) allowed between the computed and the evaluated
#: world matrix at the current frame (Blender evaluates in single precision).
CHECK_TOLERANCE = 1e-4


#: This add-on's root package (installed: ``bl_ext.<repo>.eye_servo``): its own handlers are known.
OWN_PACKAGE = __name__.rsplit(".addon.", 1)[0]


def foreign_frame_handlers():
    """Frame-change and depsgraph handlers of other add-ons or scripts: they may move anything on a frame change."""
    handlers = bpy.app.handlers
    lists = (handlers.frame_change_pre, handlers.frame_change_post,
             handlers.depsgraph_update_pre, handlers.depsgraph_update_post)
    return [getattr(h, "__name__", repr(h)) for items in lists for h in items
            if not str(getattr(h, "__module__", "")).startswith(OWN_PACKAGE)]


def _animation_reason(obj):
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


def _is_static(obj, seen):
    """True when nothing in ``obj``'s own transform or its parents' changes with the frame."""
    while obj is not None:
        if obj.name in seen:
            return True
        seen.add(obj.name)
        if any(not c.mute for c in obj.constraints):
            return False
        if obj.rigid_body is not None or _animation_reason(obj):
            return False
        if any(f.data_path in TRANSFORM_PATHS for f in fcurves_of(obj) or ()):
            return False
        if obj.type == "ARMATURE" and obj.animation_data is not None and any(
                f.data_path.startswith("pose.bones") for f in fcurves_of(obj) or ()):
            return False            # a bone parent may move
        obj = obj.parent
    return True


def unsupported(obj):
    """None when ``obj``'s world matrix follows from its own F-Curves alone, else why not."""
    if any(not c.mute for c in obj.constraints):
        return f"'{obj.name}' has constraints"
    if obj.rigid_body is not None:
        return f"'{obj.name}' is a rigid body"
    reason = _animation_reason(obj)
    if reason:
        return f"'{obj.name}' {reason}"
    if obj.parent is not None and not _is_static(obj.parent, set()):
        return f"the parent of '{obj.name}' moves"
    return None


def _channel(obj, curves, path, width, frames):
    """(frames, width) values of one transform channel: its F-Curves where it has some, else its value."""
    value = np.array(getattr(obj, path), dtype=float).reshape(width)
    values = np.tile(value, (len(frames), 1))
    for index in range(width):
        fcurve = curves.get((path, index))
        if fcurve is not None and not fcurve.mute and not (fcurve.group is not None and fcurve.group.mute):
            values[:, index] = [fcurve.evaluate(f) for f in frames]
    return values


def _rotation_matrices(mode, euler, quaternion, axis_angle):
    if mode == "QUATERNION":
        return [Quaternion(q).normalized().to_matrix() for q in quaternion]
    if mode == "AXIS_ANGLE":
        out = []
        for angle, *axis in axis_angle:
            axis = np.asarray(axis)
            length = float(np.linalg.norm(axis))
            out.append(Matrix.Rotation(angle, 3, axis / length) if length > 0.0 else Matrix.Identity(3))
        return out
    return [Euler(e, mode).to_matrix() for e in euler]


def basis_matrices(obj, frames):
    """(frames, 4, 4) basis matrices T R S of ``obj`` (delta transforms included) from its F-Curves."""
    curves = {(f.data_path, f.array_index): f for f in fcurves_of(obj) or () if f.data_path in TRANSFORM_PATHS}
    get = lambda path, width: _channel(obj, curves, path, width, frames)     # noqa: E731
    mode = obj.rotation_mode
    rotation = _rotation_matrices(mode, get("rotation_euler", 3), get("rotation_quaternion", 4),
                                  get("rotation_axis_angle", 4))
    delta = _rotation_matrices("QUATERNION" if mode in ("QUATERNION", "AXIS_ANGLE") else mode,
                               get("delta_rotation_euler", 3), get("delta_rotation_quaternion", 4), None)
    if mode == "AXIS_ANGLE":     # Blender keeps no delta axis-angle: the delta quaternion stands for it
        delta = [Matrix.Identity(3)] * len(frames)
    scale = get("scale", 3) * get("delta_scale", 3)
    bases = np.zeros((len(frames), 4, 4))
    bases[:, :3, :3] = np.array([np.array(d @ r) for d, r in zip(delta, rotation)]) * scale[:, None, :]
    bases[:, :3, 3] = get("location", 3) + get("delta_location", 3)
    bases[:, 3, 3] = 1.0
    return bases


class Trajectory:
    """World matrices of some objects at every frame of a range, from their own F-Curves."""

    def __init__(self, frames, worlds):
        self.frames = list(frames)
        self._index = {frame: i for i, frame in enumerate(self.frames)}
        self._worlds = worlds            # name -> (frames, 4, 4)

    @classmethod
    def build(cls, objects, frames, depsgraph):
        """(Trajectory, None), or (None, why not) when an object's motion needs frame changes.

        ``depsgraph`` shows the scene at the current frame: it gives each object's fixed
        frame W0 and the check of the computed matrices.
        """
        worlds = {}
        for obj in objects:
            if obj.name in worlds:
                continue
            reason = unsupported(obj)
            if reason:
                return None, reason
            evaluated = obj.evaluated_get(depsgraph)
            world_now = np.array(evaluated.matrix_world)
            basis_now = basis_matrices(obj, [depsgraph.scene.frame_current])[0]
            try:
                fixed = world_now @ np.linalg.inv(basis_now)
            except np.linalg.LinAlgError:
                return None, f"'{obj.name}' has a zero scale"
            if np.abs(basis_now - np.array(evaluated.matrix_basis)).max() > CHECK_TOLERANCE:
                return None, f"the motion of '{obj.name}' could not be reproduced from its F-Curves"
            worlds[obj.name] = fixed @ basis_matrices(obj, frames)
        return cls(frames, worlds), None

    def world(self, obj, frame):
        """The 4x4 world matrix of ``obj`` at ``frame`` (one of the range's)."""
        return self._worlds[obj.name][self._index[frame]]
