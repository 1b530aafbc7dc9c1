"""Many copies of one chain's forward kinematics and J (eq. 5) at once, in stacked numpy calls.

A crowd served live needs each rig's J(q) every frame. One rig after another, its few small
products cost more in calls than in arithmetic (a 9-joint chain: 13 us alone, about 40 us between
Blender's evaluations of a hundred rigs). ``ChainStack`` holds the constants of rigs that share one
chain's structure (bones, parents, Euler orders, the joints each bone has, one eye) and computes
all of them in calls over a stack:

    M_b = P_b B_b,   P_b = M_parent(b) R_b (rest offset),   B_b = T(location) R(euler) S(scale)
    R(euler) = R_C R_B R_A  for the order "ABC" (A applied first)
    rotation DoF:  w = +-a (the Euler axis, camera frame),  v = w x (c - p)   (revolute, through the head)
    root location: v = P_0's axis,  w = 0                                    (prismatic)

as ``rig.kinematics.ChainModel`` does for one rig on mathutils matrices (single precision there,
double here: tests/blender/test_chain_stack.py compares the two). The Euler axes come in closed
form from P's columns: for a cyclic order (a, b, c) the third is e_c, the second R_C e_b =
cos t_c e_b - sin t_c e_a, the first R_C R_B e_a = cos t_b (cos t_c e_a + sin t_c e_b) - sin t_b e_c
(the other orders: the sines' signs flipped). w is an axial vector: in a mirrored camera frame it
changes sign, and a bone whose frame is mirrored turns the other way.
"""

from typing import NamedTuple, Sequence, Tuple

import numpy as np

_LETTERS = "XYZ"
_CYCLIC = ("XYZ", "YZX", "ZXY")


class ChainStructure(NamedTuple):
    """What rigs must share to be stacked: each bone's parent index in the chain (-1: the root's
    parent frame), Euler order, and its DoFs in q order as (bone, stage of its Euler order or -1,
    location axis or -1); the eye bone."""

    parents: Tuple[int, ...]
    orders: Tuple[str, ...]
    dofs: Tuple[Tuple[int, int, int], ...]
    eye: int


class ChainStack:
    """The constants of ``count`` rigs of one ``ChainStructure``: rest offsets (count, bones, 4, 4),
    each eye camera's offset from its eye bone (count, 4, 4), the bones' location and scale channels
    (count, bones, 3)."""

    def __init__(self, structure: ChainStructure, rest_offsets, camera_offsets, locations, scales):
        self.structure = structure
        self.rest = np.asarray(rest_offsets, dtype=float)
        self.camera_offsets = np.asarray(camera_offsets, dtype=float)
        self.locations = np.asarray(locations, dtype=float)
        self.scales = np.asarray(scales, dtype=float)
        self.count, bones = self.rest.shape[:2]
        orders = structure.orders
        # each bone's Euler stages as axis indices: R = R[third] R[second] R[first]
        self._stages = np.array([[_LETTERS.index(letter) for letter in order] for order in orders])
        rotating = sorted({bone for bone, stage, _ in structure.dofs if stage >= 0})
        self._rotating = np.array(rotating, dtype=int)
        a, b, c = (self._stages[self._rotating, k] for k in range(3))
        self._a, self._b, self._c = a, b, c
        self._sign = np.array([1.0 if orders[bone] in _CYCLIC else -1.0 for bone in rotating])
        where = {bone: k for k, bone in enumerate(rotating)}
        self._rotation_columns = [(column, where[bone], stage) for column, (bone, stage, _) in enumerate(structure.dofs)
                                  if stage >= 0]
        self._location_columns = [(column, axis) for column, (_, stage, axis) in enumerate(structure.dofs) if stage < 0]
        self._column_index = np.array([column for column, _, _ in self._rotation_columns], dtype=int)
        self._bone_index = np.array([k for _, k, _ in self._rotation_columns], dtype=int)
        self._stage_index = np.array([stage for _, _, stage in self._rotation_columns], dtype=int)
        self._bones = bones

    def views(self, eulers, root_locations, armature_worlds, parent_matrices):
        """(J (count, 6, n), R_wc (count, 3, 3), camera origin (count, 3)) of the eye camera for each
        rig's Euler angles ``eulers`` (count, bones, 3: x, y, z) and, when the root translates, its
        ``root_locations`` (count, 3; None otherwise), with its armature's world matrix and the root's
        parent pose (count, 4, 4 each)."""
        eulers = np.asarray(eulers, dtype=float)
        worlds = np.asarray(armature_worlds, dtype=float)
        parents_pose = np.asarray(parent_matrices, dtype=float)
        count, bones = self.count, self._bones
        locations = self.locations
        if root_locations is not None:
            locations = locations.copy()
            locations[:, 0] = root_locations
        bases = _bases(eulers, self._stages, locations, self.scales)
        frames = np.empty((count, bones, 4, 4))
        matrices = np.empty((count, bones, 4, 4))
        for bone, parent in enumerate(self.structure.parents):
            above = matrices[:, parent] if parent >= 0 else parents_pose
            frames[:, bone] = above @ self.rest[:, bone]
            matrices[:, bone] = frames[:, bone] @ bases[:, bone]
        camera = worlds @ matrices[:, self.structure.eye] @ self.camera_offsets
        linear = camera[:, :3, :3]
        R_wc = linear / np.sqrt(np.einsum("rij,rij->rj", linear, linear))[:, None, :]
        R_wc[:, :, 1:] *= -1.0                                # (x right, y down, z forward)
        origin = camera[:, :3, 3]
        to_camera = np.swapaxes(R_wc, 1, 2)
        to_camera_world = to_camera @ worlds[:, :3, :3]
        J = np.zeros((count, 6, len(self.structure.dofs)))
        if self._rotation_columns:
            J[:, :, self._column_index] = self._rotation_twists(to_camera, to_camera_world, origin, worlds, frames,
                                                                matrices, eulers)
        for column, axis in self._location_columns:   # a unit of location moves the root's head along P's axis
            J[:, :3, column] = (to_camera_world @ frames[:, 0, :3, :3])[:, :, axis]
        return J, R_wc, origin

    def _rotation_twists(self, to_camera, to_camera_world, origin, worlds, frames, matrices, eulers):
        """The rotation DoFs' columns (count, 6, rotations) in q order."""
        rotating = self._rotating
        frame = to_camera_world[:, None] @ frames[:, rotating, :3, :3]            # (count, bones turning, 3, 3)
        picked = np.arange(len(rotating))
        columns = np.swapaxes(frame, 2, 3)                                           # (each column a row)
        along_a = columns[:, picked, self._a]                                        # (count, bones turning, 3)
        along_b = columns[:, picked, self._b]
        along_c = columns[:, picked, self._c]
        angles = eulers[:, rotating]                                                 # (count, bones turning, 3)
        t2, t3 = angles[:, picked, self._b], angles[:, picked, self._c]
        c2, s2, c3, s3 = np.cos(t2), np.sin(t2), np.cos(t3), np.sin(t3)
        sign = self._sign
        first = along_a * (c2 * c3)[..., None] + along_b * (sign * c2 * s3)[..., None] - along_c * (sign * s2)[..., None]
        second = along_b * c3[..., None] - along_a * (sign * s3)[..., None]
        axes = np.stack((first, second, along_c), axis=2)                            # (count, bones turning, 3 stages, 3)
        axes /= np.sqrt(np.einsum("rksi,rksi->rks", axes, axes))[..., None]
        # w's sign: turned by a mirrored camera frame (w is axial) and by a mirrored bone frame (a positive
        # angle turns the other way), so by the sign of det(R_cw F) alone
        turn = np.where(_determinants(frame) >= 0.0, 1.0, -1.0)
        axes *= turn[..., None, None]
        heads = matrices[:, rotating][:, :, :3, 3] @ np.swapaxes(worlds[:, :3, :3], 1, 2) + worlds[:, None, :3, 3]
        levers = (origin[:, None, :] - heads) @ np.swapaxes(to_camera, 1, 2)        # (count, bones turning, 3)
        w = axes[:, self._bone_index, self._stage_index]                             # (count, rotations, 3)
        lever = levers[:, self._bone_index]
        v = np.stack((w[..., 1] * lever[..., 2] - w[..., 2] * lever[..., 1],
                      w[..., 2] * lever[..., 0] - w[..., 0] * lever[..., 2],
                      w[..., 0] * lever[..., 1] - w[..., 1] * lever[..., 0]), axis=-1)
        return np.swapaxes(np.concatenate((v, w), axis=2), 1, 2)


def _bases(eulers, stages, locations, scales):
    """B = T(location) R(euler) S(scale) of every bone of every rig (count, bones, 4, 4)."""
    cosines, sines = np.cos(eulers), np.sin(eulers)
    count, bones = eulers.shape[:2]
    turns = np.zeros((3, count, bones, 3, 3))            # about x, y, z
    for axis in range(3):
        i, j = (axis + 1) % 3, (axis + 2) % 3
        c, s = cosines[..., axis], sines[..., axis]
        turns[axis, ..., axis, axis] = 1.0
        turns[axis, ..., i, i] = c
        turns[axis, ..., i, j] = -s
        turns[axis, ..., j, i] = s
        turns[axis, ..., j, j] = c
    bone = np.arange(bones)
    first, second, third = (turns[stages[:, k], :, bone].swapaxes(0, 1) for k in range(3))
    rotation = third @ second @ first
    bases = np.zeros((count, bones, 4, 4))
    np.multiply(rotation, scales[..., None, :], out=bases[..., :3, :3])
    bases[..., :3, 3] = locations
    bases[..., 3, 3] = 1.0
    return bases


def _determinants(matrices):
    """det of each 3 x 3 matrix of a stack (..., 3, 3), written out (np.linalg.det factorises each)."""
    (a, b, c), (d, e, f), (g, h, i) = (matrices[..., row, :].T for row in range(3))
    return (a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)).T


def structure_of(parents: Sequence[int], orders: Sequence[str], dofs, eye: int) -> ChainStructure:
    """The ``ChainStructure`` of a chain given as plain sequences (``dofs``: (bone, stage, axis) each)."""
    return ChainStructure(tuple(int(p) for p in parents), tuple(orders), tuple(tuple(int(x) for x in d) for d in dofs),
                          int(eye))
