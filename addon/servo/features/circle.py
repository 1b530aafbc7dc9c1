"""Circle feature: the ellipse moments of a 3D circle's image.

A circle of centre X0, unit normal N and radius R lies on the plane N . X = d0 with
d0 = N . X0, i.e. 1/Z = (N . (x, y, 1)) / d0. The ray d = (x, y, 1) meets that plane
at d d0 / (N . d), which is inside the circle when
|d d0 - X0 (N . d)|^2 < R^2 (N . d)^2: a conic, an ellipse when the circle is in front.
"""

import numpy as np

from ..errors import ServoError, finite_array
from .ellipse import Ellipse, ellipse_feature


def circle_ellipse(centre, normal, radius):
    """The image ellipse of a circle and its plane (A, B, C)."""
    centre = finite_array(centre, "circle centre", (3,))
    normal = finite_array(normal, "circle normal", (3,))
    radius = float(finite_array(radius, "circle radius", ()))
    if radius <= 0.0:
        raise ServoError(f"the circle radius must be positive, got {radius}")
    length = np.linalg.norm(normal)
    if length < 1e-12:
        raise ServoError("the circle normal is a zero vector")
    normal = normal / length
    d0 = normal @ centre
    if abs(d0) < 1e-9 * max(1.0, np.linalg.norm(centre)):
        raise ServoError("the circle is seen edge-on (its plane passes through the eye)")
    inside = (d0 * d0) * np.eye(3) - d0 * (np.outer(centre, normal) + np.outer(normal, centre)) \
        + (centre @ centre - radius * radius) * np.outer(normal, normal)
    return Ellipse.from_conic(-inside), normal / d0


def circle_feature(centre, normal, radius, form="MOMENTS"):
    """Feature of a circle (camera frame): see ``ellipse_feature`` for ``form``."""
    ellipse, plane = circle_ellipse(centre, normal, radius)
    return ellipse_feature(ellipse, plane, form)
