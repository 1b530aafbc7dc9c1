"""The eye's torsion: its roll about the line of sight against the world's upright, and its
interaction row (issue 13; Listing's law keeps a person's eye torsion near zero).

With the camera frame of ``servo/camera.py`` (x right, y down, z the line of sight) and u the
world's up seen in the image plane (up - (up . z) z), the torsion is the angle from u to the
image's up (-y) about z:

    tau = atan2(((u x -y) . z), u . -y),    d tau / dt = w_z   (interaction row [0 0 0 0 0 1])

(the row leaves out how u turns as the line of sight tilts: second order near the horizon). Stacked
under a task that leaves the roll free (points, spheres), the law holds tau at 0 while the gaze
moves; undefined (None) when the eye looks straight up or down.
"""

import math

import numpy as np

#: the row of d tau / dt in the camera twist (vx, vy, vz, wx, wy, wz)
TORSION_ROW = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def torsion(camera_rotation, up=(0.0, 0.0, 1.0)):
    """tau (radians) of a camera whose columns (3, 3) are its x, y, z axes in the world; None when
    the line of sight is within 1 degree of ``up`` or of down. (Plain floats: a bake calls it every
    frame, and numpy's small-vector calls cost more than the arithmetic.)"""
    (_, y0, z0), (_, y1, z1), (_, y2, z2) = np.asarray(camera_rotation, dtype=float).tolist()
    a, b, c = up
    along = a * z0 + b * z1 + c * z2
    u0, u1, u2 = a - along * z0, b - along * z1, c - along * z2
    if u0 * u0 + u1 * u1 + u2 * u2 < _NEAR_VERTICAL:
        return None
    v0, v1, v2 = -y0, -y1, -y2                                   # the image's up
    cross = (u1 * v2 - u2 * v1) * z0 + (u2 * v0 - u0 * v2) * z1 + (u0 * v1 - u1 * v0) * z2
    return math.atan2(cross, u0 * v0 + u1 * v1 + u2 * v2)


_NEAR_VERTICAL = math.sin(math.radians(1.0)) ** 2
