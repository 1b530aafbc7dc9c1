"""Desired image lines and ellipses as an animator gives them (``servo/image_shapes.py``) and circles
and cylinders fitted to meshes (``servo/fit.py``)."""

import math

import numpy as np
import pytest

from addon.servo.errors import ServoError
from addon.servo.features.circle import circle_ellipse
from addon.servo.fit import fit_circle, fit_cylinder
from addon.servo.image_shapes import ellipse_axes, ellipse_moments, ellipse_points, foot_of_centre, line_through


def test_a_line_through_two_points_holds_them_both():
    a, b = np.array([0.1, -0.2]), np.array([0.4, 0.3])
    rho, theta = line_through(a, b)
    for p in (a, b, 0.3 * a + 0.7 * b):
        assert p @ (math.cos(theta), math.sin(theta)) == pytest.approx(rho, abs=1e-12)
    foot = foot_of_centre((rho, theta))
    assert foot @ (b - a) == pytest.approx(0.0, abs=1e-12)                    # the nearest point to the centre
    with pytest.raises(ServoError, match="same point"):
        line_through(a, a)


def test_ellipse_moments_are_the_filled_ellipses_and_come_back():
    centre, major, minor, angle = np.array([0.05, -0.1]), 0.3, 0.1, 0.4
    moments = ellipse_moments(centre, major, minor, angle)
    points = ellipse_points(moments, 20000)                                  # the outline, filled by sampling
    rng = np.random.default_rng(0)
    r, t = np.sqrt(rng.uniform(0, 1, 200000)), rng.uniform(0, 2 * math.pi, 200000)
    c, s = math.cos(-angle), math.sin(-angle)                                # normalized coordinates: y down
    x, y = major * r * np.cos(t), minor * r * np.sin(t)
    filled = np.column_stack((c * x - s * y, s * x + c * y))
    np.testing.assert_allclose(moments[2:], [np.mean(filled[:, 0] ** 2), np.mean(filled[:, 0] * filled[:, 1]),
                                             np.mean(filled[:, 1] ** 2)], rtol=0.02, atol=1e-5)
    back = ellipse_axes(moments)
    np.testing.assert_allclose(back[0], centre)
    assert back[1:] == pytest.approx((major, minor, angle))
    assert np.abs(np.hypot(*(points - centre).T)).max() == pytest.approx(major, rel=1e-4)


def test_a_circle_seen_head_on_is_the_ellipse_its_moments_say():
    ellipse, _ = circle_ellipse(np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, 1.0]), 0.2)
    moments = ellipse_moments((0.0, 0.0), 0.1, 0.1, 0.0)                    # radius 0.2 at 2 m: 0.1 in the image
    np.testing.assert_allclose(ellipse.covariance, [[moments[2], moments[3]], [moments[3], moments[4]]], atol=1e-12)


def test_a_disc_and_a_pole_are_fitted_from_their_vertices():
    angles = np.linspace(0, 2 * math.pi, 24, endpoint=False)
    tilt = np.array([[1, 0, 0], [0, math.cos(0.5), -math.sin(0.5)], [0, math.sin(0.5), math.cos(0.5)]])
    rim = np.column_stack((0.3 * np.cos(angles), 0.3 * np.sin(angles), np.zeros(24))) @ tilt.T + (1.0, 2.0, 3.0)
    centre, normal, radius = fit_circle(np.vstack((rim, [(1.0, 2.0, 3.0)])))
    np.testing.assert_allclose(centre, (1.0, 2.0, 3.0), atol=0.02)
    assert abs(normal @ tilt[:, 2]) == pytest.approx(1.0)
    assert radius == pytest.approx(0.3, rel=1e-6)                            # the rim, not the middle vertex
    pole = np.vstack([np.column_stack((0.05 * np.cos(angles), 0.05 * np.sin(angles), np.full(24, z))) for z in (-0.6, 0.6)])
    point, axis, radius, half = fit_cylinder(pole @ tilt.T)
    assert abs(axis @ tilt[:, 2]) == pytest.approx(1.0) and radius == pytest.approx(0.05) and half == pytest.approx(0.6)
    with pytest.raises(ServoError, match="not flat"):
        fit_circle(pole)
    with pytest.raises(ServoError, match="not a cylinder"):
        fit_cylinder(rim + np.outer(np.arange(24) % 2 * 0.01, (0, 0, 1)))
