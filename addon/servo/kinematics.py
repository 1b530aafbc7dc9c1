"""The chain Jacobian J(q): joint velocities to the eye camera's twist (eq. 5, T_c = J(q) q').

The rig layer turns each degree of freedom into an axis in world space (the rotation
axis of a revolute DoF, through a pivot point, or the direction of a translation DoF);
this module turns those into the 6 x n matrix J whose columns are camera twists
(vx, vy, vz, wx, wy, wz) in the camera frame of ``camera.py``:

    revolute DoF i:   w = a_i,  v = a_i x (c - p_i)
    prismatic DoF i:  w = 0,    v = a_i

with c the camera origin and both vectors rotated into the camera frame by R_wc^T (w, an
axial vector, also changes sign when the camera frame is mirrored). A revolute axis a_i is the
joint's angular velocity direction: for a bone whose frame is mirrored (a negative scale),
the rig layer gives it turned around.
"""

import numpy as np

from .errors import ServoError, finite_array


def camera_jacobian(axes, pivots, prismatic, camera_rotation, camera_origin):
    """The 6 x n Jacobian of the camera twist (camera frame) with respect to q.

    axes (n, 3): unit axes in world space; pivots (n, 3): a point on each revolute axis;
    prismatic (n,) bool: translation DoF; camera_rotation (3, 3): columns are the camera
    frame's x (right), y (down), z (forward) axes in world space; camera_origin (3,).
    """
    axes = finite_array(axes, "joint axes", (None, 3))
    n = len(axes)
    if n == 0:
        raise ServoError("the chain has no degree of freedom")
    pivots = finite_array(pivots, "joint pivots", (n, 3))
    prismatic = np.asarray(prismatic, dtype=bool).reshape(n)
    rotation = finite_array(camera_rotation, "camera rotation", (3, 3))
    origin = finite_array(camera_origin, "camera origin", (3,))
    return camera_twist_jacobian(axes, pivots, prismatic, rotation, origin)


def camera_twist_jacobian(axes, pivots, prismatic, camera_rotation, camera_origin):
    """``camera_jacobian`` without the input checks, for callers whose arrays are already
    well-formed (the rig's own forward kinematics, every frame of a bake)."""
    lever = camera_origin - pivots
    # a x lever, written out: np.cross costs more than the rest of this function
    linear = np.empty_like(axes)
    linear[:, 0] = axes[:, 1] * lever[:, 2] - axes[:, 2] * lever[:, 1]
    linear[:, 1] = axes[:, 2] * lever[:, 0] - axes[:, 0] * lever[:, 2]
    linear[:, 2] = axes[:, 0] * lever[:, 1] - axes[:, 1] * lever[:, 0]
    angular = axes.copy()
    if prismatic.any():
        linear[prismatic] = axes[prismatic]
        angular[prismatic] = 0.0
    J = np.empty((6, len(axes)))
    J[:3] = camera_rotation.T @ linear.T
    # w is an axial vector: in a mirrored camera frame (det -1) its components change sign too
    J[3:] = (camera_rotation.T @ angular.T) * _handedness(camera_rotation)
    return J


def _handedness(rotation):
    """+1 for a right-handed frame (columns x, y, z), -1 for a mirrored one."""
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    return 1.0 if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) >= 0.0 else -1.0


def task_jacobian(interaction, jacobian):
    """H = L J(q): feature velocities from joint velocities (eq. 4-5)."""
    return interaction @ jacobian
