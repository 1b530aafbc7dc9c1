"""Many rigs' steps of the law at once: ``servo_step`` (eq. 1, 2, 6, 9-11) over a stack of tasks.

A crowd served live asks the law for one step per rig a frame, each a few small matrices: one rig
after another, numpy's per-call cost is most of the step (the crowd's 9-joint, 3-row tasks: 30 us a
rig). ``servo_steps`` stacks the tasks of the same size and takes the step that most frames take
for all of them in batched numpy calls:

    q' = D (H D)^T (H D (H D)^T)^-1 r  +  D P D^-1 z (boosted)      r = -lambda e - (1 - lambda dt) ds/dt

(the exact inverse of every direction: full rank, no weak direction; ``split.py``), accepted when it
needs nothing more: no joint past or into an activation zone (REDUNDANCY, eq. 12; GRADIENT's
thresholds, eq. 8), every joint within its bounds and speed limit, its inputs passing the law's own
checks (finite sums, valid weights). Every other step (a weak or missing direction, a joint near its
limit, a step that would cross one, an input the law refuses) is handed to ``servo_step`` itself,
alone, so each rig's step is the law's (tested equal to ``servo_step`` on every path,
tests/servo/test_batch.py); only rounding differs (products summed in another order: a direction
within rounding of the weak cut may be taken as strong here, and as weak, exact within its reach,
by the law). Whatever a stacked computation meets, ``servo_steps`` never raises: a group it cannot
stack is stepped rig by rig.
"""

import math

import numpy as np

from .law import MAX_GAIN_STEP, MAX_SECONDARY_BOOST, StepResult, servo_step
from .saturation import BOUND_MARGIN

try:                        # numpy's own gufunc over a stack of matrices, without np.linalg.eigh's checks
    from numpy.linalg._umath_linalg import eigh_lo as _eigh
except ImportError:         # pragma: no cover - another numpy layout
    _eigh = np.linalg.eigh

#: below this many rigs of one size the stacked arrays cost more than they save: each alone
SMALLEST_BATCH = 4


#: ``servo_step``'s positional arguments, in order
ARGUMENTS = ("H", "error", "q", "dt", "limits", "settings", "weights", "feature_velocity", "secondary_velocity",
             "reach_weights", "boosted_velocity", "boosted_joints")
_PADDING = (None,) * len(ARGUMENTS)


def servo_steps(requests):
    """The law's step for each request (a tuple of ``servo_step``'s positional arguments, ``ARGUMENTS``;
    the trailing ones may be left out): a list, in order, of ``StepResult`` or, for a request
    ``servo_step`` refuses, the exception it raised (its ``ServoError``). Never raises."""
    if len(requests) < SMALLEST_BATCH:                    # (one live rig, a few: each alone, nothing grouped)
        return [_alone(request) for request in requests]
    results = [None] * len(requests)
    sizes = {}
    width = len(ARGUMENTS)
    for index, request in enumerate(requests):
        H = request[0]
        if type(H) is not np.ndarray or H.ndim != 2 or not 7 <= len(request) <= width or \
                (len(request) > 8 and request[8] is not None):
            shape = None                                  # (the law checks and refuses, or steps, alone)
        else:
            shape = H.shape
        sizes.setdefault(shape, []).append(index)
    for shape, indices in sizes.items():
        if shape is not None and len(indices) >= SMALLEST_BATCH:
            try:
                done = _stacked(shape, [(r if len(r) == width else r + _PADDING[len(r):])
                                        for r in map(requests.__getitem__, indices)])
            except Exception:                             # (inputs no check foresaw, an empty task): each rig alone
                done = [None] * len(indices)
        else:
            done = [None] * len(indices)
        for index, result in zip(indices, done):
            results[index] = result if result is not None else _alone(requests[index])
    return results


def _alone(request):
    """``servo_step(*request)``, or the exception it raised (its ``ServoError`` for an input it refuses)."""
    try:
        return servo_step(*request)
    except Exception as exc:
        return exc


def _stacked(shape, requests):
    """The free step of requests whose H are all ``shape`` (l, n), each as a ``StepResult``, or None for
    those that need more than the free step (``servo_step`` then takes them)."""
    l, n = shape
    count = len(requests)
    H, error, q, dts, limits, settings, weights, feature, _, reach, boosted, joints = zip(*requests)
    try:
        H = np.array(H, dtype=float)
        error = np.array(error, dtype=float)
        q = np.array(q, dtype=float)
        dt = np.array(dts, dtype=float)
    except (TypeError, ValueError):                       # ragged or not numbers: each alone
        return [None] * count
    if error.shape != (count, l) or q.shape != (count, n) or dt.shape != (count,):
        return [None] * count
    law = _settings_arrays(settings)
    rows = _rows(limits, law[3], n)
    scales = _scales(weights, n)
    if rows is None or scales is None:
        return [None] * count
    scale, valid = scales                          # (a rig whose weights the law refuses: alone)
    valid = valid & (dt > 0.0)           # (a time step the law refuses: that rig alone; an infinite one fails the bounds)
    if any(r is not None for r in reach):
        valid &= _valid_reach(reach, n)
    with np.errstate(all="ignore"):
        gain = np.minimum(law[0], MAX_GAIN_STEP / dt)      # ``effective_gain``
    rate = error * -gain[:, None]
    if any(f is not None for f in feature):
        try:
            velocity = np.array([np.zeros(l) if f is None else f for f in feature], dtype=float)
        except (TypeError, ValueError):
            return [None] * count
        if velocity.shape != (count, l):
            return [None] * count
        rate -= (1.0 - gain * dt)[:, None] * velocity
    secondary = None
    if any(z is not None for z in boosted):     # (checked as the law checks it, even where there is no kernel)
        secondary, fine = _boosted(boosted, joints, n)
        valid = valid & fine
        if l >= n:
            secondary = None
    with np.errstate(all="ignore"):         # (a rig's NaN or rank loss: its step is the law's, alone)
        return _free(H * scale[:, None, :], scale, rate, gain, q, dt, law, rows, secondary, valid)


def _free(Hs, scale, rate, gain, q, dt, law, rows, secondary, valid):
    """``_stacked``'s free steps from the rigs' H D (``Hs``), D, wanted feature rates, gains, joints, time
    steps, stacked settings and limits (``_settings_arrays``, ``_rows``), boosted secondary tasks
    (``_boosted``, or None) and which rigs' inputs are valid (``valid``)."""
    count, l, n = Hs.shape
    Hst = Hs.transpose(0, 2, 1)
    left = l < n
    squares, vectors = _eigh(np.matmul(Hs, Hst) if left else np.matmul(Hst, Hs))    # ascending, per rig
    top = squares[:, -1]
    smallest = squares[:, 0]
    # the free step inverts every direction exactly: none weak, so full rank (m = l or n; the conditioning is
    # at least the rank tolerance: ``ServoSettings``); a direction exactly at the weak cut is left to the law
    free = valid & np.isfinite(squares.sum(axis=1)) & (top >= 1e-24) & (smallest > law[1] * top)   # (as ``split_task``)
    if left:
        coefficients = np.matmul(rate[:, None, :], vectors)                            # U^T r
        candidate = np.matmul(Hst, np.matmul(vectors, (coefficients[:, 0] / squares)[:, :, None]))[:, :, 0]
    else:
        coefficients = np.matmul(np.matmul(rate[:, None, :], Hs), vectors)             # V^T (H D)^T r
        candidate = np.matmul(vectors, (coefficients[:, 0] / squares)[:, :, None])[:, :, 0]
    candidate *= scale
    if secondary is not None:                   # (only with a kernel: l < n)
        z, mask, has = secondary
        basis = np.matmul(Hst, vectors) / np.sqrt(squares)[:, None, :]                # V = (H D)^T U / sigma
        inverse = np.divide(1.0, scale, out=np.zeros_like(scale), where=scale > 0.0)
        unscaled = z * inverse
        wanted = (unscaled - np.matmul(basis, np.matmul(unscaled[:, None, :], basis).transpose(0, 2, 1))[:, :, 0]) * scale
        done = wanted * mask                    # ``law._secondary_boost``
        along = (z * done).sum(axis=1)
        size = (done * done).sum(axis=1)
        boost = np.where((along > 0.0) & (size > 0.0), np.clip(along / size, 1.0, MAX_SECONDARY_BOOST), 1.0)
        candidate += np.where(has[:, None], wanted * boost[:, None], 0.0)
    free &= np.isfinite(candidate.sum(axis=1) + q.sum(axis=1))     # (as the law: NaN, inf, a sum that overflows)
    steps = candidate * dt[:, None]
    moved = q + steps
    low, high, inner_low, inner_high, fastest = rows
    free &= ((inner_low <= moved) & (moved <= inner_high) & (np.abs(candidate) <= fastest)).all(axis=1)
    redundancy, gradient = law[2]
    if redundancy is not None:      # into a zone, toward its limit, at q + q' dt (``limits.check_step``)
        into = ((steps > np.maximum(high - q, 0.0)) | (steps < np.minimum(low - q, 0.0))).any(axis=1)
        free &= ~(redundancy & into)
    if gradient is not None:        # past a threshold (eq. 8)
        free &= ~(gradient & ((q > high) | (q < low)).any(axis=1))
    m = l if left else n
    results = [None] * count
    none = _nothing(n)
    gains = gain.tolist()
    for index in np.flatnonzero(free).tolist():
        results[index] = StepResult(candidate[index], 1.0, m, none, none, False, 0, gains[index], 0.0)
    return results


def _boosted(boosted, joints, n):
    """((z, joints mask, which rigs have one), each stacked, of the rigs' boosted secondary tasks
    (``servo_step``'s ``boosted_velocity`` and ``boosted_joints``), which rigs' are valid: n numbers of a
    finite sum, as the law checks them; the others' rows are 0, their steps the law's alone)."""
    count = len(boosted)
    if all(b is not None for b in boosted) and all(j is not None for j in joints):   # (a crowd's recentring eyes: stacked at once, checked so)
        try:
            z = np.array(boosted, dtype=float)
            mask = np.array(joints, dtype=float)
        except (TypeError, ValueError):
            z = mask = None
        if z is not None and z.shape == (count, n) and mask.shape == (count, n):
            return (z, mask, np.ones(count, dtype=bool)), np.isfinite(z.sum(axis=1))
    z = np.zeros((count, n))
    mask = np.zeros((count, n))
    has = np.zeros(count, dtype=bool)
    valid = np.ones(count, dtype=bool)
    for index, (velocity, chosen) in enumerate(zip(boosted, joints)):
        if velocity is None:
            continue
        try:
            velocity = np.asarray(velocity, dtype=float)
            chosen = None if chosen is None else np.asarray(chosen, dtype=float)
        except (TypeError, ValueError):
            valid[index] = False
            continue
        if velocity.shape != (n,) or not math.isfinite(float(velocity.sum())) or \
                (chosen is not None and chosen.shape != (n,)):
            valid[index] = False
            continue
        z[index], has[index] = velocity, True
        if chosen is not None:
            mask[index] = chosen
    return (z, mask, has), valid


def _valid_reach(reach, n):
    """Per rig, whether its reach weights are None or n non-negative numbers (as the law checks them)."""
    valid = np.ones(len(reach), dtype=bool)
    for index, weights in enumerate(reach):
        if weights is not None:
            try:
                weights = np.asarray(weights, dtype=float)
            except (TypeError, ValueError):
                valid[index] = False
                continue
            valid[index] = weights.shape == (n,) and math.isfinite(float(weights.sum())) and float(weights.min()) >= 0.0
    return valid


_empty = {}


def _nothing(n):
    """A read-only mask of n False (a step's ``critical`` and ``saturated`` when nothing binds)."""
    found = _empty.get(n)
    if found is None:
        found = _empty[n] = np.zeros(n, dtype=bool)
        found.flags.writeable = False
    return found


_known_settings = {}


def _settings_arrays(settings):
    """(gain, conditioning^2, (REDUNDANCY mask or None, GRADIENT mask or None), rho)
    over the rigs' ``ServoSettings`` (frozen), kept per the tuple of them."""
    key = tuple(map(id, settings))
    found = _known_settings.get(key)
    if found is not None:
        return found[1]
    methods = [s.method for s in settings]
    masks = tuple(np.array([m == name for m in methods]) if name in methods else None
                  for name in ("REDUNDANCY", "GRADIENT"))
    arrays = (np.array([s.gain for s in settings]), np.array([s.conditioning ** 2 for s in settings]), masks,
              tuple(s.rho for s in settings))
    if len(_known_settings) >= 16:
        _known_settings.clear()
    _known_settings[key] = (settings, arrays)        # (the settings kept: their ids stay theirs)
    return arrays


_known_rows = {}


def _rows(limits, rhos, n):
    """(activation lower, upper, inner lower, upper, max speed), each (rigs, n), of the rigs' limits at
    their rho, kept per the rigs' limits and rho (a crowd's rigs keep theirs from frame to frame); None
    when a rig's limits are not for n joints."""
    key = (tuple(map(id, limits)), rhos)
    found = _known_rows.get(key)
    if found is not None:
        return found[1]
    if any(limit is None or getattr(limit, "size", None) != n for limit in limits):
        return None
    rows = [limit.check_rows(rho, BOUND_MARGIN) for limit, rho in zip(limits, rhos)]
    stacked = np.array(rows, dtype=float).reshape(len(limits), n, 5).transpose(2, 0, 1)
    arrays = tuple(np.ascontiguousarray(a) for a in stacked)
    if len(_known_rows) >= 16:
        _known_rows.clear()
    _known_rows[key] = (limits, arrays)              # (the limits kept: their ids stay theirs)
    return arrays


_known_scales = {}


def _scales(weights, n):
    """(D = sqrt(w) of each rig's weights (rigs, n), which rigs' weights are valid: the others' rows are 1,
    and each of those rigs' steps refuses them alone), kept per n and the weights' shapes and values (read-only
    arrays of floats that own their data, which a rig's session passes every frame: per the arrays themselves,
    kept with it; a read-only view may change with its base); None when they are not numbers."""
    fixed = all(type(w) is np.ndarray and not w.flags.writeable and w.base is None and w.dtype == np.float64
                for w in weights)
    try:
        key = (n, tuple(map(id, weights))) if fixed else \
            (n, tuple(None if w is None else (np.shape(w), np.asarray(w, dtype=float).tobytes()) for w in weights))
    except (TypeError, ValueError):
        return None
    found = _known_scales.get(key)
    if found is not None:
        return found[:2]
    count = len(weights)
    rows = []
    valid = np.ones(count, dtype=bool)
    for index, w in enumerate(weights):
        w = np.ones(n) if w is None else np.asarray(w, dtype=float)
        total = float(w.sum()) if w.shape == (n,) else math.nan          # (as the law: a sum that overflows is refused)
        if not (math.isfinite(total) and total > 0.0) or (w < 0.0).any():
            valid[index] = False
            w = np.ones(n)
        rows.append(w)
    scale = np.sqrt(np.array(rows))
    scale.flags.writeable = valid.flags.writeable = False
    if len(_known_scales) >= 16:
        _known_scales.clear()
    _known_scales[key] = (scale, valid, weights if fixed else None)    # (read-only arrays kept: their ids stay theirs)
    return scale, valid
