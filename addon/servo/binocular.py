"""Two eyes on one chain (issue 13; the rig layer's ``RigSession`` stacks them): the chain is a
tree, a shared trunk (spine, neck, head) and then one branch per eye, and both eyes' image tasks are
stacked in one H over the union of the joints (eq. 4-5 for each camera, stacked as eq. 13 stacks
features):

    H = [ L_left  J_left  ]      J_k (6 x n): the twist of eye k's camera; its columns are zero for
        [ L_right J_right ]      the joints not above eye k (the other eye's branch)

so ``servo_step(H, e, ...)`` moves the trunk for both eyes and each eye for its own image. Each eye
fixates the target; their vergence follows from the geometry (a near target: they converge; a far
one: parallel), with no vergence task of its own.

While a target is out of view, only the first eye's task turns the chain (``RigSession``): the other
eye is yoked to it (``parallel_task``, Hering's law of equal innervation: the eyes move together),
two rows stacked under the first eye's that keep the two lines of sight parallel.
"""

import math

import numpy as np

from .errors import ServoError


def stack_eyes(errors, interactions, jacobians, above):
    """(H, e) of the eyes' tasks: ``errors`` [(k_i,)], ``interactions`` [(k_i, 6)], ``jacobians``
    [(6, n)] (each eye camera's twist for every joint of the tree), ``above`` [(n,) bool] (the joints
    that move that eye's camera: its trunk and its own branch)."""
    if not (len(errors) == len(interactions) == len(jacobians) == len(above)) or not errors:
        raise ServoError("stack_eyes needs one error, interaction, Jacobian and joint mask per eye")
    n = np.shape(jacobians[0])[1]
    rows, values = [], []
    for error, interaction, jacobian, mask in zip(errors, interactions, jacobians, above):
        mask = np.asarray(mask, dtype=bool)
        if np.shape(jacobian) != (6, n) or mask.shape != (n,):
            raise ServoError(f"each eye's Jacobian must be 6 x {n} and its joint mask {n} booleans")
        rows.append(np.asarray(interaction, dtype=float) @ (np.asarray(jacobian, dtype=float) * mask))
        values.append(np.asarray(error, dtype=float))
    return np.vstack(rows), np.concatenate(values)


def vergence(sight_left, sight_right):
    """The angle (degrees) between the two eyes' lines of sight (unit or not)."""
    a, b = np.asarray(sight_left, dtype=float), np.asarray(sight_right, dtype=float)
    cosine = float(a @ b) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, max(-1.0, cosine))))


def parallel_task(lead_rotation, lead_jacobian, follower_rotation, follower_jacobian):
    """(error (2,), H (2 x n)) of the follower eye looking along the leading eye's line of sight: the
    lead's sight is a point at infinity, seen by the follower at x = d_x / d_z, y = d_y / d_z (d: the
    lead's forward axis in the follower's frame), wanted at the centre (0, 0). A point at infinity
    moves in the image by the camera's rotation alone (eq. 3's last three columns), here the rotation
    of the follower relative to the lead: e' = L_w (w_f - R_f^T R_l w_l), with w = the last three rows
    of each camera's twist (``*_jacobian``, 6 x n, camera frames) and R the cameras' frames (R_wc,
    columns x right, y down, z forward in the world). The trunk turns both eyes alike: its columns
    cancel, and the row moves the two eyes' own joints only."""
    lead_rotation = np.asarray(lead_rotation, dtype=float)
    follower_rotation = np.asarray(follower_rotation, dtype=float)
    d = follower_rotation.T @ lead_rotation[:, 2]
    if d[2] <= 1e-6:
        raise ServoError("the two eyes look more than 90 degrees apart")
    x, y = d[0] / d[2], d[1] / d[2]
    rotation_rows = np.array([[x * y, -(1.0 + x * x), y], [1.0 + y * y, -x * y, -x]])
    relative = np.asarray(follower_jacobian, dtype=float)[3:6] \
        - follower_rotation.T @ lead_rotation @ np.asarray(lead_jacobian, dtype=float)[3:6]
    return np.array([x, y]), rotation_rows @ relative
