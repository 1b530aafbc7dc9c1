"""A point the eye does not see (issue 13; the feature is tested here, the rig layer does not use it
yet: targets behind the eye are still refused, see the README): outside the image, or behind the eye. Its perspective
coordinates x = X / Z blow up at the image plane and flip sign behind it; its spherical projection
u = X / |X| stays defined all around the eye. Eye Servo uses u's azimuthal equidistant coordinates

    s = theta (u_x, u_y) / rho,   rho = sqrt(u_x^2 + u_y^2),  theta = atan2(rho, u_z)

(theta: the angle between the point and the line of sight): two rows like (x, y), equal to them to
first order near the axis, finite up to theta = pi. Their interaction matrix, for a static point at
distance r, is s' = M u' with the spherical projection's

    u' = L_u v,   L_u = [ (u u^T - I) / r ,  [u]x ]      (3 x 6, camera twist (v, w))
    M = ds/du = (a / rho) [ (u_z / rho) a^T , -rho ] + theta [ I / rho - a a^T / rho^3 , 0 ],  a = (u_x, u_y)

A point exactly behind the eye (rho < RHO_MIN) has no azimuth: it is taken as lying to the image's
right (+x), so the eye turns one way and keeps turning that way.

Near the back of the eye, s moves theta / sin(theta) times faster across its azimuth than along
it (an azimuth is unstable there); ``conditioned`` scales that direction by sin(theta) / theta in
both the error and the interaction (a task metric, as eq. 6's combination matrix), so the law
turns the eye toward the point at the speed of its angle, not one of its weak directions.
"""

import math

import numpy as np

from ..errors import ServoError, finite_array

#: below this rho (sin of the angle from the line of sight, or from straight behind) the azimuth is
#: taken as +x
RHO_MIN = 1e-3


def equidistant_value(direction):
    """s (2,) of a direction (3,) in the camera frame (any length but 0)."""
    x, y, z = (float(v) for v in direction)
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0.0:
        raise ServoError("the target point is on the eye itself")
    x, y, z = x / norm, y / norm, z / norm
    rho = math.hypot(x, y)
    theta = math.atan2(rho, z)
    if rho < RHO_MIN:
        return np.array((theta, 0.0)) if z < 0.0 else np.array((x, y))
    return np.array((theta * x / rho, theta * y / rho))


def equidistant_of_image_point(desired):
    """s* of the perspective image point (x*, y*): the equidistant coordinates of its ray."""
    x, y = finite_array(desired, "desired image point", (2,)).tolist()
    return equidistant_value((x, y, 1.0))


def equidistant_feature(point):
    """(s (2,), L (2, 6)) of a static 3D ``point`` given in the camera frame."""
    X, Y, Z = finite_array(point, "point", (3,)).tolist()
    r = math.sqrt(X * X + Y * Y + Z * Z)
    if r == 0.0:
        raise ServoError("the target point is on the eye itself")
    u = np.array((X / r, Y / r, Z / r))
    ux, uy, uz = u.tolist()
    rho = math.hypot(ux, uy)
    theta = math.atan2(rho, uz)
    if rho < RHO_MIN:                        # no azimuth: take it on the image's right
        a = np.array((RHO_MIN, 0.0))
        rho = RHO_MIN
        if uz > 0.0:
            theta = RHO_MIN
    else:
        a = np.array((ux, uy))
    value = theta * a / rho
    M = np.zeros((2, 3))
    M[:, :2] = np.outer(a / rho, (uz / rho) * a) + theta * (np.eye(2) / rho - np.outer(a, a) / rho ** 3)
    M[:, 2] = -a
    L_u = np.zeros((3, 6))
    L_u[:, :3] = (np.outer(u, u) - np.eye(3)) / r
    L_u[:, 3:] = np.array(((0.0, -uz, uy), (uz, 0.0, -ux), (-uy, ux, 0.0)))
    return value, M @ L_u


def conditioned(value, interaction):
    """(W e, W L) with W = R diag(1, sin(theta) / theta) R^T, R = [a, a_perp] the azimuth's frame of
    ``value`` = theta a (see the module docstring); unchanged near the line of sight."""
    theta = math.hypot(value[0], value[1])
    if theta < 1e-6:
        return value, interaction
    a = np.asarray(value, dtype=float) / theta
    across = np.array((-a[1], a[0]))
    shrink = math.sin(theta) / theta if theta > 1e-3 else 1.0
    shrink = max(shrink, RHO_MIN)
    W = np.outer(a, a) + shrink * np.outer(across, across)
    return W @ value, W @ interaction
