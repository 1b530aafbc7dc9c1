"""The human gaze's pieces (issue 13): the gaze shift's minimum-jerk reference and its main-sequence
duration, the eye's recentring in the null space, the torsion feature, and the law's boost of a
secondary task on the joints it is about."""

import math

import numpy as np
import pytest

from addon.servo.features.torsion import TORSION_ROW, torsion
from addon.servo.gaze_shift import GazeShift, amplitude, minimum_jerk, shift_duration
from addon.servo.law import MAX_SECONDARY_BOOST, servo_step
from addon.servo.recentre import recentre_velocity


def test_minimum_jerk_goes_from_0_to_1_with_no_speed_at_either_end():
    assert minimum_jerk(0.0) == (0.0, 0.0) and minimum_jerk(1.0) == (1.0, 0.0)
    assert minimum_jerk(0.5) == (0.5, 1.875)                # its peak speed: 1.875 x the mean
    u = np.linspace(0, 1, 101)
    values = [minimum_jerk(x)[0] for x in u]
    assert np.all(np.diff(values) >= 0)
    rates = np.gradient(values, u)
    np.testing.assert_allclose(rates[1:-1], [minimum_jerk(x)[1] for x in u[1:-1]], atol=2e-3)


def test_the_main_sequence_gives_human_peak_speeds():
    for degrees, low, high in ((10, 250, 400), (20, 350, 500), (40, 400, 600)):
        speed = 1.875 * degrees / shift_duration(degrees)
        assert low < speed < high, (degrees, speed)
    assert amplitude(np.array([math.tan(math.radians(40)), 0.0]), 1) == pytest.approx(40.0)


def test_the_reference_error_follows_the_profile_then_is_the_error_itself():
    shift = GazeShift()
    e0 = np.array([0.8, -0.2])
    dt = 1 / 24
    references = []
    error = e0.copy()
    for _ in range(8):
        reference = shift.reference(error, dt, 1)
        references.append(reference)
        error = error - reference                         # a step that does it in one frame
    T = shift_duration(amplitude(e0, 1))
    for k, reference in enumerate(references):
        done = minimum_jerk(min(1.0, (k + 1) * dt / T))[0]
        expected = (1.0 - done) * e0                       # the error the step lands on
        start = e0 * (1.0 - minimum_jerk(min(1.0, k * dt / T))[0])
        np.testing.assert_allclose(start - reference, expected, atol=1e-12)
    assert not shift.active
    np.testing.assert_array_equal(shift.reference(np.array([0.01, 0.0]), dt, 1), [0.01, 0.0])
    shift.reset()                                          # another target: a new shift from its error
    np.testing.assert_allclose(shift.reference(np.array([0.3, 0.0]), dt, 1)[0], 0.3 * minimum_jerk(dt / shift_duration(amplitude(np.array([0.3, 0]), 1)))[0], rtol=1e-12)


def test_recentring_moves_the_eye_joints_only_toward_their_centre():
    z = recentre_velocity([0.5, 0.2, -0.3], [0.0, 0.1, 0.1], [False, True, True], 3.0)
    np.testing.assert_allclose(z, [0.0, -0.3, 1.2])
    np.testing.assert_array_equal(recentre_velocity([0.5], [0.0], [False], 3.0), [0.0])


def test_torsion_of_an_upright_and_a_rolled_camera():
    # camera frame: x right, y down, z along the line of sight (here world -Y: its right is world -X)
    upright = np.column_stack(((-1.0, 0, 0), (0, 0, -1.0), (0, -1.0, 0)))
    assert torsion(upright) == pytest.approx(0.0, abs=1e-12)
    roll = math.radians(5)
    c, s = math.cos(roll), math.sin(roll)
    about_z = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])     # rotate about the camera's own z
    assert torsion(upright @ about_z) == pytest.approx(roll)
    assert TORSION_ROW.tolist() == [0, 0, 0, 0, 0, 1]              # d tau / dt = w_z
    down = np.column_stack(((1.0, 0, 0), (0, -1.0, 0), (0, 0, -1.0)))
    assert torsion(down) is None                                   # looking straight down


def test_the_projected_secondary_task_goes_at_the_asked_rate_on_its_joints():
    # one image row, three joints: the eye (weight 1) and two heavier head joints (weight 0.15)
    H = np.array([[1.0, 1.0, 1.0]])
    weights = np.array([1.0, 0.15, 0.15])
    z = np.array([-1.0, 0.0, 0.0])                                 # the eye back toward its centre
    plain = servo_step(H, np.zeros(1), np.zeros(3), 0.04, weights=weights, secondary_velocity=z)
    boosted = servo_step(H, np.zeros(1), np.zeros(3), 0.04, weights=weights, boosted_velocity=z,
                         boosted_joints=np.array([True, False, False]))
    assert H @ plain.velocity == pytest.approx([0.0], abs=1e-12)   # in the null space: the image holds
    assert H @ boosted.velocity == pytest.approx([0.0], abs=1e-12)
    assert abs(plain.velocity[0]) < 0.3                            # the weighted projection keeps little
    assert boosted.velocity[0] == pytest.approx(-1.0)             # boosted: the asked rate on the eye
    assert MAX_SECONDARY_BOOST >= 10.0
