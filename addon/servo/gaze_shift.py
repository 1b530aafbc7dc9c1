"""A gaze shift with a human time course (issue 13): the image reference s*(t) of a shift goes from
the features at its start to the desired ones along a minimum-jerk profile, over a duration that
grows with the shift's amplitude (the main sequence of saccades), and the law tracks it: each step
aims at the reference of the step's end with lambda dt = 1 (eq. 2 over one frame), so the time
course is the profile's, not an exponential's.

With e = s - s* the error against the desired features and e0 its value when the shift starts:

    s*(t)   = s0 - e0 m(t / T),           m(u) = 10 u^3 - 15 u^4 + 6 u^5   (0 -> 1, m' = 0 at both ends)
    e_ref   = s - s*(t) = e - (1 - m(t / T)) e0
    T       = SHIFT_BASE + SHIFT_PER_DEGREE * A,   A = atan(|e0| / sqrt(points)) in degrees

For a 40 degree shift T = 0.145 s and the eye's peak speed 1.875 A / T = 520 deg/s; for 10 degrees
0.055 s and 340 deg/s (human saccades: about 300 deg/s at 10 degrees, 400-500 at 20 and above).
Numbers in, numbers out: the rig layer says when a shift starts (``begin``) and steps it.
"""

import math

import numpy as np

#: the duration of a shift: SHIFT_BASE + SHIFT_PER_DEGREE * amplitude (seconds)
SHIFT_BASE, SHIFT_PER_DEGREE = 0.025, 0.0027


def minimum_jerk(u):
    """(m(u), m'(u)) of the minimum-jerk profile, u clipped to [0, 1]."""
    u = min(max(u, 0.0), 1.0)
    return u ** 3 * (10.0 - 15.0 * u + 6.0 * u * u), 30.0 * u * u * (1.0 - u) ** 2


def shift_duration(amplitude_deg):
    """T (seconds) of a gaze shift of ``amplitude_deg`` degrees."""
    return SHIFT_BASE + SHIFT_PER_DEGREE * abs(amplitude_deg)


def amplitude(error, points):
    """The angle (degrees) of a shift whose start error is ``error`` over ``points`` image points
    (normalized coordinates: the angle of the mean point's displacement seen from the eye)."""
    size = float(np.sqrt(np.dot(error, error))) / math.sqrt(max(1, points))
    return math.degrees(math.atan(size))


class GazeShift:
    """The reference of the current shift: ``begin(e0, points)``, then ``reference(e, dt)`` each step."""

    def __init__(self):
        self.reset()

    def reset(self):
        """No shift under way: the next ``reference`` begins one."""
        self.start_error = None
        self.elapsed = 0.0
        self.duration = 0.0

    @property
    def active(self):
        return self.start_error is not None and self.elapsed < self.duration

    def begin(self, error, points):
        self.start_error = np.array(error, dtype=float)
        self.elapsed = 0.0
        self.duration = shift_duration(amplitude(self.start_error, points))

    def reference(self, error, dt, points):
        """e_ref for a step of ``dt`` from now: the error against the profile at the step's end, so a
        step that does it in one frame lands on the profile. A new shift begins when none has begun
        for this task (after ``reset``, or the task's rows changed); after the shift, e itself."""
        error = np.asarray(error, dtype=float)
        if self.start_error is None or self.start_error.shape != error.shape:
            self.begin(error, points)
        if self.elapsed >= self.duration:
            return error
        self.elapsed += dt
        done, _ = minimum_jerk(self.elapsed / self.duration)
        return error - (1.0 - done) * self.start_error
