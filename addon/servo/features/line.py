"""Straight-line feature (rho, theta) of a 3D line and its interaction matrix.

The image line is x cos(theta) + y sin(theta) = rho in normalized coordinates. Its
interaction matrix (Espiau, Chaumette, Rives 1992; ViSP's ``vpFeatureLine``) needs a
plane A X + B Y + C Z + D = 0 that contains the 3D line and misses the optical centre:

    L_rho   = [l_r cos, l_r sin, -l_r rho, (1 + rho^2) sin, -(1 + rho^2) cos, 0]
    L_theta = [l_t cos, l_t sin, -l_t rho, -rho cos, -rho sin, -1]

with l_r = (A rho cos + B rho sin + C) / D and l_t = (A sin - B cos) / D.
(rho, theta) and (-rho, theta + pi) are the same line: ``reference_theta`` picks the
branch nearest to it, so a task error stays continuous.
"""

import numpy as np

from ..errors import ServoError, finite_array
from .feature import Feature


def wrap_angle(angle):
    """Angle wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def line_feature(point, direction, reference_theta=None):
    """Feature (rho, theta) of the 3D line through ``point`` along ``direction`` (camera frame)."""
    point = finite_array(point, "line point", (3,))
    direction = finite_array(direction, "line direction", (3,))
    length = np.linalg.norm(direction)
    if length < 1e-12:
        raise ServoError("the line has no direction (zero vector)")
    direction = direction / length
    normal = np.cross(point, direction)  # normal of the plane through the eye and the line
    n_xy = np.hypot(normal[0], normal[1])
    if np.linalg.norm(normal) < 1e-9 * max(1.0, np.linalg.norm(point)):
        raise ServoError("the line passes through the eye, so it projects to a single point")
    if n_xy < 1e-9 * np.linalg.norm(normal):
        raise ServoError("the line lies in a plane parallel to the image, through the eye; it does not project to an image line")
    theta = np.arctan2(normal[1], normal[0])
    rho = -normal[2] / n_xy
    if reference_theta is not None:
        if abs(wrap_angle(theta + np.pi - reference_theta)) < abs(wrap_angle(theta - reference_theta)):
            theta, rho = theta + np.pi, -rho
        theta = reference_theta + wrap_angle(theta - reference_theta)
    else:
        theta = wrap_angle(theta)
    # A plane holding the line and missing the eye: normal n x u, at distance |n|^2.
    plane_normal = np.cross(normal, direction)
    A, B, C = plane_normal
    D = -plane_normal @ point
    c, s = np.cos(theta), np.sin(theta)
    l_rho = (A * rho * c + B * rho * s + C) / D
    l_theta = (A * s - B * c) / D
    L = np.array([
        [l_rho * c, l_rho * s, -l_rho * rho, (1.0 + rho * rho) * s, -(1.0 + rho * rho) * c, 0.0],
        [l_theta * c, l_theta * s, -l_theta * rho, -rho * c, -rho * s, -1.0],
    ])
    return Feature(np.array([rho, theta]), L)
