"""Sphere feature: its outline in the image, an ellipse (general form of eq. 15).

The rays tangent to a sphere of centre X0 and radius R form the cone
(d . X0)^2 = |d|^2 (|X0|^2 - R^2), d = (x, y, 1); its image is an ellipse whose moments
vary as those of a planar region on the limb plane 1/Z = A x + B y + C with
(A, B, C) = X0 / (|X0|^2 - R^2) (see ``ellipse.py``).

Eq. 15 of the paper is the centred case; there its third column reads pi R^2 / z_d, but
the area of a centred disk varies as 2 a / Z (finite differences agree with this module).
"""

import math

import numpy as np

from ..errors import ServoError, finite_array
from .ellipse import Ellipse, centroid_area_values, ellipse_feature
from .feature import Feature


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
    """Feature of a sphere (centre in the camera frame): see ``ellipse_feature`` for ``form``.

    The centroid forms (every frame of a bake) take the outline in closed form, in scalar
    arithmetic: with k = |X0|^2 - R^2 and the cone's conic M = X0 X0^T - k I, the outline's
    centre is (X Z, Y Z) / (Z^2 - R^2), its shape matrix S = -Q / (M_33 + b . centre)
    (Q = M[:2, :2], b = M[:2, 2]) and its covariance S^-1 / 4, as ``Ellipse.from_conic``.
    """
    if form not in ("CENTROID_AREA", "CENTROID_RADIUS"):
        ellipse, plane = sphere_ellipse(centre, radius)
        return ellipse_feature(ellipse, plane, form)
    values, rows = sphere_rows(*checked_sphere(centre, radius), form)
    return Feature(np.array(values), np.array(rows).reshape(3, 6))


def sphere_value(centre, radius, form="CENTROID_AREA"):
    """The value s of ``sphere_feature`` for the centroid forms, without its interaction matrix: (xc, yc, a)
    or (xc, yc, sqrt(a / pi)) (what a bake keys after each step: the error seen, not its rate)."""
    return np.array(sphere_rows(*checked_sphere(centre, radius), form, False)[0])


def sphere_rows(X, Y, Z, radius, form="CENTROID_AREA", with_interaction=True):
    """(values, rows) of a sphere (centre X, Y, Z in the camera frame, plain floats) in a centroid form:
    (xc, yc, a) or (xc, yc, sqrt(a / pi)) and their interaction rows flattened (18 floats; None without
    ``with_interaction``), checked as ``sphere_feature`` checks them."""
    if form not in ("CENTROID_AREA", "CENTROID_RADIUS"):
        raise ServoError(f"sphere_value takes the centroid forms 'CENTROID_AREA' or 'CENTROID_RADIUS', got {form!r}")
    area, xc, yc, sxx, sxy, syy, plane = _outline(*_checked_floats(X, Y, Z, radius))
    radius_form = form == "CENTROID_RADIUS"
    values = [xc, yc, math.sqrt(area / math.pi) if radius_form else area]
    if not with_interaction:
        return values, None
    return values, centroid_area_values(area, xc, yc, sxx, sxy, syy, plane, radius_form)


def _outline(X, Y, Z, radius):
    """(area, xc, yc, sxx, sxy, syy, limb plane (A, B, C)) of a sphere's outline, in closed form."""
    r2 = radius * radius
    k = X * X + Y * Y + Z * Z - r2
    q11, q12, q22 = X * X - k, X * Y, Y * Y - k                 # Q = M[:2, :2]
    b1, b2 = X * Z, Y * Z
    det_q = q11 * q22 - q12 * q12                               # = k (Z^2 - R^2) > 0
    xc = -(q22 * b1 - q12 * b2) / det_q
    yc = -(q11 * b2 - q12 * b1) / det_q
    value_at_centre = Z * Z - k + b1 * xc + b2 * yc
    if not (det_q > 0.0 and value_at_centre > 0.0 and -q11 > 0.0):
        raise ServoError("the outline in the image is not an ellipse (the target is not entirely in front of the eye)")
    # S = -Q / v; covariance S^-1 / 4 = -v Q^-1 / 4; area pi / sqrt(det S) = pi v / sqrt(det Q)
    scale = -value_at_centre / (4.0 * det_q)
    area = math.pi * value_at_centre / math.sqrt(det_q)
    return area, xc, yc, scale * q22, -scale * q12, scale * q11, (X / k, Y / k, Z / k)


def checked_sphere(centre, radius):
    """(X, Y, Z, R) as floats, with ``sphere_ellipse``'s checks and words."""
    try:
        X, Y, Z = (float(v) for v in np.asarray(centre, dtype=float).reshape(3))
        radius = float(radius)
    except (TypeError, ValueError) as exc:
        raise ServoError(f"the sphere centre must be 3 numbers and its radius a number, got {centre!r}, {radius!r}") from exc
    return _checked_floats(X, Y, Z, radius)


def _checked_floats(X, Y, Z, radius):
    """``checked_sphere`` of floats already."""
    if not math.isfinite(X + Y + Z + radius):
        raise ServoError("the sphere centre or radius contains NaN or infinite values")
    if radius <= 0.0:
        raise ServoError(f"the sphere radius must be positive, got {radius}")
    if X * X + Y * Y + Z * Z - radius * radius <= 1e-12:
        raise ServoError("the eye is inside the target sphere")
    if Z <= radius:
        raise ServoError("the target sphere is not entirely in front of the eye")
    return X, Y, Z, radius
