"""Two eyes on one chain (issue 13; the servo's part, which the rig layer does not use yet): the chain is a
tree, a shared trunk (spine, neck, head) and then one branch per eye, and both eyes' image tasks are
stacked in one H over the union of the joints (eq. 4-5 for each camera, stacked as eq. 13 stacks
features):

    H = [ L_left  J_left  ]      J_k (6 x n): the twist of eye k's camera; its columns are zero for
        [ L_right J_right ]      the joints not above eye k (the other eye's branch)

so ``servo_step(H, e, ...)`` moves the trunk for both eyes and each eye for its own image. Each eye
fixates the target; their vergence follows from the geometry (a near target: they converge; a far
one: parallel), with no vergence task of its own.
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
