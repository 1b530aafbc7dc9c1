"""The main task split once a step: rank, combination matrix, filtered inverse and null space (eq. 1, 6).

One symmetric eigendecomposition of the smaller Gram matrix of H D gives everything the law needs:
(H D)(H D)^T = U diag(sigma^2) U^T (l x l) when the task has fewer rows than the chain has joints
(the usual case: a point on a 9-joint chain, a painting on 12), else (H D)^T (H D) = V diag(sigma^2)
V^T (n x n). Then:

* the rank m of H (singular values above ``rank_tolerance`` x the largest), so that
  J1 = C H with C = U_m^T (eq. 6) is m x n and full rank, and J1^+ C e = H^+ e;
* the main task's joint velocity (J1 D)^# r for a wanted feature rate r, as
  (H D)^T U_m diag(1 / (sigma^2 + nu)) U_m^T r (= V_m diag(sigma / (sigma^2 + nu)) U_m^T r).
  Directions with sigma at least ``conditioning`` x the largest are inverted exactly (nu = 0). A
  weaker direction (an eye translation a spine's rotations make only with lever arms of
  centimetres) would ask for joint velocities 1/sigma times its error: steps far outside the range
  where H is valid, the error jumping instead of falling. It is inverted exactly while the step it
  asks for stays within ``reach``, and damped by the smallest nu that keeps it there beyond (a
  trust region: Levenberg-Marquardt on the weak directions only). Near the goal the steps are small
  and every direction is exact again, so the error still converges;
* the null space Ker (J1 D), for the secondary task and the joint-limit schemes (eq. 1, 9-12),
  through its projector P = I - V_m V_m^T with V_m = (H D)^T U_m diag(1 / sigma): P z, or the columns
  P[:, S] of the joints S a scheme brakes or holds (for any orthonormal basis E of the kernel,
  E E^T = P and E E_S^T = P[:, S], so no basis of the kernel is ever needed). V_m is made when
  first asked for: a step where no joint nears a limit and no secondary task is given never needs it.

A Gram matrix squares the condition number: singular values are resolved down to about 1e-7 of the
largest, below the default rank tolerance (1e-6) and far below the weak threshold (0.1).

The products are ``ndarray.dot``: on arrays this small it costs half of ``@`` (numpy 1.26: 0.34
against 0.73 us a matrix-vector product, 0.66 against 1.9 us the 8 x 8 Gram of an 8 x 18 H, measured).
"""

import math

import numpy as np

from .errors import ServoError

try:                        # numpy's own gufunc, without np.linalg.eigh's Python checks (called once a step)
    from numpy.linalg._umath_linalg import eigh_lo as _eigh
except ImportError:         # pragma: no cover - another numpy layout
    _eigh = np.linalg.eigh

_add = np.add.reduce


class TaskSplit:
    """H D split once: ``top`` its largest singular value, ``rank`` m, ``solve(r, reach)`` = (J1 D)^# r,
    ``weak``: how many of the m directions are weak (sigma < conditioning x top), and its null space
    Ker (J1 D) through the projector P = I - V V^T (V: the m right singular vectors, made when first
    asked for): ``project(z)`` = P z, ``kernel_columns(S)`` = P[:, S], ``kernel_size`` = n - m."""

    __slots__ = ("Hs", "top", "rank", "weak", "kernel_size", "_left", "_basis", "_squares", "_values", "_sigmas", "_rows",
                 "_rows_error")

    def __init__(self, Hs, top, rank, weak, left, basis, squares, values):
        self.Hs = Hs
        self.top = top
        self.rank = rank
        self.weak = weak
        self.kernel_size = Hs.shape[1] - rank
        self._left = left              # basis: U_m (l x m) when True, else V_m (n x m)
        self._basis = basis
        self._squares = squares        # sigma^2 of the m directions, ascending
        self._values = values          # the same as a list
        self._sigmas = None
        self._rows = None if left else basis
        self._rows_error = None

    @property
    def row_basis(self):
        """V_m (n x m): an orthonormal basis of the row space of H D, V_m = (H D)^T U_m / sigma (to
        ``projector_error``; ``refine`` makes it orthonormal to rounding)."""
        rows = self._rows
        if rows is None:
            sigmas = self._sigmas
            if sigmas is None:
                sigmas = self._sigmas = np.sqrt(self._squares)
            rows = self._rows = self.Hs.T.dot(self._basis) / sigmas
        return rows

    def refine(self):
        """Make the row basis orthonormal to rounding (``_orthonormal``), its distance from it measured;
        True when it was done now (the projector's columns and ``projector_error`` are then new), False
        when it had been, or V came orthonormal from the n x n Gram."""
        if self._rows_error is not None or not self._left:
            return False
        self._rows, self._rows_error = _orthonormal(self.row_basis)
        return True

    @property
    def smallest(self):
        """The smallest singular value of H D kept (the rank's)."""
        return math.sqrt(self._values[0])

    @property
    def projector_error(self):
        """How far the projector P = I - V V^T may be from the exact one, entry by entry: the row basis'
        distance from orthonormal, max |V^T V - I|, and the rounding of its products (n eps). Made from
        the l x l Gram (``left``), V is orthonormal only to about eps (sigma_max / sigma_min)^2 (4 times
        that is taken) until ``refine`` measures it; from the n x n Gram, V is orthonormal but its weak
        directions' span is off by about as much (eigh's eigenvectors of a Gram that squares kappa), which
        no re-orthonormalisation corrects: that estimate stays."""
        error = self._rows_error
        if error is None:      # (from the n x n Gram V is orthonormal, but its span is as far off: refine cannot help)
            error = _ROW_BASIS_ROUNDING * self._values[-1] / self._values[0]
        return error + self.Hs.shape[1] * _EPS

    def project(self, z):
        """P z: the part of z (scaled coordinates) in Ker (J1 D), whose motion never moves the task (eq. 1)."""
        rows = self.row_basis
        return z - rows.dot(z.dot(rows))

    def kernel_columns(self, joints):
        """P[:, S] (n x |S|) for the joint indices S: E E_S^T for any orthonormal basis E of the kernel,
        so that P[S, S] = E_S E_S^T. The joint-limit schemes hold or brake joints S through them."""
        rows = self.row_basis
        columns = rows.dot(rows.take(joints, axis=0).T)
        np.negative(columns, out=columns)
        for column, joint in enumerate(joints):          # + I[:, S] (a few entries: plain indexing)
            columns[joint, column] += 1.0
        return columns

    def solve(self, rate, reach=math.inf, counted=None):
        """((J1 D)^# r in scaled coordinates, the damping nu it took (0: the exact inverse), the share of
        r's image motion (in the task's rank) that damping held back: 0 to 1).

        (H D)^T U diag(1 / (sigma^2 + nu t_i^2)) U^T r, with t_i = 0 for the strong directions and,
        for the weak ones, the smallest nu >= 0 that keeps their part of the velocity within
        ``reach``. ``counted`` (n,): how much each joint's motion counts toward the reach (None: all
        1; 0 for a root translation, whose image motion stays linear over metres): weak direction i
        is then held within reach / |counted * v_i| (a trust region diagonal in the task's own
        directions, Levenberg-Marquardt on the weak directions only).
        """
        basis, squares, weak = self._basis, self._squares, self.weak
        left = self._left
        coefficients = rate.dot(basis) if left else self.Hs.T.dot(rate).dot(basis)    # U^T r, or V^T (H D)^T r
        nu = 0.0
        if weak:                                            # a few weak directions: plain arithmetic
            values = self._values
            c = coefficients.tolist()
            if left:                                        # h_i = sigma_i u_i^T r
                h = [c[i] * math.sqrt(values[i]) for i in range(weak)]
            else:
                h = c[:weak]
            share = None
            if counted is not None:                         # |counted * v_i|, v_i = (H D)^T u_i / sigma_i
                directions = self.row_basis[:, :weak]
                share = np.sqrt(((counted[:, None] * directions) ** 2).sum(axis=0)).tolist()
            nu, damping = _trust_damping(h, values[:weak], reach, share)
            if nu:
                y = [ci / (vi + di) for ci, vi, di in zip(c, values, damping)] + \
                    [ci / vi for ci, vi in zip(c[weak:], values[weak:])]
                solved = basis.dot(y)
                # the image motion along u_i is (u_i^T r) sigma^2 / (sigma^2 + d_i): d_i / (sigma^2 + d_i) of it held back
                along = c if left else [ci / math.sqrt(vi) for ci, vi in zip(c, values)]
                held = sum((a * di / (vi + di)) ** 2 for a, vi, di in zip(along, values, damping))
                total = sum(a * a for a in along)
                return (self.Hs.T.dot(solved) if left else solved), nu, (math.sqrt(held / total) if total > 0.0 else 0.0)
        solved = basis.dot(coefficients / squares)
        return (self.Hs.T.dot(solved) if left else solved), nu, 0.0


_EPS = float(np.finfo(float).eps)
#: the row basis' distance from orthonormal, as made from the l x l Gram: about eps kappa^2 (measured
#: 1.9e-14 at kappa 14 and 7.8e-10 at kappa 4000, against 4.6e-14 and 3.5e-9), four times taken
_ROW_BASIS_ROUNDING = 4.0 * _EPS
#: the distance from orthonormal ``_orthonormal`` brings the row basis to
ORTHONORMAL_TOLERANCE = 1e-14


def _orthonormal(rows):
    """(V, max |V^T V - I|) for the columns V = (H D)^T U / sigma, corrected toward orthonormal.

    Made from the l x l Gram, V is orthonormal only to about eps kappa^2: 8e-10 for a task whose weakest
    direction is 1/4000 of its strongest. Its projector I - V V^T is then wrong by as much, and a joint
    the task fixes shows a kernel share of that rounding (1.9e-11 where it is 0), which the redundancy
    scheme would invert (eq. 11). A Newton-Schulz step V (3 I - V^T V) / 2 takes the distance d to
    about 3 d^2 / 4, its span (the row space of H D) kept; a QR when V is far from orthonormal."""
    size = rows.shape[1]
    for passes in range(5):
        gram = rows.T.dot(rows)
        gram.flat[::size + 1] -= 1.0
        error = float(np.abs(gram).max())                  # (of the rows returned)
        if error <= ORTHONORMAL_TOLERANCE or passes == 4:
            break
        if error >= 0.5:                                   # (not met with the rank tolerance's 1e-6)
            rows = np.linalg.qr(rows)[0]
        else:
            rows = rows - rows.dot(gram) * 0.5             # V (I - (V^T V - I) / 2)
    return rows, error


def _trust_damping(h, squares, reach, share=None):
    """(nu, nu t^2): the smallest nu >= 0 with |t h / (squares + nu t^2)| <= reach, t = ``share``
    (None: all 1), by Newton on 1/|.| (Hebden's iteration), and the damping it adds to each square.

    ``h``, ``squares``, ``share``: lists (a few weak directions: plain arithmetic, one pass an iteration).
    """
    t2 = [1.0] * len(h) if share is None else [t * t for t in share]
    a2 = [x * x * w for x, w in zip(h, t2)]               # (t h)^2
    reach2 = reach * reach
    if sum(a / (b * b) for a, b in zip(a2, squares)) <= reach2:
        return 0.0, 0.0
    # a direction with t = 0 moves only joints that do not count toward the reach (a root's translation):
    # it is never damped. None left (or a NaN in h, which the step's sum then refuses): no damping.
    alone = [(math.sqrt(a) / reach - b) / w for a, b, w in zip(a2, squares, t2) if w > 0.0]
    if not alone or not math.isfinite(sum(alone)):
        return 0.0, 0.0
    if len(h) == 1:                                        # one weak direction: |t h| / (s + nu t^2) = reach
        nu = alone[0]
        return nu, [nu * t2[0]]
    # each direction alone would need nu_i = (t |h| / reach - s) / t^2; the largest is a lower bound of
    # nu (the whole is longer than any part), where the iteration (monotone from below) may start
    nu = max(0.0, max(alone))
    limit = reach * (1.0 + 1e-6)
    for _ in range(30):
        size2 = slope = 0.0
        for a, b, w in zip(a2, squares, t2):
            d = b + nu * w
            part = a / (d * d)                             # (t y_i)^2
            size2 += part
            slope += part * w / d
        size = math.sqrt(size2)
        if size <= limit:
            break
        # -d|t y|/dnu = slope / size; Newton on 1/|t y(nu)| converges from below
        nu += (size - reach) * size * size / (slope * reach)
    return nu, [nu * w for w in t2]


def split_task(Hs, rank_tolerance=1e-6, conditioning=1e-1):
    """``TaskSplit`` of H D (l x n): one eigendecomposition of the smaller Gram matrix."""
    l, n = Hs.shape
    left = l < n
    squares, vectors = _eigh(Hs.dot(Hs.T) if left else Hs.T.dot(Hs))     # ascending
    values = squares.tolist()
    top = values[-1]
    if not math.isfinite(sum(values)):                    # NaN or inf in H reach the diagonal of its Gram
        raise ServoError("H contains NaN or infinite values")
    if top < 1e-24:
        raise ServoError("the task does not depend on the chain's joints (H is zero): "
                         "nothing the chain does changes what the eye sees")
    size = len(values)
    cut = rank_tolerance * rank_tolerance * top
    first = 0
    while values[first] <= cut:                           # ascending: the rank is what lies above the cut
        first += 1
    weak_cut = conditioning * conditioning * top
    weak = 0
    while values[first + weak] < weak_cut:
        weak += 1
    m = size - first
    basis = vectors[:, first:] if first else vectors
    kept = squares[first:] if first else squares
    return TaskSplit(Hs, math.sqrt(top), m, weak, left, basis, kept, values[first:] if first else values)
