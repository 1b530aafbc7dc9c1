"""Many copies of one chain's kinematics at once (``servo.chain_stack.ChainStack``): the camera pose each
rig's forward kinematics gives (against a plain one-rig product of T R S matrices), and J (eq. 5) against
finite differences of that pose, for every Euler order, a root that translates, mirrored frames and
scaled bones."""

import numpy as np
import pytest

from addon.servo.camera import BLENDER_TO_CAMERA
from addon.servo.chain_stack import ChainStack, structure_of
from synthetic import random_rotation, rotation

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def _rotation(angles, order):
    """R = R_C R_B R_A for the order "ABC" (A applied first), each turn by Rodrigues' formula."""
    R = np.eye(3)
    for letter in order:
        axis = "XYZ".index(letter)
        R = rotation(np.eye(3)[axis] * angles[axis]) @ R
    return R


def _affine(rotation=np.eye(3), translation=(0.0, 0.0, 0.0)):
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = rotation, translation
    return M


def _random_rotation(rng):
    return random_rotation(rng)


def _chain(rng, bones=5, translation=False):
    """A chain's structure: the bones from the root to the eye (the last), random Euler orders, every bone 1
    to 3 rotation DoFs (the root also its location when ``translation``), q in a shuffled order."""
    parents = [-1] + list(range(bones - 1))
    orders = [ORDERS[k] for k in rng.integers(0, len(ORDERS), bones)]
    dofs = []
    for bone in range(bones):
        axes = sorted(rng.choice(3, size=int(rng.integers(1, 4)), replace=False).tolist())
        dofs += [(bone, orders[bone].index("XYZ"[axis]), -1) for axis in axes]
        if bone == 0 and translation:
            dofs += [(0, -1, axis) for axis in range(3)]
    rng.shuffle(dofs)                              # (q's order need not be the bones')
    structure = structure_of(parents, orders, dofs, bones - 1)
    return structure


def _constants(rng, structure, count, scaled=True):
    bones = len(structure.parents)
    rest = np.array([[_affine(_random_rotation(rng), rng.normal(0.0, 0.3, 3)) for _ in range(bones)]
                     for _ in range(count)])
    camera = np.array([_affine(_random_rotation(rng), rng.normal(0.0, 0.1, 3)) for _ in range(count)])
    locations = rng.normal(0.0, 0.05, (count, bones, 3))
    scales = rng.uniform(0.8, 1.25, (count, bones, 1)) * np.ones(3) if scaled else np.ones((count, bones, 3))
    return rest, camera, locations, scales


def _camera_world(structure, rest, camera, locations, scales, euler, root, world, parent):
    """One rig's eye camera world matrix by plain products (the reference)."""
    matrices = []
    for bone, above in enumerate(structure.parents):
        frame = (matrices[above] if above >= 0 else parent) @ rest[bone]
        location = root if (bone == 0 and root is not None) else locations[bone]
        basis = _affine(_rotation(euler[bone], structure.orders[bone]) * scales[bone], location)
        matrices.append(frame @ basis)
    return world @ matrices[structure.eye] @ camera


def _camera_frame(matrix):
    linear = matrix[:3, :3] / np.linalg.norm(matrix[:3, :3], axis=0)
    return linear @ BLENDER_TO_CAMERA, matrix[:3, 3]


def _with_q(structure, euler, root, q):
    """The Euler angles and root location of joint vector q (the DoFs in ``structure.dofs``' order)."""
    euler, root = euler.copy(), None if root is None else root.copy()
    for value, (bone, stage, axis) in zip(q, structure.dofs):
        if stage >= 0:
            euler[bone, "XYZ".index(structure.orders[bone][stage])] = value
        else:
            root[axis] = value
    return euler, root


def _q_of(structure, euler, root):
    return np.array([euler[bone, "XYZ".index(structure.orders[bone][stage])] if stage >= 0 else root[axis]
                     for bone, stage, axis in structure.dofs])


def _log(rotation):
    """The rotation vector (axis times angle) of a rotation matrix near the identity."""
    angle = np.arccos(np.clip((np.trace(rotation) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0], rotation[1, 0] - rotation[0, 1]])
    return axis * (0.5 if angle < 1e-12 else angle / (2.0 * np.sin(angle)))


def _numeric_twists(structure, constants, euler, root, world, parent, h=1e-6):
    """J by central differences of the reference camera pose: v = R^T do / dq, w from log(R0^T R1) (a mirrored
    camera frame makes w change sign, as the axial vector it is)."""
    q = _q_of(structure, euler, root)
    R, _ = _camera_frame(_camera_world(structure, *constants, euler, root, world, parent))
    columns = []
    for k in range(q.size):
        poses = []
        for sign in (-1.0, 1.0):
            moved = q.copy()
            moved[k] += sign * h
            poses.append(_camera_frame(_camera_world(structure, *constants, *_with_q(structure, euler, root, moved),
                                                     world, parent)))
        (R0, o0), (R1, o1) = poses
        columns.append(np.concatenate([R.T @ (o1 - o0) / (2 * h), _log(R0.T @ R1) / (2 * h)]))
    return np.array(columns).T


@pytest.mark.parametrize("translation", [False, True])
@pytest.mark.parametrize("mirrored", [False, True])
@pytest.mark.parametrize("seed", [1, 2])
def test_each_rig_of_the_stack_has_its_own_camera_pose_and_j(translation, mirrored, seed):
    rng = np.random.default_rng(11 * seed + 2 * translation + 4 * mirrored)
    structure = _chain(rng, bones=5, translation=translation)
    count = 6
    rest, camera, locations, scales = _constants(rng, structure, count)
    stack = ChainStack(structure, rest, camera, locations, scales)
    eulers = rng.uniform(-0.8, 0.8, (count, 5, 3))
    roots = rng.normal(0.0, 0.2, (count, 3)) if translation else None
    worlds = np.array([_affine(_random_rotation(rng) * rng.uniform(0.5, 2.0), rng.normal(0.0, 3.0, 3))
                       for _ in range(count)])
    if mirrored:                                   # (every other rig: a negative scale)
        worlds[::2, :3, 0] *= -1.0
    parents = np.array([_affine(_random_rotation(rng), rng.normal(0.0, 0.5, 3)) for _ in range(count)])
    J, R_wc, origin = stack.views(eulers, roots, worlds, parents)
    assert J.shape == (count, 6, len(structure.dofs)) and R_wc.shape == (count, 3, 3) and origin.shape == (count, 3)
    for r in range(count):
        constants = (rest[r], camera[r], locations[r], scales[r])
        root = None if roots is None else roots[r]
        reference = _camera_world(structure, *constants, eulers[r], root, worlds[r], parents[r])
        R_expected, o_expected = _camera_frame(reference)
        np.testing.assert_allclose(R_wc[r], R_expected, atol=1e-12)
        np.testing.assert_allclose(origin[r], o_expected, atol=1e-12)
        numeric = _numeric_twists(structure, constants, eulers[r], root, worlds[r], parents[r])
        np.testing.assert_allclose(J[r], numeric, atol=1e-7 * max(1.0, np.abs(numeric).max()))


def test_a_mirrored_camera_frame_and_a_mirrored_bone_frame_turn_w_as_finite_differences_do():
    """The axial sign: a rig whose root's parent frame is mirrored (its bones' frames too) and whose camera
    offset mirrors the camera back; and one whose camera alone is mirrored."""
    rng = np.random.default_rng(5)
    structure = _chain(rng, bones=4)
    count = 4
    rest, camera, locations, scales = _constants(rng, structure, count, scaled=False)
    parents = np.array([_affine(_random_rotation(rng), rng.normal(0.0, 0.5, 3)) for _ in range(count)])
    parents[0, :3, 1] *= -1.0                      # the bones' frames mirrored ...
    camera[0, :3, 2] *= -1.0                       # ... the camera mirrored back
    camera[1, :3, 0] *= -1.0                       # the camera alone mirrored
    parents[2, :3, 2] *= -1.0                      # the bones and the camera mirrored
    stack = ChainStack(structure, rest, camera, locations, scales)
    eulers = rng.uniform(-0.6, 0.6, (count, 4, 3))
    worlds = np.array([_affine(_random_rotation(rng), rng.normal(0.0, 1.0, 3)) for _ in range(count)])
    J, _, _ = stack.views(eulers, None, worlds, parents)
    for r in range(count):
        numeric = _numeric_twists(structure, (rest[r], camera[r], locations[r], scales[r]), eulers[r], None,
                                  worlds[r], parents[r])
        np.testing.assert_allclose(J[r], numeric, atol=1e-7 * max(1.0, np.abs(numeric).max()))
