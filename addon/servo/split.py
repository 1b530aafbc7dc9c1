"""The main task split once a step: rank, combination matrix, filtered inverse and kernel (eq. 1, 6).

One symmetric eigendecomposition of the joint-space Gram matrix (H D)^T (H D) = V diag(sigma^2) V^T
gives everything the law needs:

* the rank m of H (singular values above ``rank_tolerance`` x the largest), so that
  J1 = C H with C = U_m^T (eq. 6) is m x n and full rank, and J1^+ C e = H^+ e;
* the main task's joint velocity (J1 D)^# r for a wanted feature rate r. Directions with sigma
  at least ``conditioning`` x the largest are inverted exactly (1/sigma). A weaker direction (an
  eye translation a spine's rotations make only with lever arms of centimetres) would ask for
  joint velocities 1/sigma times its error: steps far outside the range where H is valid, the
  error jumping instead of falling. It is inverted exactly while the step it asks for stays
  within ``reach``, and damped by the smallest nu that keeps it there beyond (1/(sigma^2 + nu)
  on sigma U^T r: a trust region, Levenberg-Marquardt on the weak directions only). Near the
  goal the steps are small and every direction is exact again, so the error still converges;
* an orthonormal basis E of Ker (J1 D), for the secondary task and the joint-limit schemes
  (eq. 1, 9-12): E is exact to rounding, so their motion never disturbs the task.

The Gram matrix squares the condition number: singular values are resolved down to about
1e-7 of the largest, below the default rank tolerance (1e-6) and far below the weak threshold (0.1).
"""

import math

import numpy as np

from .errors import ServoError

try:                        # numpy's own gufunc, without np.linalg.eigh's Python checks (called once a step)
    from numpy.linalg._umath_linalg import eigh_lo as _eigh
except ImportError:         # pragma: no cover - another numpy layout
    _eigh = np.linalg.eigh

_add = np.add.reduce
_maximum = np.maximum


class TaskSplit:
    """H D split once: ``top`` its largest singular value, ``rank`` m, ``kernel`` E (n x n-m),
    ``solve(r, reach)`` = (J1 D)^# r, and ``weak``: how many of the m directions are weak
    (sigma < epsilon)."""

    __slots__ = ("Hs", "top", "rank", "kernel", "weak", "_basis", "_squares")

    def __init__(self, Hs, top, rank, kernel, weak, basis, squares):
        self.Hs = Hs
        self.top = top
        self.rank = rank
        self.kernel = kernel
        self.weak = weak
        self._basis = basis
        self._squares = squares

    def solve(self, rate, reach=math.inf):
        """(J1 D)^# r in scaled coordinates, and the damping nu = mu^2 it took (0: the exact inverse).

        V diag(1 / (sigma^2 + nu_i)) V^T (H D)^T r, with nu_i = 0 for the strong directions and,
        for the weak ones, the smallest nu >= 0 that keeps their part of the velocity within
        ``reach`` (a trust region: Levenberg-Marquardt on the weak directions only).
        """
        basis, squares = self._basis, self._squares
        projected = (self.Hs.T @ rate) @ basis              # V^T (H D)^T r = sigma U^T r
        weak = self.weak
        if not weak:
            return basis @ (projected / squares), 0.0
        h, low = projected[:weak], squares[:weak]         # ascending: the weak ones first
        nu = _trust_damping(h, low, reach)
        if nu:
            squares = squares.copy()
            squares[:weak] += nu
        return basis @ (projected / squares), nu


def _trust_damping(h, squares, reach):
    """Smallest nu >= 0 with |h / (squares + nu)| <= reach (Newton on 1/|.|, Hebden's iteration)."""
    size = float(np.sqrt(((h / squares) ** 2).sum()))
    if size <= reach:
        return 0.0
    nu = 0.0
    for _ in range(30):
        inverse = 1.0 / (squares + nu)
        part = h * inverse
        size = float(np.sqrt(part @ part))
        if size <= reach * (1.0 + 1e-6):
            break
        slope = float((part * part) @ inverse) / size      # -d|part|/dnu
        nu += (size - reach) / slope * (size / reach)      # Newton on 1/|part(nu)|: converges from below
    return nu


def split_task(Hs, rank_tolerance=1e-6, conditioning=1e-1):
    """``TaskSplit`` of H D (l x n): one eigendecomposition of the n x n Gram matrix."""
    gram = Hs.T @ Hs
    if not math.isfinite(_add(_add(gram))):
        raise ServoError("H contains NaN or infinite values")
    squares, vectors = _eigh(gram)                        # ascending
    top = float(squares[-1])
    if top < 1e-24:
        raise ServoError("the task does not depend on the chain's joints (H is zero): "
                         "nothing the chain does changes what the eye sees")
    n = squares.size
    cut = rank_tolerance * rank_tolerance * top
    m = n if squares[0] > cut else int(np.count_nonzero(squares > cut))
    m = min(m, Hs.shape[0])                               # at most l independent rows
    kept = squares[n - m:]
    weak = int(np.count_nonzero(kept < conditioning * conditioning * top))
    return TaskSplit(Hs, math.sqrt(top), m, vectors[:, :n - m], weak, vectors[:, n - m:], kept)
