"""The equidistant point feature of a point outside the view or behind the eye (issue 13)."""

import math

import numpy as np
import pytest

from addon.servo.features.equidistant import (RHO_MIN, equidistant_feature, equidistant_of_image_point,
                                              equidistant_value)
from addon.servo.features.point import point_feature
from synthetic import numeric_interaction, relative_error


@pytest.mark.parametrize("point", [(0.3, -0.2, 2.0), (2.0, 0.5, 0.1), (1.0, 1.0, -2.0), (0.05, -0.3, -3.0),
                                   (-4.0, 0.0, 0.0), (0.0, 2.0, -0.5)])
def test_its_interaction_matrix_is_the_derivative_of_its_value(point):
    point = np.array(point)
    value, L = equidistant_feature(point)
    np.testing.assert_allclose(value, equidistant_value(point), atol=1e-12)
    numeric = numeric_interaction(lambda map_point, _: equidistant_value(map_point(point)))
    assert relative_error(L, numeric) < 1e-6


def test_near_the_line_of_sight_it_is_the_perspective_point():
    point = np.array((0.02, -0.01, 2.0))
    value, L = equidistant_feature(point)
    perspective = point_feature(point)
    np.testing.assert_allclose(value, perspective.value, rtol=2e-4)
    np.testing.assert_allclose(L, perspective.interaction, atol=2e-3)


def test_its_angle_is_the_angle_off_the_line_of_sight_all_around_the_eye():
    for degrees in (10, 60, 89, 91, 150, 179):
        a = math.radians(degrees)
        value = equidistant_value((math.sin(a), 0.0, math.cos(a)))
        assert value == pytest.approx((a, 0.0))
        assert np.linalg.norm(equidistant_value((0.0, -math.sin(a), math.cos(a)))) == pytest.approx(a)


def test_straight_behind_the_eye_turns_it_one_way():
    value, L = equidistant_feature((0.0, 0.0, -3.0))
    assert value == pytest.approx((math.pi, 0.0), abs=RHO_MIN)
    assert np.all(np.isfinite(L)) and np.linalg.norm(L[0, 3:]) > 0.5     # a yaw turns it
    desired = equidistant_of_image_point((0.0, 0.0))
    error = value - desired
    step = -np.linalg.pinv(L) @ error                                    # the law's direction
    assert step[4] != 0.0                                                 # it turns about the image's up


def test_conditioning_keeps_the_direction_toward_the_point_and_tames_the_azimuth():
    from addon.servo.features.equidistant import conditioned
    value, L = equidistant_feature((0.3, 0.1, -2.0))                # 170 degrees off the line of sight
    error, H = conditioned(value, L)
    theta = np.linalg.norm(value)
    radial = value / theta
    assert error @ radial == pytest.approx(theta)                   # the angle to turn through, kept
    singular = np.linalg.svd(H[:, 3:], compute_uv=False)            # its rotation part
    raw = np.linalg.svd(L[:, 3:], compute_uv=False)
    assert raw[0] / raw[1] > 5.0 and singular[0] / singular[1] < 1.5
    near, near_L = equidistant_feature((0.02, 0.01, 2.0))
    np.testing.assert_allclose(conditioned(near, near_L)[1], near_L, atol=1e-4)      # (sin t / t = 1 - t^2 / 6)
