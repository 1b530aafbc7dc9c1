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
    the line of sight is within 1 degree of ``up`` or of down."""
    rotation = np.asarray(camera_rotation, dtype=float)
    y_axis, z_axis = rotation[:, 1], rotation[:, 2]
    up = np.asarray(up, dtype=float)
    u = up - float(up @ z_axis) * z_axis
    if float(u @ u) < math.sin(math.radians(1.0)) ** 2:
        return None
    image_up = -y_axis
    return math.atan2(float(np.cross(u, image_up) @ z_axis), float(u @ image_up))
