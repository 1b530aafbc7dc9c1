"""Quaternion arithmetic on stacked channel values (w, x, y, z), vectorised numpy: Blender's ``a @ b``,
the conjugate, the unit quaternion, one hemisphere from frame to frame, and the quaternions of
Euler angles. ``pose.py`` (the chain's rotation channels) and ``layer.py`` (the gaze layer's
offsets) both use it.
"""

import numpy as np

from .errors import RigError

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
_CONJUGATE = np.array([1.0, -1.0, -1.0, -1.0])


def product(a, b):
    """Hamilton products of (..., 4) quaternions, Blender's ``a @ b``."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    return np.concatenate([aw * bw - np.sum(av * bv, axis=-1, keepdims=True), aw * bv + bw * av + np.cross(av, bv)],
                          axis=-1)


def conjugate(q):
    return q * _CONJUGATE


def normalized(q):
    """(..., 4) unit quaternions; RigError for a zero one (it is no rotation)."""
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise RigError("a quaternion channel is zero (0, 0, 0, 0): it is no rotation")
    return q / norm


def one_hemisphere(q, previous=None):
    """(F, 4) ``q`` with rows flipped so each agrees in sign with the one before (the first with
    ``previous``, default the identity), as ``Quaternion.make_compatible`` keeps them."""
    q = np.asarray(q, dtype=float)
    before = np.concatenate(([IDENTITY if previous is None else np.asarray(previous, dtype=float)], q[:-1]))
    flips = np.sign(np.einsum("ij,ij->i", q, before))
    flips[flips == 0] = 1.0
    return q * np.cumprod(flips)[:, None]


def of_euler(angles, order, prior=None):
    """Quaternions (F, 4) of Euler angles (F, 3) in ``order`` (Blender's: the first letter applied
    first), in one hemisphere from the first (which is in ``prior``'s, or its own)."""
    angles = np.asarray(angles, dtype=float)
    q = None
    for letter in order:                                  # q = q_third q_second q_first
        k = "XYZ".index(letter)
        half = 0.5 * angles[:, k]
        elemental = np.zeros((len(angles), 4))
        elemental[:, 0] = np.cos(half)
        elemental[:, 1 + k] = np.sin(half)
        q = elemental if q is None else product(elemental, q)
    return one_hemisphere(q, prior if prior is not None else q[0])
