"""The one exception type of the servo core.

Every bad input (a target behind the eye, a degenerate feature, a singular task,
NaN input, mismatched sizes, inverted limits ...) raises :class:`ServoError` with a
sentence a user can read; the core never returns NaN.
"""

import math

import numpy as np

_add = np.add.reduce


class ServoError(ValueError):
    """Raised for input the visual-servo core cannot work with."""


def finite_array(value, name, shape=None):
    """``value`` as a float array, checked finite and (optionally) of ``shape``.

    ``shape`` may contain ``None`` for a free dimension.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ServoError(f"{name} must be numbers, got {value!r}") from exc
    if shape is not None and len(shape) == 1 and shape[0] is not None:
        # vectors (points, image points), every frame: one shape test and one sum
        if array.shape != shape:
            raise ServoError(f"{name} must have shape {shape[0]}, got {array.shape}")
        if not math.isfinite(float(array.sum())):
            raise ServoError(f"{name} contains NaN or infinite values")
        return array
    if shape is not None and len(shape) == 2 and array.ndim == 2 \
            and shape[0] in (None, array.shape[0]) and shape[1] in (None, array.shape[1]):
        # matrices (corners, points), every frame: one sum stands for all finite entries
        if array.size and not math.isfinite(float(_add(_add(array)))):
            raise ServoError(f"{name} contains NaN or infinite values")
        return array
    if shape is not None:
        if array.ndim != len(shape) or any(
            want is not None and have != want for have, want in zip(array.shape, shape)
        ):
            want_text = "x".join("n" if s is None else str(s) for s in shape) or "a scalar"
            raise ServoError(f"{name} must have shape {want_text}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ServoError(f"{name} contains NaN or infinite values")
    return array
