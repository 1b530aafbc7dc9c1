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
    """Hamilton products of (..., 4) quaternions, Blender's ``a @ b`` (component by component: no
    ``np.cross``, which costs more than the whole product on arrays this narrow)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack((aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + bw * ax + ay * bz - az * by,
                     aw * by + bw * ay + az * bx - ax * bz,
                     aw * bz + bw * az + ax * by - ay * bx), axis=-1)


def conjugate(q):
    return q * _CONJUGATE


def normalized(q):
    """(..., 4) unit quaternions; RigError for a zero one (it is no rotation)."""
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise RigError("a quaternion channel is zero (0, 0, 0, 0): it is no rotation")
    return q / norm


def one_hemisphere(q, previous=None):
    """(F, ..., 4) ``q`` with rows flipped so each agrees in sign with the one before along the first
    axis (the first with ``previous`` (..., 4), default the identity), as
    ``Quaternion.make_compatible`` keeps them."""
    q = np.asarray(q, dtype=float)
    first = np.broadcast_to(IDENTITY if previous is None else np.asarray(previous, dtype=float), q.shape[1:])
    before = np.concatenate((first[None], q[:-1]))
    flips = np.sign((q * before).sum(axis=-1))
    flips[flips == 0] = 1.0
    return q * np.cumprod(flips, axis=0)[..., None]


def of_euler(angles, order, prior=None):
    """Quaternions (F, ..., 4) of Euler angles (F, ..., 3) in ``order`` (Blender's: the first letter
    applied first), in one hemisphere along the first axis from the first (which is in ``prior``'s,
    or its own)."""
    angles = np.asarray(angles, dtype=float)
    half = 0.5 * angles
    cosines, sines = np.cos(half), np.sin(half)
    q = None
    for letter in order:                                  # q = q_third q_second q_first
        k = "XYZ".index(letter)
        elemental = np.zeros(angles.shape[:-1] + (4,))
        elemental[..., 0] = cosines[..., k]
        elemental[..., 1 + k] = sines[..., k]
        q = elemental if q is None else product(elemental, q)
    return one_hemisphere(q, prior if prior is not None else q[0])
