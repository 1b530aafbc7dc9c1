"""What every visual feature gives: its value s and its interaction matrix L (eq. 3).

A feature is built from a primitive expressed in the camera frame (see ``camera.py``
for the convention); ``interaction`` has one row per component of ``value`` and six
columns, one per component of the camera twist (vx, vy, vz, wx, wy, wz).
"""

from typing import NamedTuple

import numpy as np


class Feature(NamedTuple):
    """Value s (k,) and interaction matrix L (k, 6) of a visual feature."""

    value: np.ndarray
    interaction: np.ndarray


def stack_features(features):
    """One feature from several, rows stacked in order (eq. 13)."""
    features = list(features)
    return Feature(
        np.concatenate([f.value for f in features]),
        np.vstack([f.interaction for f in features]),
    )
