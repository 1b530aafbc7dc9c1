"""The chain model: which pose-bone channels the servo drives, and their limits.

The chain is the contiguous parent chain from a root bone down to the eye bone (the bone
the eye camera is parented to). With two eyes (``right_camera`` set, issue 13) it is a tree:
the trunk from the root to the head (``eye_bone``), then one branch per eye, the eye bone that
carries that eye's camera; bones between the head and an eye (Rigify's ``face``) carry the eye
without being driven (they are not chain bones: their pose is part of the eye's offset). Its joint coordinates q are, per bone, the rotation as
Euler angles in the order of the bone's Limit Rotation constraint (so the constraint's
limits are a box in q), or the bone's own Euler order, or XYZ; a bone's degrees of
freedom are the axes that are not locked (``lock_rotation``) and not pinned by a
zero-width limit. The root may add its translation axes (locomotion, ``lock_location``
respected).

Limits come from the bone's Limit Rotation (per axis use/min/max, local space) or, where
it has none, from its IK limits (``use_ik_limit_*``, ``ik_min_*``, ``ik_max_*``); Limit
Location on the root bounds its translations. ``check_even_scale`` refuses a chain whose
joints would not move the eye rigidly (uneven or sheared scales), as J (eq. 5) assumes.
"""

import re
from dataclasses import dataclass, field
from typing import List

import numpy as np
from mathutils import Matrix

from .errors import RigError

EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
AXES = "xyz"
#: Constraints that only limit a bone: the servo keeps the channels inside them itself.
LIMIT_CONSTRAINTS = {"LIMIT_ROTATION", "LIMIT_LOCATION", "LIMIT_SCALE"}


@dataclass(frozen=True)
class Dof:
    """One joint coordinate: an Euler angle (``ROTATION``) or a translation (``LOCATION``)."""

    bone: int          # index in Chain.bones
    kind: str          # 'ROTATION' or 'LOCATION'
    axis: int          # 0, 1, 2: x, y, z (of the bone's q order for rotations)

    def label(self, chain):
        return f"{chain.bones[self.bone]}.{'rot' if self.kind == 'ROTATION' else 'loc'}_{AXES[self.axis]}"


@dataclass
class Chain:
    """The servoed bones of one armature and the joint space q built on them."""

    armature: object
    camera: object
    bones: List[str]                       # root first, eye last
    orders: List[str]                      # Euler order of q for each bone
    dofs: List[Dof]
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    weights: np.ndarray
    rotation_modes: List[str] = field(default_factory=list)
    eye_joint: bool = False                # the eye bone is an eye of its own, not the head (``is_eye_bone``)
    parents: List[int] = field(default_factory=list)    # per bone: its parent's index in ``bones`` (-1: the root)
    eyes: List[int] = field(default_factory=list)       # the bones that carry the eye cameras (one or two)
    cameras: List[object] = field(default_factory=list)  # one per eye: left then right

    def __post_init__(self):
        if not self.parents:
            self.parents = list(range(-1, len(self.bones) - 1))
        if not self.eyes:
            self.eyes = [len(self.bones) - 1]
        if not self.cameras:
            self.cameras = [self.camera]

    @property
    def size(self):
        return len(self.dofs)

    @property
    def binocular(self):
        return len(self.eyes) == 2

    def path_to(self, bone):
        """The indices of ``bone`` and the chain bones above it."""
        found = []
        while bone >= 0:
            found.append(bone)
            bone = self.parents[bone]
        return found

    def moves_eye(self, eye):
        """(n,) bool: the DoFs that move eye ``eye`` (0: the first camera): its trunk and its own branch."""
        path = set(self.path_to(self.eyes[eye]))
        return np.array([d.bone in path for d in self.dofs], dtype=bool)

    @property
    def eye_mask(self):
        """(n,) bool: the DoFs of the eye bones when they are eye joints (none otherwise)."""
        return np.array([self.eye_joint and d.bone in self.eyes and d.kind == "ROTATION" for d in self.dofs], dtype=bool)

    @property
    def eye_centre(self):
        """(n,) the middle of each DoF's range (0 where a side is unlimited): where the eye recentres."""
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        return np.where(finite, 0.5 * (np.where(finite, self.lower, 0.0) + np.where(finite, self.upper, 0.0)), 0.0)

    def labels(self):
        return [d.label(self) for d in self.dofs]


def _limit_rotation(pose_bone):
    found = [c for c in pose_bone.constraints if c.type == "LIMIT_ROTATION" and c.enabled and c.influence > 0.0]
    return found[0] if found else None


def _limit_location(pose_bone):
    found = [c for c in pose_bone.constraints if c.type == "LIMIT_LOCATION" and c.enabled and c.influence > 0.0]
    return found[0] if found else None


def q_order(pose_bone):
    """The Euler order in which this bone's q is expressed."""
    constraint = _limit_rotation(pose_bone)
    if constraint is not None and getattr(constraint, "euler_order", "AUTO") in EULER_ORDERS:
        return constraint.euler_order
    if pose_bone.rotation_mode in EULER_ORDERS:
        return pose_bone.rotation_mode
    return "XYZ"


def is_eye_bone(names):
    """Whether the last of the chain's bone ``names`` is an eye of its own (its name says eye: ``eye``,
    ``eye.L``, ``LeftEye``, ``B_Eye_Left``), not the head that carries the camera."""
    plain = re.sub(r"[^a-z]", "", names[-1].rsplit(":", 1)[-1].lower())
    return len(names) > 1 and "eye" in plain and not any(w in plain for w in ("lid", "brow", "lash", "socket"))


def bone_chain(armature, root_bone, eye_bone):
    """Bone names from ``root_bone`` down to ``eye_bone`` (checked contiguous)."""
    bones = armature.data.bones
    if eye_bone not in bones:
        raise RigError(f"the armature '{armature.name}' has no bone named '{eye_bone}' (the eye bone)")
    if root_bone not in bones:
        raise RigError(f"the armature '{armature.name}' has no bone named '{root_bone}' (the root bone)")
    names = []
    bone = bones[eye_bone]
    while bone is not None:
        names.append(bone.name)
        if bone.name == root_bone:
            return names[::-1]
        bone = bone.parent
    raise RigError(f"the root bone '{root_bone}' is not an ancestor of the eye bone '{eye_bone}'")


def rotation_limits(pose_bone, order):
    """(lower, upper, pinned) per q axis of a bone, from Limit Rotation or IK limits."""
    lower = np.full(3, -np.inf)
    upper = np.full(3, np.inf)
    pinned = np.array([bool(pose_bone.lock_rotation[i]) for i in range(3)])
    constraint = _limit_rotation(pose_bone)
    if constraint is not None:
        if constraint.owner_space != "LOCAL":
            raise RigError(f"the Limit Rotation of bone '{pose_bone.name}' must use Local Space (it uses {constraint.owner_space.title()})")
        for i, axis in enumerate(AXES):
            if getattr(constraint, f"use_limit_{axis}"):
                low, high = getattr(constraint, f"min_{axis}"), getattr(constraint, f"max_{axis}")
                if low > high:
                    raise RigError(f"the Limit Rotation of bone '{pose_bone.name}' has min {np.degrees(low):.1f} deg above max {np.degrees(high):.1f} deg on {axis.upper()}")
                lower[i], upper[i] = low, high
    else:
        for i, axis in enumerate(AXES):
            if getattr(pose_bone, f"lock_ik_{axis}"):
                pinned[i] = True
            elif getattr(pose_bone, f"use_ik_limit_{axis}"):
                low, high = getattr(pose_bone, f"ik_min_{axis}"), getattr(pose_bone, f"ik_max_{axis}")
                if low > high:
                    raise RigError(f"the IK limits of bone '{pose_bone.name}' have min above max on {axis.upper()}")
                lower[i], upper[i] = low, high
    pinned |= upper - lower <= 1e-9
    return lower, upper, pinned


def location_limits(pose_bone):
    lower = np.full(3, -np.inf)
    upper = np.full(3, np.inf)
    constraint = _limit_location(pose_bone)
    if constraint is not None:
        for i, axis in enumerate(AXES):
            if getattr(constraint, f"use_min_{axis}"):
                lower[i] = getattr(constraint, f"min_{axis}")
            if getattr(constraint, f"use_max_{axis}"):
                upper[i] = getattr(constraint, f"max_{axis}")
            if lower[i] > upper[i]:
                raise RigError(f"the Limit Location of bone '{pose_bone.name}' has min above max on {axis.upper()}")
    return lower, upper


def check_constraints(armature, names):
    for name in names:
        for constraint in armature.pose.bones[name].constraints:
            if constraint.enabled and constraint.influence > 0.0 and constraint.type not in LIMIT_CONSTRAINTS:
                raise RigError(
                    f"bone '{name}' has a {constraint.type.replace('_', ' ').title()} constraint ('{constraint.name}'): "
                    "Eye Servo cannot drive a bone that another constraint moves; disable it or choose another chain")


#: Relative tolerance of ``check_even_scale`` (column lengths and their cosines) of a frame no bone scales.
EVEN_SCALE_TOLERANCE = 1e-3
#: What each bone above a frame may add to its unevenness: the float32 noise a pose scale carries (a native
#: visual-keyed bake leaves 0.99996, 4e-5, on each bone; 2.5 times that). Over the 55 bones of a tail the
#: frames compound it past the fixed tolerance; a scale set on purpose (1.03 on one bone) is still refused.
SCALE_NOISE_PER_BONE = 1e-4


def _columns(matrix):
    """(column lengths, the largest cosine between two columns) of a mathutils 3x3 matrix."""
    x, y, z = matrix.col
    lengths = (x.length, y.length, z.length)
    if min(lengths) <= 0.0:
        return lengths, 1.0
    return lengths, max(abs(x.dot(y)) / (lengths[0] * lengths[1]), abs(y.dot(z)) / (lengths[1] * lengths[2]),
                        abs(z.dot(x)) / (lengths[2] * lengths[0]))


def _uneven(matrix, tolerance=EVEN_SCALE_TOLERANCE):
    """The column lengths of a mathutils 3x3 matrix when they differ or the columns are not
    orthogonal by more than ``tolerance`` (relative), else None."""
    lengths, cosine = _columns(matrix)
    if max(lengths) - min(lengths) > tolerance * max(lengths) or cosine > tolerance:
        return lengths
    return None


def _scales(values):
    digits = 3 if max(values) - min(values) > 1e-2 * max(abs(v) for v in values) else 6    # 1.00012, not 1
    return ", ".join(f"{axis} {value:.{digits}g}" for axis, value in zip("xyz", values))


def check_even_scale(chain, armature, camera):
    """RigError when a turning chain bone's joints would not move the eye rigidly, which the
    servo's J (eq. 5) assumes: the frame it turns in is scaled unevenly or sheared (the
    armature's scale, a scale the bone inherits), or it has a negative or zero scale of its own
    (its Limit Rotation then rebuilds it without the mirror); or when the eye camera's frame is
    sheared. A uniform scale and a mirrored armature (negative object scale) are fine.
    ``armature`` and ``camera``: the chain's, as the depsgraph evaluated them."""
    world = armature.matrix_world.to_3x3()
    scale = _uneven(world)
    if scale is not None:
        raise RigError(f"the armature '{armature.name}' is scaled unevenly ({_scales(scale)}): its joints would not "
                       "turn the eye rigidly. Apply its scale (Object > Apply > Scale) or give it the same scale on "
                       "every axis")
    pose = armature.pose.bones
    turning = {chain.bones[d.bone] for d in chain.dofs if d.kind == "ROTATION"}
    for name in chain.bones:
        pose_bone = pose[name]
        own = tuple(pose_bone.scale)
        if min(own) <= 0.0:
            raise RigError(f"bone '{name}' has a {'zero' if min(own) == 0.0 else 'negative'} scale ({_scales(own)}): "
                           "give the chain's bones positive scales (to mirror the character, scale the armature "
                           "object instead)")
        if name not in turning:
            continue
        # the frame the bone turns in: its pose matrix without its own rotation and scale
        frame = world @ pose_bone.matrix.to_3x3() @ Matrix.Diagonal([1.0 / v for v in own])
        # each bone above may add its scale's float32 noise (``SCALE_NOISE_PER_BONE``)
        scale = _uneven(frame, EVEN_SCALE_TOLERANCE + SCALE_NOISE_PER_BONE * len(pose_bone.parent_recursive))
        if scale is not None:
            above = f"bone '{pose_bone.parent.name}' and the bones above it" if pose_bone.parent else "the armature"
            raise RigError(f"bone '{name}' turns in a frame scaled unevenly ({_scales(scale)} in the world) by the "
                           f"scale of {above}, so its joints would not turn the eye rigidly: give them the same scale "
                           "on every axis")
    for camera, eye in zip(camera if isinstance(camera, (list, tuple)) else [camera], chain.eyes):
        depth = len(pose[chain.bones[eye]].parent_recursive) + 1
        if _columns(camera.matrix_world.to_3x3())[1] > EVEN_SCALE_TOLERANCE + SCALE_NOISE_PER_BONE * depth:
            raise RigError(f"the eye camera '{camera.name}' is sheared (its axes are not square to each other, by an "
                           "unevenly scaled parent): give the eye bone and the camera the same scale on every axis")


def linked_reason(armature):
    """Why the servo may not change ``armature`` here (linked data), or None.

    A rig linked from a library (not overridden) cannot keep a pose or keys: they are lost when
    the file is saved and reopened. A library override can, once it is editable, and so can its
    action unless that is linked too.
    """
    library = getattr(armature, "library", None)
    if library is not None:
        return (f"'{armature.name}' is linked from the library '{library.filepath}', so its pose and keys "
                "would be lost on reload: make a library override (Object > Library Override > Make) and "
                "servo the override")
    if getattr(armature, "override_library", None) is not None and not getattr(armature, "is_editable", True):
        return (f"'{armature.name}' is a library override that is not editable: make it editable "
                "(Object > Library Override > Make Editable)")
    animation = armature.animation_data
    action = animation.action if animation is not None else None
    if action is not None and action.library is not None:
        return (f"the action '{action.name}' of '{armature.name}' is linked from the library "
                f"'{action.library.filepath}', so keys cannot be written into it: make it local first")
    return None


def build_chain(armature, settings):
    """The chain of ``armature`` described by its Eye Servo settings (checked; RigError on bad input)."""
    if armature is None or armature.type != "ARMATURE":
        raise RigError("the active object is not an armature")
    reason = linked_reason(armature)
    if reason:
        raise RigError(reason)
    camera = settings.camera
    right = getattr(settings, "right_camera", None)
    if camera is None:
        raise RigError(f"'{armature.name}' has no eye camera: run Set Up Eye on its eye bone")
    for one in (camera, right) if right is not None else (camera,):
        _check_camera(one, armature)
    if right is None:
        eye = settings.eye_bone or camera.parent_bone
        if camera.parent_bone != eye:
            raise RigError(f"the eye camera '{camera.name}' is parented to bone '{camera.parent_bone}', not to the eye bone '{eye}'")
        root = settings.root_bone or eye
        names = bone_chain(armature, root, eye)
        parents, eyes, cameras = list(range(-1, len(names) - 1)), [len(names) - 1], [camera]
    else:
        names, parents, eyes = _two_eye_tree(armature, settings, camera, right)
        cameras = [camera, right]
    check_constraints(armature, names)

    orders, dofs, lower, upper, speeds, weights, modes = [], [], [], [], [], [], []
    depths = [0] * len(names)
    for index, parent in enumerate(parents):
        depths[index] = depths[parent] + 1 if parent >= 0 else 0
    levels = max(depths) + 1
    for index, name in enumerate(names):
        pose_bone = armature.pose.bones[name]
        order = q_order(pose_bone)
        orders.append(order)
        modes.append(pose_bone.rotation_mode)
        low, high, pinned = rotation_limits(pose_bone, order)
        for axis in range(3):
            if not pinned[axis]:
                dofs.append(Dof(index, "ROTATION", axis))
                lower.append(low[axis])
                upper.append(high[axis])
                speeds.append(settings_speed(settings, depths[index], levels))
                weights.append(settings_weight(settings, depths[index], levels))
    if settings.use_root_translation:
        pose_bone = armature.pose.bones[names[0]]
        low, high = location_limits(pose_bone)
        for axis in range(3):
            if not pose_bone.lock_location[axis] and high[axis] - low[axis] > 1e-9:
                dofs.append(Dof(0, "LOCATION", axis))
                lower.append(low[axis])
                upper.append(high[axis])
                speeds.append(settings.walk_speed)
                weights.append(1.0)
    if not dofs:
        raise RigError(f"the chain {names[0]} -> {names[-1]} has no free rotation axis (all locked)")
    return Chain(armature, camera, names, orders, dofs, np.array(lower), np.array(upper),
                 np.array(speeds), np.array(weights), modes, len(eyes) == 2 or is_eye_bone(names),
                 parents, eyes, cameras)


def _check_camera(camera, armature):
    if camera.type != "CAMERA":
        raise RigError(f"the eye camera '{camera.name}' is not a camera")
    if camera.data.type != "PERSP":
        raise RigError(f"the eye camera '{camera.name}' must be a perspective camera")
    if camera.parent != armature or camera.parent_type != "BONE":
        raise RigError(f"the eye camera '{camera.name}' must be parented to a bone of '{armature.name}' (parent type Bone)")


def _two_eye_tree(armature, settings, left, right):
    """(bone names, parent indices, eye indices) of a two-eye chain: the trunk from the root bone to
    the head (``settings.eye_bone``), then the left and the right eye bones (the bones the cameras
    are parented to), each hanging from the head (the bones between are not driven)."""
    head = settings.eye_bone
    if not head:
        raise RigError(f"'{armature.name}' has two eye cameras but no head bone (Eye Bone): run Set Up Eye again")
    eyes = (left.parent_bone, right.parent_bone)
    if eyes[0] == eyes[1]:
        raise RigError(f"both eye cameras '{left.name}' and '{right.name}' are on bone '{eyes[0]}': give each eye its own bone")
    trunk = bone_chain(armature, settings.root_bone or head, head)
    for eye, camera in zip(eyes, (left, right)):
        if eye == head or eye in trunk:
            raise RigError(f"the eye camera '{camera.name}' is on bone '{eye}', which is not below the head '{head}': "
                           "with two eyes each camera goes on an eye bone of its own")
        bone_chain(armature, head, eye)        # checked: the eye hangs from the head
    head_index = len(trunk) - 1
    return trunk + list(eyes), list(range(-1, len(trunk) - 1)) + [head_index, head_index], [len(trunk), len(trunk) + 1]


def carriers(armature, chain):
    """Per chain bone: the names of the bones between it and its chain parent, from the top (the
    bones that carry an eye without being driven, e.g. Rigify's ``face``); empty for most."""
    bones = armature.data.bones
    out = []
    for index, parent in enumerate(chain.parents):
        between = []
        if parent >= 0:
            bone = bones[chain.bones[index]].parent
            while bone is not None and bone.name != chain.bones[parent]:
                between.append(bone.name)
                bone = bone.parent
        out.append(between[::-1])
    return out


def settings_speed(settings, index, count):
    """Speed limit (rad/s) of a chain bone at depth ``index`` of ``count`` levels: eyes fast, spine
    slow (linear along the chain)."""
    t = index / max(1, count - 1)
    return settings.body_speed + t * (settings.eye_speed - settings.body_speed)


def settings_weight(settings, index, count):
    """Weight of a chain bone: from ``body_weight`` at the root to ``eye_weight`` at the eye (geometric)."""
    t = index / max(1, count - 1)
    return settings.body_weight * (settings.eye_weight / settings.body_weight) ** t
