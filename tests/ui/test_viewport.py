"""Mouse <-> camera-view fractions through the camera frame as drawn (numpy only)."""

import numpy as np
import pytest

from addon.viewport import circle_points, fraction_from_region, frame_rectangle, region_from_fraction


def drawn_frame(region_size, render_size, zoom, pan):
    """The camera frame as a viewport draws it: the render's aspect fitted in the region,
    scaled by ``zoom`` and moved by ``pan`` (pixels)."""
    rw, rh = region_size
    aspect = render_size[0] / render_size[1]
    width = min(rw, rh * aspect) * zoom
    height = width / aspect
    cx, cy = rw / 2 + pan[0], rh / 2 + pan[1]
    return [(cx - width / 2, cy - height / 2), (cx + width / 2, cy - height / 2),
            (cx + width / 2, cy + height / 2), (cx - width / 2, cy + height / 2)]


CASES = [((1000, 600), (1920, 1080), 1.0, (0, 0)),
         ((1000, 600), (1920, 1080), 2.5, (130, -40)),       # zoomed in and panned
         ((800, 900), (1080, 1920), 0.6, (-50, 20)),         # portrait render, zoomed out
         ((1200, 500), (640, 640), 1.3, (0, 75))]            # square render in a wide region


@pytest.mark.parametrize("region, render, zoom, pan", CASES)
def test_click_maps_to_the_fraction_under_the_mouse(region, render, zoom, pan):
    corners = drawn_frame(region, render, zoom, pan)
    rectangle = frame_rectangle(corners)
    left, bottom, right, top = rectangle
    np.testing.assert_allclose(fraction_from_region((left, bottom), rectangle), [0, 0])
    np.testing.assert_allclose(fraction_from_region((right, top), rectangle), [1, 1])
    np.testing.assert_allclose(fraction_from_region(((left + right) / 2, (bottom + top) / 2), rectangle), [0.5, 0.5])
    rng = np.random.default_rng(0)
    for _ in range(20):
        fraction = rng.uniform(0, 1, 2)
        pixel = region_from_fraction(fraction, rectangle)
        np.testing.assert_allclose(fraction_from_region(pixel, rectangle), fraction, atol=1e-12)
        # one pixel of mouse error is at most one pixel's share of the frame
        off = fraction_from_region(pixel + 1.0, rectangle) - fraction
        np.testing.assert_allclose(off, [1 / (right - left), 1 / (top - bottom)], rtol=1e-9)


def test_render_aspect_is_kept_in_the_frame():
    for region, render, zoom, pan in CASES:
        left, bottom, right, top = frame_rectangle(drawn_frame(region, render, zoom, pan))
        assert (right - left) / (top - bottom) == pytest.approx(render[0] / render[1])


def test_circle_points_close_and_keep_the_radius():
    points = circle_points((10.0, 20.0), 5.0, 32)
    np.testing.assert_allclose(points[0], points[-1])
    np.testing.assert_allclose(np.hypot(points[:, 0] - 10, points[:, 1] - 20), 5.0)
