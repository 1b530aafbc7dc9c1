"""Every interaction matrix against finite differences of its feature (rel. error <= 1e-6)."""

import numpy as np
import pytest

from addon.servo import ServoError
from addon.servo.features import (
    circle_feature, cylinder_feature, line_feature, point_feature, points_feature,
    sphere_feature,
)
from synthetic import numeric_interaction, random_unit, random_visible_point, relative_error

TRIALS = 200
TOLERANCE = 1e-6


def check(feature, value_of, angle_rows=()):
    numeric = numeric_interaction(value_of, angle_rows=angle_rows)
    error = relative_error(feature.interaction, numeric)
    assert error <= TOLERANCE, (error, feature.interaction, numeric)
    return error


def test_point_matches_finite_differences():
    rng = np.random.default_rng(1)
    for _ in range(TRIALS):
        X = random_visible_point(rng)
        check(point_feature(X), lambda P, D: point_feature(P(X)).value)


def test_point_is_eq_14():
    f = point_feature([0.2, -0.1, 2.0])
    x, y, z = 0.1, -0.05, 2.0
    expected = [[-1 / z, 0, x / z, x * y, -(1 + x * x), y], [0, -1 / z, y / z, 1 + y * y, -x * y, -x]]
    np.testing.assert_allclose(f.interaction, expected, rtol=1e-15)
    np.testing.assert_allclose(f.value, [x, y])


def test_stacked_points_are_eq_13():
    rng = np.random.default_rng(2)
    for _ in range(TRIALS):
        Xs = np.array([random_visible_point(rng) for _ in range(4)])
        f = points_feature(Xs)
        assert f.interaction.shape == (8, 6)
        for i, X in enumerate(Xs):
            np.testing.assert_allclose(f.interaction[2 * i:2 * i + 2], point_feature(X).interaction, rtol=1e-14)
        check(f, lambda P, D: points_feature([P(X) for X in Xs]).value)


def test_line_matches_finite_differences():
    rng = np.random.default_rng(3)
    for _ in range(TRIALS):
        P, u = random_visible_point(rng, depth=(1, 5)), random_unit(rng)
        f = line_feature(P, u)
        check(f, lambda Pm, Dm: line_feature(Pm(P), Dm(u), f.value[1]).value, angle_rows=(1,))


def test_line_value_is_the_projection():
    rng = np.random.default_rng(4)
    for _ in range(50):
        P, u = random_visible_point(rng), random_unit(rng)
        rho, theta = line_feature(P, u).value
        for t in (-0.3, 0.0, 0.3):
            X = P + t * u
            if X[2] > 0.1:
                assert abs(X[0] / X[2] * np.cos(theta) + X[1] / X[2] * np.sin(theta) - rho) < 1e-12


@pytest.mark.parametrize("form", ["CENTROID_AREA", "MOMENTS", "CENTROID_RADIUS"])
def test_sphere_matches_finite_differences(form):
    rng = np.random.default_rng(5)
    for _ in range(TRIALS):
        C = random_visible_point(rng, depth=(1.5, 6.0), spread=0.4)
        R = rng.uniform(0.05, 0.6)
        check(sphere_feature(C, R, form), lambda P, D: sphere_feature(P(C), R, form).value)


@pytest.mark.parametrize("form", ["CENTROID_AREA", "CENTROID_RADIUS"])
def test_the_sphere_closed_form_is_the_general_moment_path(form):
    """The centroid forms take the outline in closed form: the same as the conic and the six moment rows."""
    from addon.servo.features import sphere_ellipse
    rng = np.random.default_rng(15)
    for _ in range(TRIALS):
        C = random_visible_point(rng, depth=(0.8, 8.0), spread=0.6)
        R = rng.uniform(0.02, 0.5) * C[2]
        if C[2] <= R:
            continue
        ellipse, plane = sphere_ellipse(C, R)
        value, L = ellipse.features(plane)
        rows = [1, 2, 0]
        if form == "CENTROID_AREA":
            want_value, want_L = value[rows], L[rows]
        else:
            radius = np.sqrt(value[0] / np.pi)
            want_value = np.array([value[1], value[2], radius])
            want_L = np.vstack([L[1], L[2], L[0] / (2.0 * np.pi * radius)])
        feature = sphere_feature(C, R, form)
        np.testing.assert_allclose(feature.value, want_value, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(feature.interaction, want_L, rtol=1e-10, atol=1e-11 * np.abs(want_L).max())


def test_sphere_outline_is_the_tangent_cone():
    """Points on the ellipse are the projections of the sphere's tangent rays."""
    rng = np.random.default_rng(6)
    for _ in range(50):
        C = random_visible_point(rng, depth=(1.5, 6.0), spread=0.4)
        R = rng.uniform(0.05, 0.6)
        xc, yc, n20, n11, n02 = sphere_feature(C, R, "MOMENTS").value
        S = np.linalg.inv(4 * np.array([[n20, n11], [n11, n02]]))
        w, V = np.linalg.eigh(S)
        for angle in np.linspace(0, 2 * np.pi, 7):
            u = V @ (np.array([np.cos(angle), np.sin(angle)]) / np.sqrt(w))
            d = np.array([xc + u[0], yc + u[1], 1.0])
            distance = np.linalg.norm(np.cross(d, C)) / np.linalg.norm(d)   # ray to centre
            assert abs(distance - R) < 1e-9


def test_centred_sphere_is_eq_15_with_area_rate_2a_over_z():
    z, R = 4.0, 0.5
    f = sphere_feature([0, 0, z], R, "CENTROID_AREA")
    r2 = R * R / (z * z - R * R)            # squared apparent radius
    a = np.pi * r2
    assert f.value[2] == pytest.approx(a, rel=1e-12)
    zg = (z * z - R * R) / z                # 1/Zg = C of the limb plane
    np.testing.assert_allclose(f.interaction[0], [-1 / zg, 0, 0, 0, -(1 + r2), 0], atol=1e-12)
    np.testing.assert_allclose(f.interaction[1], [0, -1 / zg, 0, 1 + r2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(f.interaction[2], [0, 0, 2 * a / zg, 0, 0, 0], atol=1e-12)


def test_circle_matches_finite_differences():
    rng = np.random.default_rng(7)
    done = 0
    while done < TRIALS:
        C = random_visible_point(rng, depth=(2.0, 6.0), spread=0.3)
        N = random_unit(rng)
        if abs(N @ C) < 0.3 * np.linalg.norm(C):      # keep away from edge-on views
            continue
        R = rng.uniform(0.05, 0.5)
        for form in ("MOMENTS", "CENTROID_AREA"):
            check(circle_feature(C, N, R, form), lambda P, D: circle_feature(P(C), D(N), R, form).value)
        done += 1


def test_circle_outline_passes_through_projected_circle_points():
    rng = np.random.default_rng(8)
    C, N, R = np.array([0.3, -0.2, 3.0]), random_unit(rng), 0.4
    xc, yc, n20, n11, n02 = circle_feature(C, N, R).value
    S = np.linalg.inv(4 * np.array([[n20, n11], [n11, n02]]))
    a = np.cross(N, [1.0, 0, 0]); a /= np.linalg.norm(a); b = np.cross(N, a)
    for phi in np.linspace(0, 2 * np.pi, 9):
        X = C + R * (np.cos(phi) * a + np.sin(phi) * b)
        u = X[:2] / X[2] - [xc, yc]
        assert abs(u @ S @ u - 1.0) < 1e-9


def test_cylinder_matches_finite_differences():
    rng = np.random.default_rng(9)
    done = 0
    while done < TRIALS:
        P, u = random_visible_point(rng, depth=(2.0, 6.0), spread=0.3), random_unit(rng)
        R = rng.uniform(0.05, 0.4)
        try:
            f = cylinder_feature(P, u, R)
        except ServoError:
            continue
        refs = (f.value[1], f.value[3])
        check(f, lambda Pm, Dm: cylinder_feature(Pm(P), Dm(u), R, refs).value, angle_rows=(1, 3))
        done += 1


def test_cylinder_limbs_are_tangent_to_the_cylinder():
    from addon.servo.features import cylinder_limbs
    P, u, R = np.array([0.2, 0.1, 3.0]), np.array([0.0, 1.0, 0.2]), 0.3
    u = u / np.linalg.norm(u)
    for point, direction in cylinder_limbs(P, u, R):
        # on the cylinder, and the plane through the eye and the limb is tangent there:
        # its normal is the cylinder's radial direction at the limb
        off_axis = (point - P) - ((point - P) @ u) * u
        assert np.linalg.norm(off_axis) == pytest.approx(R, rel=1e-12)
        normal = np.cross(point, direction)
        cosine = normal @ off_axis / (np.linalg.norm(normal) * np.linalg.norm(off_axis))
        assert abs(abs(cosine) - 1.0) < 1e-12


@pytest.mark.parametrize("make", [
    lambda: point_feature([0, 0, -1]),
    lambda: point_feature([0, 0, 0]),
    lambda: point_feature([np.nan, 0, 1]),
    lambda: points_feature(np.zeros((0, 3))),
    lambda: sphere_feature([0, 0, 0.5], 1.0),
    lambda: sphere_feature([0.5, 0, 0.3], 0.4),   # not entirely in front
    lambda: sphere_feature([0, 0, 3], -1.0),
    lambda: line_feature([0, 0, 2], [0, 0, 1]),   # through the eye
    lambda: line_feature([0, 0, 2], [0, 0, 0]),
    lambda: circle_feature([0, 0, 2], [1, 0, 0], 0.5),  # edge-on
    lambda: cylinder_feature([0, 0, 0.1], [0, 1, 0], 0.5),  # eye inside
    lambda: point_feature([1, 2]),
])
def test_degenerate_primitives_raise(make):
    with pytest.raises(ServoError):
        make()


def test_a_point_almost_in_the_image_plane_is_refused_in_plain_words():
    from addon.servo.features.point import IN_IMAGE_PLANE, point_feature, points_feature, points_value
    grazing = np.array([0.3, 0.1, 2e-6 * 1e3])                # 89.6 degrees off the axis
    for feature in (point_feature, lambda p: points_feature(p[None, :]), points_value):
        with pytest.raises(ServoError, match="image plane"):
            feature(grazing)
    assert "eye camera looks out of the face" in IN_IMAGE_PLANE
    assert np.allclose(point_feature(np.array([0.3, 0.1, 0.01])).value, [30.0, 10.0])   # 88.1 degrees: still a point
