"""The chain Jacobian J(q) from pose matrices (eq. 5), and the chain's own forward kinematics.

A pose bone's armature-space matrix is M = P B, with B = T(location) R(q) S(scale) its
basis and P the frame the basis acts in (parent pose, rest offset). For Euler angles in
order "ABC" (A applied first, R = R_C R_B R_A) the angular velocity in P is

    w = c' u_C + b' R_C u_B + a' R_C R_B u_A,

so each rotation DoF is a revolute joint about a world axis through the bone's head, and
each root translation DoF a prismatic joint along P's axis. ``addon.servo.camera_jacobian``
turns those into the camera twist (camera frame).

``ChainModel`` recomputes the chain's matrices from q alone (rest offsets, the root's
parent pose and the camera offset read once), so a bake need not write the pose and
re-evaluate the armature every frame. It is exact for the usual bone settings; ``exact``
says when it is not (inherit options, a scene that depends on the chain's pose).
"""

import numpy as np

from ..servo import BLENDER_TO_CAMERA, camera_jacobian
from ..servo.kinematics import camera_twist_jacobian

UNIT = np.eye(3)
AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def _elemental_parts():
    """Per axis k: the rotation about k by angle t is FIXED[k] + cos t COSINE[k] + sin t SINE[k]."""
    fixed, cosine, sine = np.zeros((3, 3, 3)), np.zeros((3, 3, 3)), np.zeros((3, 3, 3))
    for k in range(3):
        i, j = (k + 1) % 3, (k + 2) % 3
        fixed[k, k, k] = 1.0
        cosine[k, i, i] = cosine[k, j, j] = 1.0
        sine[k, i, j], sine[k, j, i] = -1.0, 1.0
    return fixed, cosine, sine


_FIXED, _COSINE, _SINE = _elemental_parts()


def _axis_rotation(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def euler_axes(angles, order):
    """3x3 matrix whose column i is the rotation axis of Euler angle i (x, y, z) in the frame P."""
    first, second, third = (AXIS_INDEX[c] for c in order)
    R_third = _axis_rotation(third, angles[third])
    R_second = _axis_rotation(second, angles[second])
    axes = np.empty((3, 3))
    axes[:, third] = UNIT[third]
    axes[:, second] = R_third @ UNIT[second]
    axes[:, first] = R_third @ R_second @ UNIT[first]
    return axes


def camera_frame(camera_world):
    """(R_wc, origin) of a camera's world matrix in the core's convention (x right, y down, z forward)."""
    matrix = np.asarray(camera_world, dtype=float)
    rotation = matrix[:3, :3] / np.linalg.norm(matrix[:3, :3], axis=0)
    return rotation @ BLENDER_TO_CAMERA, matrix[:3, 3].copy()


def basis_matrix(rotation, location, scale):
    """4x4 T(location) R S."""
    basis = np.eye(4)
    basis[:3, :3] = rotation * np.asarray(scale)[None, :]
    basis[:3, 3] = location
    return basis


def basis_inverse(rotation, location, scale):
    """(T R S)^-1 = S^-1 R^T T^-1, written out (np.linalg.inv is slow on 4x4 here)."""
    inverse = np.eye(4)
    linear = rotation.T / np.asarray(scale, dtype=float)[:, None]
    inverse[:3, :3] = linear
    inverse[:3, 3] = -linear @ np.asarray(location, dtype=float)
    return inverse


def chain_jacobian(chain, state, armature_world, pose_matrices, camera_world, locations, scales):
    """J (6 x n) of the eye camera, from the pose matrices of the chain bones (armature space).

    ``locations``/``scales`` are the bones' basis location and scale (the basis rotation
    comes from ``state``).
    """
    axes, pivots = joint_axes(chain, state, armature_world, pose_matrices, locations, scales)
    R_wc, origin = camera_frame(camera_world)
    prismatic = np.array([d.kind == "LOCATION" for d in chain.dofs])
    return camera_jacobian(axes, pivots, prismatic, R_wc, origin), R_wc, origin


def joint_axes(chain, state, armature_world, pose_matrices, locations, scales):
    """World axes (n, 3) and pivots (n, 3) of the chain's DoF, from evaluated pose matrices."""
    armature_world = np.asarray(armature_world, dtype=float)
    frames, heads = [], []
    for b in range(len(chain.bones)):
        world = armature_world @ np.asarray(pose_matrices[b], dtype=float)
        frames.append(world @ basis_inverse(state.bone_rotation(b), locations[b], scales[b]))
        heads.append(world[:3, 3])
    return axes_from_frames(chain, state, frames, heads)


def axes_from_frames(chain, state, frames, heads):
    """World axes and pivots of the DoF, given each bone's world frame P (before its basis) and head."""
    n = chain.size
    axes = np.empty((n, 3))
    pivots = np.empty((n, 3))
    local = {}
    for i, dof in enumerate(chain.dofs):
        b = dof.bone
        P = frames[b]
        pivots[i] = heads[b]
        if dof.kind == "ROTATION":
            if b not in local:
                local[b] = P[:3, :3] @ euler_axes(state.euler[b], chain.orders[b])
            axis = local[b][:, dof.axis]
            axes[i] = axis / np.linalg.norm(axis)
        else:   # a unit of location moves the head along P's (scaled) axis
            axes[i] = P[:3, dof.axis]
    return axes, pivots


class ChainModel:
    """Forward kinematics of the chain from q: armature-space pose matrices and the camera's world matrix.

    Built from the evaluated scene once (rest offsets, the root's parent pose, the camera's
    offset from the eye bone, the bones' location and scale channels); ``update_root`` takes
    the root's parent pose and the armature's world matrix of a new frame. The bake's hot
    path: every bone's rotation (and the axes of its Euler angles) is computed in one pass
    of stacked arrays, then only the parent-to-child products go bone by bone.
    """

    def __init__(self, chain, armature_world, parent_matrix, pose_matrices, camera_world, locations, scales):
        armature = chain.armature.data.bones
        self.chain = chain
        self.locations = np.array(locations, dtype=float).reshape(-1, 3)
        self.scales = np.array(scales, dtype=float).reshape(-1, 3)
        rest_offsets = []
        for index, name in enumerate(chain.bones):
            bone = armature[name]
            rest = np.array(bone.matrix_local)
            if index == 0:
                parent_rest = np.array(bone.parent.matrix_local) if bone.parent else np.eye(4)
            else:
                parent_rest = np.array(armature[chain.bones[index - 1]].matrix_local)
            rest_offsets.append(np.linalg.inv(parent_rest) @ rest)
        self.rest_offsets = np.array(rest_offsets)
        self.armature_world = np.asarray(armature_world, dtype=float)
        self.parent_matrix = np.asarray(parent_matrix, dtype=float)
        eye_world = self.armature_world @ np.asarray(pose_matrices[-1], dtype=float)
        self.camera_offset = np.linalg.inv(eye_world) @ np.asarray(camera_world, dtype=float)
        self.moves_root = any(d.kind == "LOCATION" for d in chain.dofs)
        self.prismatic = np.array([d.kind == "LOCATION" for d in chain.dofs])
        count = len(chain.bones)
        self._bones = np.arange(count)
        # per bone, the axis of its first, second and third elemental rotation (R = R3 R2 R1)
        self._stages = np.array([[AXIS_INDEX[c] for c in order] for order in chain.orders]).T
        rotation = [(i, d.bone, d.axis) for i, d in enumerate(chain.dofs) if d.kind == "ROTATION"]
        self._rotation_slots = np.array([r[0] for r in rotation], dtype=int)
        self._rotation_bones = np.array([r[1] for r in rotation], dtype=int)
        self._rotation_axes = np.array([r[2] for r in rotation], dtype=int)
        location = [(i, d.axis) for i, d in enumerate(chain.dofs) if d.kind == "LOCATION"]
        self._location_slots = np.array([r[0] for r in location], dtype=int)
        self._location_axes = np.array([r[1] for r in location], dtype=int)
        stages = self._stages
        self._fixed, self._cosine, self._sine = _FIXED[stages], _COSINE[stages], _SINE[stages]
        # _pick[k][b] keeps column stages[k][b] of a matrix (right product); the third angle's axis is constant
        self._pick = np.zeros((3, count, 3, 3))
        for k in range(3):
            self._pick[k, self._bones, stages[k], stages[k]] = 1.0
        self._third_axis = self._pick[2].copy()
        self._bases = np.zeros((count, 4, 4))
        self._bases[:, :3, 3] = self.locations
        self._bases[:, 3, 3] = 1.0
        self._last = None

    @staticmethod
    def exact(chain):
        """None when the model reproduces Blender's evaluation, else the reason it may not."""
        armature = chain.armature.data.bones
        for name in chain.bones:
            bone = armature[name]
            if not bone.use_inherit_rotation or bone.inherit_scale != "FULL" or not bone.use_local_location \
                    or bone.use_relative_parent:
                return f"bone '{name}' does not use the default parent inheritance"
        return None

    def update_root(self, armature_world, parent_matrix):
        self.armature_world = np.asarray(armature_world, dtype=float)
        self.parent_matrix = np.asarray(parent_matrix, dtype=float)

    def _rotations(self, euler):
        """(R, axes): every bone's basis rotation, and the axes of its Euler angles x, y, z (columns), in P.

        Elemental rotation about axis k by (c, s): FIXED[k] + c * COSINE[k] + s * SINE[k]; the
        three stages of every bone at once. The axes: the third angle's is its unit axis, the
        second's the third rotation's column, the first's the product of the outer two's.
        """
        angles = euler[self._bones, self._stages]           # (3, bones): first, second, third
        elemental = self._fixed + np.cos(angles)[:, :, None, None] * self._cosine \
            + np.sin(angles)[:, :, None, None] * self._sine
        first, second, third = elemental
        outer = third @ second
        R = outer @ first
        axes = self._third_axis + third @ self._pick[1] + outer @ self._pick[0]
        return R, axes

    def _forward(self, state):
        """(pose matrices (bones, 4, 4), frames P before each basis, Euler axes in P), armature space.

        The last result is kept (the bake measures a pose, then servoes from it next frame).
        """
        key = (state.key(), self.parent_matrix.tobytes())
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        R, axes = self._rotations(state.euler)
        bases = self._bases.copy()
        bases[:, :3, :3] = R * self.scales[:, None, :]
        if self.moves_root:
            bases[0, :3, 3] = state.location
        offsets = self.rest_offsets @ bases               # rest offset then basis, every bone at once
        matrices = np.empty_like(bases)
        parent = self.parent_matrix
        for index in range(len(self._bones)):             # only the parent-to-child products go one by one
            parent = matrices[index] = parent @ offsets[index]
        parents = np.concatenate((self.parent_matrix[None], matrices[:-1]))
        frames = parents @ self.rest_offsets
        result = (matrices, frames, axes)
        self._last = (key, result)
        return result

    def pose_matrices(self, state):
        """Armature-space matrices of the chain bones for ``state`` (bones, 4, 4)."""
        return self._forward(state)[0]

    def camera_world(self, pose_matrices):
        return self.armature_world @ pose_matrices[-1] @ self.camera_offset

    def jacobian(self, state):
        """(J, R_wc, origin, pose matrices) for ``state``."""
        matrices, frames, local_axes = self._forward(state)
        world = self.armature_world
        R_wc, origin = camera_frame(world @ matrices[-1] @ self.camera_offset)
        axes = np.empty((self.chain.size, 3))
        pivots = np.empty((self.chain.size, 3))
        linear = world[:3, :3]
        if self._rotation_slots.size:
            world_axes = (linear @ frames[:, :3, :3] @ local_axes)[self._rotation_bones, :, self._rotation_axes]
            axes[self._rotation_slots] = world_axes / np.sqrt(np.einsum("ij,ij->i", world_axes, world_axes))[:, None]
            pivots[self._rotation_slots] = (matrices[:, :3, 3] @ linear.T + world[:3, 3])[self._rotation_bones]
        if self._location_slots.size:      # a unit of location moves the root's head along P's (scaled) axis
            axes[self._location_slots] = (linear @ frames[0, :3, :3])[:, self._location_axes].T
            pivots[self._location_slots] = matrices[0, :3, 3] @ linear.T + world[:3, 3]
        J = camera_twist_jacobian(axes, pivots, self.prismatic, R_wc, origin)
        return J, R_wc, origin, matrices
