"""Sphere feature: its outline in the image, an ellipse (general form of eq. 15).

The rays tangent to a sphere of centre X0 and radius R form the cone
(d . X0)^2 = |d|^2 (|X0|^2 - R^2), d = (x, y, 1); its image is an ellipse whose moments
vary as those of a planar region on the limb plane 1/Z = A x + B y + C with
(A, B, C) = X0 / (|X0|^2 - R^2) (see ``ellipse.py``).

Eq. 15 of the paper is the centred case; there its third column reads pi R^2 / z_d, but
the area of a centred disk varies as 2 a / Z (finite differences agree with this module).
"""

import numpy as np

from ..errors import ServoError, finite_array
from .ellipse import Ellipse, ellipse_feature


def sphere_ellipse(centre, radius):
    """The image ellipse of a sphere and its limb plane (A, B, C)."""
    centre = finite_array(centre, "sphere centre", (3,))
    radius = float(finite_array(radius, "sphere radius", ()))
    if radius <= 0.0:
        raise ServoError(f"the sphere radius must be positive, got {radius}")
    k = centre @ centre - radius * radius
    if k <= 1e-12:
        raise ServoError("the eye is inside the target sphere")
    if centre[2] <= radius:
        raise ServoError("the target sphere is not entirely in front of the eye")
    conic = np.outer(centre, centre) - k * np.eye(3)
    return Ellipse.from_conic(conic), centre / k


def sphere_feature(centre, radius, form="CENTROID_AREA"):
    """Feature of a sphere (centre in the camera frame): see ``ellipse_feature`` for ``form``."""
    ellipse, plane = sphere_ellipse(centre, radius)
    return ellipse_feature(ellipse, plane, form)
