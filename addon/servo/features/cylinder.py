"""Cylinder feature: the (rho, theta) of its two limb lines.

The limbs of a cylinder (axis through P0 along u, radius R) are the two generatrices
where the planes through the eye touch it. As for a sphere, a point of the occluding
contour moves normal to the outline like a fixed point, so each limb's interaction
matrix is that of a fixed 3D line (``line.py``).
"""

import numpy as np

from ..errors import ServoError, finite_array
from .feature import stack_features
from .line import line_feature


def cylinder_limbs(point, direction, radius):
    """Two (point, direction) pairs: the cylinder's limb lines, in the camera frame."""
    point = finite_array(point, "cylinder axis point", (3,))
    direction = finite_array(direction, "cylinder axis direction", (3,))
    radius = float(finite_array(radius, "cylinder radius", ()))
    if radius <= 0.0:
        raise ServoError(f"the cylinder radius must be positive, got {radius}")
    length = np.linalg.norm(direction)
    if length < 1e-12:
        raise ServoError("the cylinder axis has no direction (zero vector)")
    u = direction / length
    foot = point - (point @ u) * u          # axis point closest to the eye
    to_eye = -foot
    distance = np.linalg.norm(to_eye)
    if distance <= radius * (1.0 + 1e-9):
        raise ServoError("the eye is inside the target cylinder")
    w = to_eye / distance
    w_perp = np.cross(u, w)
    along = radius * radius / distance
    across = radius * np.sqrt(1.0 - (radius / distance) ** 2)
    return [(foot + along * w + sign * across * w_perp, u) for sign in (1.0, -1.0)]


def cylinder_feature(point, direction, radius, reference_thetas=(None, None)):
    """Feature (rho1, theta1, rho2, theta2) of a cylinder given in the camera frame."""
    limbs = cylinder_limbs(point, direction, radius)
    return stack_features(
        line_feature(p, u, reference) for (p, u), reference in zip(limbs, reference_thetas)
    )
