"""Joint coordinates q <-> pose-bone channels, in whatever rotation mode each bone uses.

``ChainState`` keeps, for every chain bone, its rotation as Euler angles in the chain's q
order for that bone (``Chain.orders``) and the root's location; q is the subset of those
numbers that are degrees of freedom. Reading converts from the bone's rotation mode
(any Euler order, quaternion, axis-angle); writing converts back, keeping quaternions in
the hemisphere of the previous value and Euler angles compatible with the previous ones,
so keyed curves do not flip.
"""

import math

import numpy as np
from mathutils import Euler, Matrix, Quaternion

from . import quaternions
from .errors import RigError
from .paths import bone_path



def rotation_matrix_of(pose_bone):
    """The bone's local rotation (its basis rotation) as a 3x3 mathutils Matrix."""
    mode = pose_bone.rotation_mode
    if mode == "QUATERNION":
        return pose_bone.rotation_quaternion.normalized().to_matrix()
    if mode == "AXIS_ANGLE":
        angle, x, y, z = pose_bone.rotation_axis_angle
        axis = np.array([x, y, z])
        if np.linalg.norm(axis) < 1e-12:
            return Matrix.Identity(3)
        return Matrix.Rotation(angle, 3, axis / np.linalg.norm(axis))
    return pose_bone.rotation_euler.to_matrix()


def euler_matrix(angles, order):
    """3x3 numpy rotation of Euler angles in Blender's convention ('XYZ': X applied first)."""
    return np.array(Euler(angles, order).to_matrix())


def channel_values(rotation, mode, previous=None):
    """A 3x3 rotation as the values of a bone's rotation channel in ``mode``.

    ``previous`` (the channel's current values) keeps quaternions in one hemisphere and
    Euler angles continuous.
    """
    matrix = Matrix(rotation) if not isinstance(rotation, Matrix) else rotation
    if mode == "QUATERNION":
        quaternion = matrix.to_quaternion()
        if previous is not None:
            quaternion.make_compatible(Quaternion(previous))
        return tuple(quaternion)
    if mode == "AXIS_ANGLE":
        # from the quaternion by atan2: mathutils' to_axis_angle takes acos(w) in single precision
        # and loses small angles (1e-3 rad came out as 0.00098, with an axis not of unit length)
        w, x, y, z = matrix.to_quaternion()
        length = math.sqrt(x * x + y * y + z * z)
        if length < 1e-12:
            return (0.0, 0.0, 1.0, 0.0)                   # no rotation: Blender's default axis (Y)
        if w < 0.0:
            w, x, y, z = -w, -x, -y, -z
        return (2.0 * math.atan2(length, w), x / length, y / length, z / length)
    if previous is not None:
        return tuple(matrix.to_euler(mode, Euler(previous, mode)))
    return tuple(matrix.to_euler(mode))


def euler_quaternions(angles, order, prior=None):
    """Quaternions (F, ..., 4) of Euler angles (F, ..., 3) in ``order``, each in the hemisphere of the one
    before (the first: of ``prior``): ``quaternions.of_euler``."""
    return quaternions.of_euler(angles, order, prior)


def channel_table(chain, eulers, locations, prior):
    """(data paths, values (F, columns)) of the chain's channels for F poses, in each bone's own mode.

    ``eulers`` (F, bones, 3) and ``locations`` (F, 3) are the poses' q as ``ChainState`` keeps
    them; ``prior`` is a ``ChainState.channels()`` result to be continuous with (the bake passes
    the first pose's own: quaternions stay in its hemisphere, Euler angles unwrapped from it). The same values as ``channels``
    frame by frame, computed for the whole range at once where the mode allows it.
    """
    eulers = np.asarray(eulers, dtype=float)
    quaternion_values = {}
    by_order = {}                                         # the quaternion bones of each Euler order: one pass each
    for index, (mode, order) in enumerate(zip(chain.rotation_modes, chain.orders)):
        if mode == "QUATERNION" and mode != order:
            by_order.setdefault(order, []).append(index)
    for order, bones in by_order.items():
        priors = np.array([prior[index][1] for index in bones], dtype=float)
        values = euler_quaternions(eulers[:, bones, :], order, priors)
        quaternion_values.update((index, values[:, k]) for k, index in enumerate(bones))
    paths, columns = [], []
    for index, name in enumerate(chain.bones):
        mode, order = chain.rotation_modes[index], chain.orders[index]
        angles = eulers[:, index, :]
        before = prior[index][1]
        if mode == order:
            values = angles
        elif index in quaternion_values:
            values = quaternion_values[index]
        else:                                             # axis-angle or another Euler order: one by one
            rows, previous = [], before
            for row in angles:
                previous = channel_values(Euler(row, order).to_matrix(), mode, previous)
                rows.append(previous)
            values = np.array(rows)
        paths.append(bone_path(name, rotation_data_path(mode)))
        columns.append(values)
    if len(chain.dofs) and any(d.kind == "LOCATION" for d in chain.dofs):
        paths.append(bone_path(chain.bones[0], "location"))
        columns.append(np.asarray(locations, dtype=float))
    return paths, columns


def rotation_data_path(mode):
    if mode == "QUATERNION":
        return "rotation_quaternion"
    if mode == "AXIS_ANGLE":
        return "rotation_axis_angle"
    return "rotation_euler"


class ChainState:
    """The chain's pose as arrays: Euler angles (bones x 3, in q order) and the root location."""

    def __init__(self, chain, euler, location, _indices=None):
        self.chain = chain
        self.euler = np.array(euler, dtype=float)
        self.location = np.array(location, dtype=float)
        if _indices is None:
            _indices = (np.array([d.bone * 3 + d.axis for d in chain.dofs if d.kind == "ROTATION"], dtype=int),
                        np.array([i for i, d in enumerate(chain.dofs) if d.kind == "ROTATION"], dtype=int),
                        np.array([d.axis for d in chain.dofs if d.kind == "LOCATION"], dtype=int),
                        np.array([i for i, d in enumerate(chain.dofs) if d.kind == "LOCATION"], dtype=int))
        self._indices = _indices
        self._rotation_index, self._rotation_slots, self._location_axes, self._location_slots = _indices

    @classmethod
    def read(cls, chain):
        """The current pose of the chain's bones (their channels, not the evaluated pose)."""
        pose = chain.armature.pose.bones
        euler = []
        for name, order in zip(chain.bones, chain.orders):
            pose_bone = pose[name]
            if pose_bone.rotation_mode == order:
                euler.append(tuple(pose_bone.rotation_euler))
            else:
                euler.append(tuple(rotation_matrix_of(pose_bone).to_euler(order)))
        return cls(chain, euler, tuple(pose[chain.bones[0]].location))

    def copy(self):
        twin = object.__new__(type(self))                 # (the arrays copied once: a bake's every step)
        twin.chain, twin.euler, twin.location, twin._indices = self.chain, self.euler.copy(), self.location.copy(), \
            self._indices
        twin._rotation_index, twin._rotation_slots, twin._location_axes, twin._location_slots = self._indices
        return twin

    def key(self):
        """Bytes that identify this pose (for caches)."""
        return self.euler.tobytes() + self.location.tobytes()

    @property
    def q(self):
        if not len(self._location_slots) and len(self._rotation_slots) == self.chain.size:
            return self.euler.ravel()[self._rotation_index]     # rotations only: the DoFs in their order
        q = np.empty(self.chain.size)
        q[self._rotation_slots] = self.euler.ravel()[self._rotation_index]
        q[self._location_slots] = self.location[self._location_axes]
        return q

    @q.setter
    def q(self, values):
        values = np.asarray(values, dtype=float)
        if not len(self._location_slots) and len(self._rotation_slots) == self.euler.size:
            flat = np.empty(self.euler.size)          # every axis of every bone a DoF (rotations only): q is all of it
            flat[self._rotation_index] = values
            self.euler = flat.reshape(-1, 3)
            return
        flat = self.euler.ravel()
        flat[self._rotation_index] = values[self._rotation_slots]
        self.euler = flat.reshape(-1, 3)
        self.location[self._location_axes] = values[self._location_slots]

    def bone_rotation(self, index):
        """3x3 numpy local rotation of chain bone ``index`` (kept until q changes)."""
        key = (index, self.euler[index].tobytes())
        cache = self.__dict__.setdefault("_rotations", {})
        found = cache.get(key)
        if found is None:
            if len(cache) > 64:
                cache.clear()
            found = cache[key] = euler_matrix(self.euler[index], self.chain.orders[index])
        return found

    def channels(self, previous=None):
        """[(data_path, values)] of every chain channel the servo drives, in each bone's own mode.

        ``previous`` is an earlier result of this method (for continuity); None reads the pose.
        """
        chain = self.chain
        pose = chain.armature.pose.bones
        out = []
        for index, name in enumerate(chain.bones):
            mode = chain.rotation_modes[index]
            path = rotation_data_path(mode)
            prior = previous[index][1] if previous is not None else tuple(getattr(pose[name], path))
            if mode == chain.orders[index]:
                values = tuple(self.euler[index])
            else:
                values = channel_values(Euler(self.euler[index], chain.orders[index]).to_matrix(), mode, prior)
            out.append((bone_path(name, path), values))
        if len(self._location_axes):
            out.append((bone_path(chain.bones[0], "location"), tuple(self.location)))
        return out

    def write(self):
        """Set the chain's pose channels to this state.

        One ``foreach_get``/``foreach_set`` per channel kind for the whole pose: every single
        RNA write would tag the armature for re-evaluation again. The bones kept in their own Euler
        order take their angles in one indexing; the others are converted one by one, each continuous
        with the value its channel has now (as ``channels`` makes them).
        """
        pose = self.chain.armature.pose.bones
        euler = None
        for attribute, buffer, same_values, same_angles, others in _write_plan(self.chain, len(pose)):
            pose.foreach_get(attribute, buffer)
            if attribute == "location":
                buffer[same_values] = self.location
            else:
                if len(same_values):
                    buffer[same_values] = self.euler.ravel()[same_angles]
                if others:
                    euler = self.euler.tolist() if euler is None else euler
                    for index, slot, mode, order, width in others:
                        values = slice(slot * width, (slot + 1) * width)
                        buffer[values] = channel_values(Euler(euler[index], order).to_matrix(), mode,
                                                        buffer[values].tolist())
            pose.foreach_set(attribute, buffer)
        self.chain.armature.update_tag(refresh={"OBJECT"})      # foreach_set does not tag the armature itself


def _write_plan(chain, count):
    """Per channel kind ``ChainState.write`` sets: (attribute, a buffer for its values over the pose's ``count``
    bones, the flat indices in it and in the state's Euler angles of the bones in their own Euler order (or
    of the root's location), [(chain index, pose slot, mode, order, width)] of the others). Cached on the
    chain; made again, with the bones' slots, when the pose has ``count`` bones no longer (bones added or
    removed while a live rig plays). (Flat indices: a row indexing cost 1.7 us a write, these 0.3 us. The buffers in
    single precision, as Blender keeps the channels: ``foreach_get``/``foreach_set`` then copy them whole, 0.9 and
    1.5 us on the sample rig's 16 bones, against 2.1 and 3.2 us converting each double; the values are the same,
    rounded to the nearest single either way.)"""
    found = getattr(chain, "_write_plan", None)
    if found is not None and found[0] != count:
        chain._pose_indices = found = None
    if found is None:
        slots = _pose_indices(chain)
        by_path = {}
        for index, (slot, mode, order) in enumerate(zip(slots, chain.rotation_modes, chain.orders)):
            by_path.setdefault(rotation_data_path(mode), []).append((index, slot, mode, order))
        plan = []
        for attribute, entries in by_path.items():
            width = 3 if attribute == "rotation_euler" else 4
            same = [(slot, index) for index, slot, mode, order in entries if mode == order]
            plan.append((attribute, np.empty(count * width, dtype=np.float32), _flat([slot for slot, _ in same]),
                         _flat([index for _, index in same]),
                         [(index, slot, mode, order, width) for index, slot, mode, order in entries if mode != order]))
        if any(d.kind == "LOCATION" for d in chain.dofs):
            plan.append(("location", np.empty(count * 3, dtype=np.float32), _flat([slots[0]]), _flat([]), []))
        found = chain._write_plan = (count, plan)
    return found[1]


def _flat(rows):
    """The flat indices of the three values of each of ``rows`` in an array of rows of three."""
    return np.array([3 * row + axis for row in rows for axis in range(3)], dtype=int)


def _pose_indices(chain):
    """Indices of the chain bones in ``armature.pose.bones`` (cached on the chain); a RigError when one of them
    is no longer there (removed while a live rig plays)."""
    found = getattr(chain, "_pose_indices", None)
    if found is None:
        bones = chain.armature.pose.bones
        found = [bones.find(name) for name in chain.bones]
        for name, index in zip(chain.bones, found):
            if index < 0:
                raise RigError(f"the armature '{chain.armature.name}' has no bone named '{name}' any more (a bone "
                               "of the servoed chain): set up the eye again")
        chain._pose_indices = found
    return found


#: the channels of a pose bone that a bake may write (``PoseSnapshot``)
POSE_CHANNELS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle", "scale")


class PoseSnapshot:
    """The raw channel values of some pose bones, to put back exactly (``restore``): what a
    refused or cancelled bake leaves of the pose it wrote while it ran."""

    def __init__(self, armature, bone_names):
        self.armature = armature
        self.values = {name: {channel: tuple(getattr(armature.pose.bones[name], channel)) for channel in POSE_CHANNELS}
                       for name in bone_names}

    def restore(self):
        bones = self.armature.pose.bones
        for name, channels in self.values.items():
            bone = bones.get(name)
            if bone is not None:
                for channel, value in channels.items():
                    setattr(bone, channel, value)
