"""``addon/rig/quaternions.py`` (the one quaternion module of the rig layer) against mathutils."""

import numpy as np
import pytest
from mathutils import Euler, Quaternion

from addon.rig import quaternions as Q
from addon.rig.errors import RigError


def test_products_conjugates_and_euler_quaternions_are_blenders():
    rng = np.random.default_rng(7)
    a, b = Q.normalized(rng.normal(size=(20, 4))), Q.normalized(rng.normal(size=(20, 4)))
    np.testing.assert_allclose(Q.product(a, b), [tuple(Quaternion(x) @ Quaternion(y)) for x, y in zip(a, b)], atol=1e-6)
    np.testing.assert_allclose(Q.conjugate(a), [tuple(Quaternion(x).conjugated()) for x in a], atol=1e-7)
    angles = rng.uniform(-3, 3, size=(20, 3))
    for order in ("XYZ", "ZXY", "YZX"):
        ours = Q.of_euler(angles, order)
        theirs = np.array([tuple(Euler(row, order).to_quaternion()) for row in angles])
        np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", ours, theirs)), 1.0, atol=1e-6)   # the same rotations


def test_one_hemisphere_is_what_make_compatible_keeps():
    rng = np.random.default_rng(8)
    walk = Q.normalized(np.cumsum(rng.normal(scale=0.3, size=(50, 4)), axis=0) + (3, 0, 0, 0))
    flipped = walk * rng.choice([-1.0, 1.0], size=(50, 1))
    kept = Q.one_hemisphere(flipped)
    expected, before = [], Quaternion((1.0, 0.0, 0.0, 0.0))
    for row in flipped:
        q = Quaternion(row)
        q.make_compatible(before)
        expected.append(tuple(q))
        before = q
    np.testing.assert_allclose(kept, expected, atol=1e-6)
    with pytest.raises(RigError, match="zero"):
        Q.normalized(np.zeros((1, 4)))
