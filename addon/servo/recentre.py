"""The eyes come back to the centre of their range while the gaze holds (issue 13): a secondary task
in the null space of the gaze task (eq. 2's second term, (I - J1^+ J1) z), so the head and the trunk
take over the gaze as the eyes recentre, as the vestibulo-ocular reflex does in a person.

    z_i = -rate (q_i - centre_i)   on the eye's joints,   0 elsewhere

``servo_step`` keeps only z's projection on Ker J1 (weighted): the image does not move for it.
"""

import numpy as np


def recentre_velocity(q, centre, eye_mask, rate):
    """z (n,): the joint velocity that brings the eye joints (``eye_mask``) back to ``centre`` at
    ``rate`` (1/s); zeros when no joint is an eye."""
    q = np.asarray(q, dtype=float)
    mask = np.asarray(eye_mask, dtype=bool)
    z = np.zeros(q.size)
    z[mask] = -rate * (q[mask] - np.asarray(centre, dtype=float)[mask])
    return z
