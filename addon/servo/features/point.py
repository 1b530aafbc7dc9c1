"""Point feature: normalized image coordinates (x, y) and their interaction matrix (eq. 14).

Several points stacked (eq. 13) describe a segment or a polygon such as the four
corners of a painting.
"""

import math

import numpy as np

from ..errors import ServoError, finite_array
from .feature import Feature

MIN_DEPTH = 1e-6
#: A point seen more than atan(100) = 89.4 degrees off the eye's axis lies almost in its image plane:
#: it is outside any image, and its normalized coordinates (x = X / Z) blow up (an eye camera set up
#: looking at the floor saw a ball at a depth of 2e-6 m: an error of 1e6).
MAX_SLOPE = 100.0
IN_IMAGE_PLANE = ("a target point lies almost in the eye's image plane (more than 89 degrees off where the "
                  "eye looks), so no image can show it: check that the eye camera looks out of the face")


def _check_slope(X, Y, Z):
    if X * X + Y * Y > (MAX_SLOPE * Z) ** 2:
        raise ServoError(IN_IMAGE_PLANE)


def point_interaction(x, y, depth):
    """The 2x6 interaction matrix of eq. 14 for the image point (x, y) at depth Z."""
    inv_z = 1.0 / depth
    return np.array([
        [-inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y],
        [0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x],
    ])


def point_rows(X, Y, Z):
    """(x, y, rows) of one camera-frame point in plain floats: its normalized coordinates and the two
    rows of eq. 14 flattened (12 floats), checked as ``point_feature`` checks them (the form every frame
    of a bake stacks: ``servo.tasks``' row forms)."""
    if not math.isfinite(X + Y + Z):
        raise ServoError("point contains NaN or infinite values")
    if Z <= MIN_DEPTH:
        raise ServoError("the target point is behind the eye or on the eye itself (depth <= 0)")
    _check_slope(X, Y, Z)
    inv_z = 1.0 / Z
    x, y = X * inv_z, Y * inv_z
    return x, y, [-inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y,
                  0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x]


def point_feature(point):
    """Feature of one 3D point given in the camera frame."""
    x, y, rows = point_rows(*finite_array(point, "point", (3,)).tolist())
    return Feature(np.array((x, y)), np.array(rows).reshape(2, 6))


def points_rows(points):
    """(values, rows) of N camera-frame points (lists of 3 floats) in plain floats: (x1, y1, x2, y2, ...)
    and their rows of eq. 14 flattened (12 floats a point), each point checked in front of the eye."""
    values, rows = [], []
    for X, Y, Z in points:
        if not math.isfinite(X + Y + Z):
            raise ServoError("a target point contains NaN or infinite values")
        if Z <= MIN_DEPTH:
            raise ServoError("a target point is behind the eye or on the eye itself (depth <= 0)")
        _check_slope(X, Y, Z)
        inv_z = 1.0 / Z
        x, y = X * inv_z, Y * inv_z
        values += (x, y)
        rows += (-inv_z, 0.0, x * inv_z, x * y, -(1.0 + x * x), y,
                 0.0, -inv_z, y * inv_z, 1.0 + y * y, -x * y, -x)
    return values, rows


def points_feature(points):
    """Features of N points (N, 3) in the camera frame, stacked as (x1, y1, x2, y2, ...) (eq. 13)."""
    points = finite_array(points, "points", (None, 3))
    if len(points) == 0:
        raise ServoError("no points given")
    values, rows = points_rows(points.tolist())
    return Feature(np.array(values), np.array(rows).reshape(-1, 6))


def points_values(points):
    """(x1, y1, x2, y2, ...) of N camera-frame points (lists of 3 floats) as a list, checked as
    ``points_rows`` (without the rows: what a bake keys after each step)."""
    values = []
    for X, Y, Z in points:
        if not (Z > MIN_DEPTH and math.isfinite(X + Y + Z)):
            if not math.isfinite(X + Y + Z):
                raise ServoError("a target point contains NaN or infinite values")
            raise ServoError("a target point is behind the eye or on the eye itself (depth <= 0)")
        _check_slope(X, Y, Z)
        inv_z = 1.0 / Z
        values += (X * inv_z, Y * inv_z)
    return values


def points_value(points):
    """(x1, y1, x2, y2, ...) of N points (N, 3) in the camera frame: the value of ``points_feature`` (and of
    ``point_feature`` for one), without the interaction matrix."""
    return np.array(points_values(np.asarray(points, dtype=float).reshape(-1, 3).tolist()))
