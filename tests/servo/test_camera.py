"""Image coordinates: normalized <-> camera-view fractions <-> pixels (numpy side)."""

import numpy as np
import pytest

from addon.servo import BLENDER_TO_CAMERA, Intrinsics, ServoError, project


def cameras():
    yield Intrinsics()
    yield Intrinsics(focal_length=35, resolution_x=1080, resolution_y=1920)          # portrait, AUTO fits vertically
    yield Intrinsics(sensor_fit="VERTICAL", sensor_height=20, resolution_x=640, resolution_y=480)
    yield Intrinsics(sensor_fit="HORIZONTAL", pixel_aspect_x=2.0, resolution_x=800, resolution_y=600)
    yield Intrinsics(shift_x=0.1, shift_y=-0.2, resolution_x=1000, resolution_y=500)


@pytest.mark.parametrize("camera", list(cameras()))
def test_round_trips(camera):
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.5, 0.5, (50, 2))
    np.testing.assert_allclose(camera.normalized_from_view_fraction(camera.view_fraction_from_normalized(xy)), xy, atol=1e-14)
    np.testing.assert_allclose(camera.normalized_from_pixel(camera.pixel_from_normalized(xy)), xy, atol=1e-12)


def test_centre_corners_and_orientation():
    camera = Intrinsics(focal_length=50, sensor_width=36, resolution_x=1920, resolution_y=1080)
    np.testing.assert_allclose(camera.view_fraction_from_normalized([0.0, 0.0]), [0.5, 0.5])
    half_width = 18 / 50
    # x right -> fraction right; y down -> fraction down (fractions grow upward)
    np.testing.assert_allclose(camera.view_fraction_from_normalized([half_width, 0.0]), [1.0, 0.5])
    np.testing.assert_allclose(camera.view_fraction_from_normalized([0.0, half_width * 1080 / 1920]), [0.5, 0.0])
    np.testing.assert_allclose(camera.pixel_from_view_fraction([0.0, 1.0]), [0.0, 0.0])       # top-left pixel corner
    np.testing.assert_allclose(camera.pixel_from_view_fraction([1.0, 0.0]), [1920.0, 1080.0])
    assert camera.normalized_length_from_width_fraction(0.5) == pytest.approx(half_width)


def test_shift_moves_the_image_centre():
    camera = Intrinsics(shift_x=0.25, resolution_x=1000, resolution_y=1000)
    # the optical axis is seen a quarter of the image width left of the frame centre
    np.testing.assert_allclose(camera.view_fraction_from_normalized([0.0, 0.0]), [0.25, 0.5], atol=1e-12)


def test_blender_camera_frame_looks_down_minus_z():
    # a point 2 m in front of a Blender camera, 1 m up: in ours, z = 2 and y = -1 (y is down)
    np.testing.assert_allclose(BLENDER_TO_CAMERA @ [0.0, 1.0, -2.0], [0.0, -1.0, 2.0])
    np.testing.assert_allclose(project(BLENDER_TO_CAMERA @ np.array([0.0, 1.0, -2.0])), [0.0, -0.5])


@pytest.mark.parametrize("kwargs", [dict(focal_length=0), dict(resolution_x=-1), dict(sensor_fit="DIAGONAL"), dict(shift_x=np.nan)])
def test_bad_camera_settings_raise(kwargs):
    with pytest.raises(ServoError):
        Intrinsics(**kwargs)
