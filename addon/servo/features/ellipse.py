"""Ellipse features from image moments, for spheres and circles.

An ellipse in the image is described by its area a, centroid (xc, yc) and normalized
centred second moments n20, n11, n02 (mu_ij / a), the form ViSP's ``vpFeatureEllipse``
uses. Its interaction matrix comes from that of the raw moments m_ij of an image region
whose points lie on the plane 1/Z = A x + B y + C (Chaumette, "Image moments: a general
and useful set of features for visual servoing", IEEE T-RO 2004, eq. 13):

    m_vx = -i (A m_ij + B m_i-1,j+1 + C m_i-1,j) - A m_ij
    m_vy = -j (A m_i+1,j-1 + B m_ij + C m_i,j-1) - B m_ij
    m_vz = (i + j + 3)(A m_i+1,j + B m_i,j+1 + C m_ij) - C m_ij
    m_wx = (i + j + 3) m_i,j+1 + j m_i,j-1
    m_wy = -(i + j + 3) m_i+1,j - i m_i-1,j
    m_wz = i m_i-1,j+1 - j m_i+1,j-1

and the chain rule. The same holds for a sphere's outline with its limb plane, since a
point of the occluding contour moves, normal to the outline, as a fixed point would.
"""

import math

import numpy as np

from ..errors import ServoError
from .feature import Feature


class Ellipse:
    """An image ellipse {u : (u - centre)^T S (u - centre) <= 1} in normalized coordinates."""

    def __init__(self, centre, shape_matrix):
        self.centre = np.asarray(centre, dtype=float)
        self.shape_matrix = np.asarray(shape_matrix, dtype=float)
        # Second moments of the filled ellipse over its area: S^-1 / 4 (2 x 2: in closed form, no LAPACK)
        (a, b), (c, d) = self.shape_matrix.tolist()
        determinant = a * d - b * c
        if not determinant > 0.0:
            raise ValueError("the shape matrix of an ellipse must be positive definite")
        self.covariance = np.array([[d, -b], [-c, a]]) / (4.0 * determinant)
        self.area = np.pi / np.sqrt(determinant)

    @classmethod
    def from_conic(cls, conic):
        """The ellipse d^T M d >= 0, d = (x, y, 1), M symmetric 3x3 (inside positive)."""
        (qxx, qxy, bx), (qyx, qyy, by), (_, _, c) = np.asarray(conic, dtype=float).tolist()
        determinant = qxx * qyy - qxy * qyx            # 2 x 2 in closed form (no LAPACK call a frame)
        if determinant == 0.0 or not np.isfinite(determinant):
            raise ServoError("the outline in the image is not an ellipse (the target is not entirely in front of the eye)")
        centre = np.array([-(qyy * bx - qxy * by) / determinant, -(qxx * by - qyx * bx) / determinant])
        value_at_centre = c + bx * centre[0] + by * centre[1]
        if not value_at_centre > 0.0:
            raise ServoError("the outline in the image is not an ellipse (the target is not entirely in front of the eye)")
        S = -np.array([[qxx, qxy], [qyx, qyy]]) / value_at_centre
        if S[0, 0] <= 0.0 or S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0] <= 0.0:
            raise ServoError("the outline in the image is not an ellipse (the target is not entirely in front of the eye)")
        return cls(centre, S)

    def raw_moments(self):
        """Raw moments m[i, j] of the filled ellipse for i + j <= 3 (4x4 array)."""
        a = self.area
        x, y = self.centre
        sxx, sxy, syy = self.covariance[0, 0], self.covariance[0, 1], self.covariance[1, 1]
        m = np.zeros((4, 4))
        m[0, 0] = a
        m[1, 0] = a * x
        m[0, 1] = a * y
        m[2, 0] = a * (x * x + sxx)
        m[1, 1] = a * (x * y + sxy)
        m[0, 2] = a * (y * y + syy)
        # third centred moments of an ellipse vanish
        m[3, 0] = a * (x ** 3 + 3 * x * sxx)
        m[2, 1] = a * (x * x * y + y * sxx + 2 * x * sxy)
        m[1, 2] = a * (x * y * y + x * syy + 2 * y * sxy)
        m[0, 3] = a * (y ** 3 + 3 * y * syy)
        return m

    def features(self, plane):
        """(area, xc, yc, n20, n11, n02) and their 6x6 interaction matrix.

        ``plane`` is (A, B, C) with 1/Z = A x + B y + C on the outline's 3D points.
        """
        A, B, C = plane
        m = self.raw_moments()

        def get(i, j):
            return m[i, j] if i >= 0 and j >= 0 else 0.0

        def moment_interaction(i, j):
            mij = m[i, j]
            k = i + j + 3
            return np.array([
                -i * (A * mij + B * get(i - 1, j + 1) + C * get(i - 1, j)) - A * mij,
                -j * (A * get(i + 1, j - 1) + B * mij + C * get(i, j - 1)) - B * mij,
                k * (A * m[i + 1, j] + B * m[i, j + 1] + C * mij) - C * mij,
                k * m[i, j + 1] + j * get(i, j - 1),
                -k * m[i + 1, j] - i * get(i - 1, j),
                i * get(i - 1, j + 1) - j * get(i + 1, j - 1),
            ])

        a = m[0, 0]
        xc, yc = m[1, 0] / a, m[0, 1] / a
        L00 = moment_interaction(0, 0)
        L10, L01 = moment_interaction(1, 0), moment_interaction(0, 1)
        L20, L11, L02 = moment_interaction(2, 0), moment_interaction(1, 1), moment_interaction(0, 2)
        L_xc = (L10 - xc * L00) / a
        L_yc = (L01 - yc * L00) / a
        n20 = m[2, 0] / a - xc * xc
        n11 = m[1, 1] / a - xc * yc
        n02 = m[0, 2] / a - yc * yc
        L_n20 = (L20 - m[2, 0] / a * L00) / a - 2 * xc * L_xc
        L_n11 = (L11 - m[1, 1] / a * L00) / a - yc * L_xc - xc * L_yc
        L_n02 = (L02 - m[0, 2] / a * L00) / a - 2 * yc * L_yc
        value = np.array([a, xc, yc, n20, n11, n02])
        return value, np.vstack([L00, L_xc, L_yc, L_n20, L_n11, L_n02])


def centroid_area_rows(area, xc, yc, sxx, sxy, syy, plane, radius_row=False):
    """The interaction rows of (xc, yc, a), in that order (3x6), from the ellipse's area, centroid
    and second centred moments (covariance) on the plane 1/Z = A x + B y + C; ``radius_row``: the
    third row for r = sqrt(a / pi) instead of a (``centroid_area_values``, as an array)."""
    return np.array(centroid_area_values(area, xc, yc, sxx, sxy, syy, plane, radius_row)).reshape(3, 6)


def centroid_area_values(area, xc, yc, sxx, sxy, syy, plane, radius_row=False):
    """``centroid_area_rows`` flattened (18 floats), in scalar arithmetic.

    The rows m00, m10, m01 of ``Ellipse.features`` written out (they need the moments up to the
    second order only): the centroid and size forms of a sphere, every frame of a bake, without
    building the 4x4 moment table and six moment rows.
    """
    A, B, C = plane
    a = area
    m10, m01 = a * xc, a * yc
    m20, m11, m02 = a * (xc * xc + sxx), a * (xc * yc + sxy), a * (yc * yc + syy)
    first = A * m10 + B * m01 + C * a
    L00 = (-A * a, -B * a, 3.0 * first - C * a, 3.0 * m01, -3.0 * m10, 0.0)
    L10 = (-first - A * m10, -B * m10, 4.0 * (A * m20 + B * m11 + C * m10) - C * m10,
           4.0 * m11, -4.0 * m20 - a, m01)
    L01 = (-A * m01, -first - B * m01, 4.0 * (A * m11 + B * m02 + C * m01) - C * m01,
           4.0 * m02 + a, -4.0 * m11, -m10)
    inverse = 1.0 / a
    size = list(L00)
    if radius_row:                         # dr = da / (2 pi r)
        factor = 1.0 / (2.0 * math.pi * math.sqrt(a / math.pi))
        size = [v * factor for v in L00]
    return [(u - xc * v) * inverse for u, v in zip(L10, L00)] + \
        [(u - yc * v) * inverse for u, v in zip(L01, L00)] + size


def ellipse_feature(ellipse, plane, form):
    """Feature of an image ellipse in one of the forms ``CENTROID_AREA`` or ``MOMENTS``.

    ``CENTROID_AREA`` is (xc, yc, a) as in eq. 15 (general, not only centred);
    ``MOMENTS`` is (xc, yc, n20, n11, n02) as ViSP's ``vpFeatureEllipse``;
    ``CENTROID_RADIUS`` is (xc, yc, r) with r = sqrt(a / pi), the apparent radius.
    """
    if form == "MOMENTS":
        value, L = ellipse.features(plane)
        return Feature(value[1:], L[1:])
    if form not in ("CENTROID_AREA", "CENTROID_RADIUS"):
        raise ServoError(f"unknown ellipse form {form!r}: use 'CENTROID_AREA', 'CENTROID_RADIUS' or 'MOMENTS'")
    (sxx, sxy), (_, syy) = ellipse.covariance.tolist()
    xc, yc = ellipse.centre.tolist()
    return centroid_size_feature(float(ellipse.area), xc, yc, sxx, sxy, syy, tuple(plane), form)


def centroid_size_feature(area, xc, yc, sxx, sxy, syy, plane, form):
    """``CENTROID_AREA`` (xc, yc, a) or ``CENTROID_RADIUS`` (xc, yc, sqrt(a / pi)) of an ellipse given
    by its area, centroid and covariance (``centroid_area_rows``)."""
    radius = form == "CENTROID_RADIUS"
    L = centroid_area_rows(area, xc, yc, sxx, sxy, syy, plane, radius)
    return Feature(np.array((xc, yc, math.sqrt(area / math.pi) if radius else area)), L)
