"""Desired image lines and ellipses as an animator gives them, and the features the tasks of section
4.1 want (normalized coordinates, numpy only):

* a line through two image points a, b -> (rho, theta) of x cos(theta) + y sin(theta) = rho (the
  line feature of eq. 3's line interaction matrix, ``features/line.py``);
* an ellipse by its centre, semi-axes and the angle of its long axis (as seen: counter-clockwise
  from the image's x axis, with the image's y up) -> its moments (xc, yc, n20, n11, n02), the
  normalized centred second moments of the filled ellipse (``features/ellipse.py``):
  n20 = (a^2 cos^2 + b^2 sin^2) / 4, n02 = (a^2 sin^2 + b^2 cos^2) / 4, n11 = (a^2 - b^2) sin cos / 4,
  with the angle turned to normalized coordinates (their y points down);
* and back, points on them for drawing.
"""

import math

import numpy as np

from .errors import ServoError


def line_through(a, b):
    """(rho, theta) of the image line through the normalized points ``a`` and ``b``."""
    (ax, ay), (bx, by) = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    dx, dy = bx - ax, by - ay
    length = math.hypot(dx, dy)
    if length < 1e-12:
        raise ServoError("the desired line's two points are the same point: move one of them")
    nx, ny = -dy / length, dx / length
    return np.array([nx * ax + ny * ay, math.atan2(ny, nx)])


def foot_of_centre(line):
    """The point of the image line (rho, theta) nearest the image centre (normalized)."""
    rho, theta = line
    return np.array([rho * math.cos(theta), rho * math.sin(theta)])


def ellipse_moments(centre, semi_major, semi_minor, angle):
    """(xc, yc, n20, n11, n02) of the ellipse of normalized ``centre``, semi-axes (normalized units)
    and long-axis ``angle`` (radians, counter-clockwise as seen, the image's y up)."""
    if not (semi_major > 0.0 and semi_minor > 0.0):
        raise ServoError("the desired ellipse needs two positive semi-axes")
    c, s = math.cos(-angle), math.sin(-angle)             # normalized coordinates: y down
    a2, b2 = semi_major * semi_major, semi_minor * semi_minor
    return np.array([centre[0], centre[1], (a2 * c * c + b2 * s * s) / 4.0, (a2 - b2) * s * c / 4.0,
                     (a2 * s * s + b2 * c * c) / 4.0])


def ellipse_axes(moments):
    """(centre (2,), semi-major, semi-minor, angle) of an ellipse given by its moments (the inverse
    of ``ellipse_moments``)."""
    xc, yc, n20, n11, n02 = (float(v) for v in moments)
    half_sum, half_gap = 0.5 * (n20 + n02), math.hypot(0.5 * (n20 - n02), n11)
    major, minor = half_sum + half_gap, max(half_sum - half_gap, 0.0)
    angle = 0.5 * math.atan2(2.0 * n11, n20 - n02)          # of the long axis, normalized coordinates
    return np.array([xc, yc]), 2.0 * math.sqrt(major), 2.0 * math.sqrt(minor), -angle


def ellipse_points(moments, count=32):
    """(count, 2) normalized points around the ellipse of ``moments``."""
    centre, a, b, angle = ellipse_axes(moments)
    t = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    c, s = math.cos(-angle), math.sin(-angle)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack((centre[0] + c * x - s * y, centre[1] + s * x + c * y))
