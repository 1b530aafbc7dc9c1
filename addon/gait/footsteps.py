"""Footsteps that never slide: a procedural walk over a root path known for every frame.

This is the locomotion module of Courty et al. 2001, section 4.2 ("the locomotion module
takes as inputs a speed and a direction"); here the input is the whole path of the root
(pelvis) that the bake computed, so each foothold is chosen on the body's future track and
a planted foot stays exactly still while the body walks over it.

The scheme, in units of the body's progress s (the horizontal path length walked by the
mid-hip point, S its total) with D = ``step_length``:

* step i (right, left, right, ...) plants its foot at c_i = min((i+1) D, S): under that
  foot's hip at the moment s = c_i, shifted by the frame-0 ankle - hip offset (in world),
  at the frame-0 ankle height; the last two steps plant at S, so the walk ends with both
  feet under the body, as they started;
* a foot lands when the body is ``lead`` D short of its new plant (s = c_i - lead D) and
  lifts when the body is lead D past its old one (s = c_i - (2 - lead) D): the stance lasts
  2 lead D of progress and the swing 2 (1 - lead) D, so lead > 1/2 gives double support;
* a swing never starts before the previous step has landed (one foot in the air at most);
  the last step lands at s = S, and when the body stops too soon for a natural landing
  the remaining progress is split evenly between the remaining steps;
* the swing is timed by progress, not frames (when the body stops, the foot stops): with f
  its fraction, the foot moves horizontally by the smoothstep 3f^2 - 2f^3 and rises by
  lift sin(pi f) min(1, step distance / D); between swings it is bitwise at its plant.
"""

from typing import NamedTuple

import numpy as np

STILL = 1e-6        # a total progress below this is no walk at all
TOLERANCE = 1e-9    # slack on the reach of a two-bone leg


class FootPlan(NamedTuple):
    """Ankle targets (N, 3) per frame, which foot is planted (N,), and the steps in order,
    each (foot 'L' or 'R', landing frame index (float), landing position (3,))."""

    left: np.ndarray
    right: np.ndarray
    left_planted: np.ndarray
    right_planted: np.ndarray
    steps: list


def _points(name, value, ndim=None):
    """A finite float array of 3-D points, (3,) or (N, 3) (or exactly ``ndim`` dimensions)."""
    a = np.asarray(value, dtype=float)
    if a.ndim not in ((1, 2) if ndim is None else (ndim,)) or a.shape[-1] != 3 or a.size == 0:
        want = "(3,) or (N, 3)" if ndim is None else ("(3,)", "(N, 3)")[ndim - 1]
        raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains non-finite values")
    return a


def _positive(name, value, allow_zero=False):
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        kind = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a finite {kind} number, got {value}")
    return value


def _frame_at(s, c):
    """The first fractional frame at which the non-decreasing progress s reaches each c."""
    k = np.clip(np.searchsorted(s, c, side="left"), 1, len(s) - 1)
    return np.clip(k - 1 + (c - s[k - 1]) / np.maximum(s[k] - s[k - 1], 1e-300), 0, len(s) - 1)


def _at(points, t):
    """Points (N, 3) linearly interpolated at fractional frames t."""
    k = np.minimum(np.floor(t).astype(int), len(points) - 2)
    u = (t - k)[:, None]
    return points[k] * (1 - u) + points[k + 1] * u


def plan_feet(hips_left, hips_right, ankles_left, ankles_right,
              step_length=0.3, lead=0.6, lift=0.05):
    """Ankle targets that never slide for hips moving over horizontal ground (z up).

    ``hips_*`` are the (N, 3) world hip positions per frame, ``ankles_*`` the (3,) ankles
    at frame 0 (their heights are the planted heights); ``lead`` in [0, 1) is how far
    ahead of the body, in step lengths, a foot lands. See the module docstring.
    """
    hips = {"L": _points("hips_left", hips_left, 2), "R": _points("hips_right", hips_right, 2)}
    if hips["L"].shape != hips["R"].shape:
        raise ValueError(f"hips_left {hips['L'].shape} and hips_right {hips['R'].shape} differ in shape")
    ankles = {"L": _points("ankles_left", ankles_left, 1), "R": _points("ankles_right", ankles_right, 1)}
    D = _positive("step_length", step_length)
    lift = _positive("lift", lift, allow_zero=True)
    lead = float(lead)
    if not 0 <= lead < 1:
        raise ValueError(f"lead must be in [0, 1), got {lead}")
    mid = (hips["L"] + hips["R"]) / 2
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(mid[:, :2], axis=0), axis=1))])
    S, N = s[-1], len(s)
    if S < STILL:
        feet = {f: np.tile(ankles[f], (N, 1)) for f in "LR"}
        return FootPlan(feet["L"], feet["R"], np.ones(N, bool), np.ones(N, bool), [])

    n = max(int(np.ceil(S / D)) - 1, 0) + 2      # up to the first plant at S, then the other foot
    c = np.minimum(np.arange(1, n + 1) * D, S)
    c[-2:] = S
    w0, w1, landed = np.empty(n), np.empty(n), 0.0
    for i in range(n):
        natural = c[i] - lead * D if i < n - 1 else S
        w1[i] = natural if landed < natural < S or i == n - 1 else landed + (S - landed) / (n - i)
        w0[i] = max(landed, c[i] - (2 - lead) * D)
        landed = w1[i]
    landing_frames, plant_frames = _frame_at(s, w1), _frame_at(s, c)

    feet, planted, plants = {}, {}, {}
    for first, foot in enumerate("RL"):
        idx = np.arange(first, n, 2)
        p = _at(hips[foot], plant_frames[idx]) + (ankles[foot] - hips[foot][0])
        p[:, 2] = ankles[foot][2]
        p = plants[foot] = np.vstack([ankles[foot], p])
        a, b = w0[idx], w1[idx]
        j = np.searchsorted(b, s, side="right")              # swings completed by each frame
        pos = p[j]                                           # a copy: bitwise the plant
        k = np.minimum(j, len(idx) - 1)
        swing = (j < len(idx)) & (s > a[k]) & (s < b[k])
        k = k[swing]
        f = (s[swing] - a[k]) / (b[k] - a[k])
        start, end = p[k], p[k + 1]
        pos[swing, :2] = start[:, :2] + (3 * f**2 - 2 * f**3)[:, None] * (end[:, :2] - start[:, :2])
        height = np.minimum(1.0, np.linalg.norm(end[:, :2] - start[:, :2], axis=1) / D)
        pos[swing, 2] = start[:, 2] + lift * np.sin(np.pi * f) * height
        feet[foot], planted[foot] = pos, ~swing
    steps = [("RL"[i % 2], float(landing_frames[i]), plants["RL"[i % 2]][i // 2 + 1].copy())
             for i in range(n)]
    return FootPlan(feet["L"], feet["R"], planted["L"], planted["R"], steps)


def _unit_perpendicular(u, b):
    """The unit part of b perpendicular to the unit u; any fixed perpendicular where b is parallel."""
    p = b - np.sum(b * u, axis=1, keepdims=True) * u
    n = np.linalg.norm(p, axis=1)
    parallel = n <= TOLERANCE * np.linalg.norm(b, axis=1)
    axis = np.where(np.abs(u[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    fallback = np.cross(u, axis)
    p = np.where(parallel[:, None], fallback, p)
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def two_bone_knee(hip, ankle, thigh_length, shin_length, bend_direction):
    """The knee (N, 3) of a thigh and shin from hip to ankle, bent toward bend_direction.

    Inputs are (3,) or (N, 3) (broadcast; N = 1 when all are single points). The knee is
    in the plane of ankle - hip and bend_direction, on the bend side. When the ankle is out
    of reach (farther than thigh + shin or nearer than |thigh - shin|, 1e-9 slack) the leg
    is straight along ankle - hip and ``reached`` is False. Hip = ankle points the leg down.
    """
    hip, ankle, bend = (np.atleast_2d(_points(n, v)) for n, v in
                        (("hip", hip), ("ankle", ankle), ("bend_direction", bend_direction)))
    thigh, shin = _positive("thigh_length", thigh_length), _positive("shin_length", shin_length)
    try:
        hip, ankle, bend = np.broadcast_arrays(hip, ankle, bend)
    except ValueError:
        raise ValueError(f"hip {hip.shape}, ankle {ankle.shape} and bend_direction {bend.shape}"
                         " must have the same number of frames") from None
    d = ankle - hip
    L = np.linalg.norm(d, axis=1)
    u = np.where(L[:, None] > 0, d / np.where(L > 0, L, 1)[:, None], [[0, 0, -1.0]])
    reached = (L <= thigh + shin + TOLERANCE) & (L >= abs(thigh - shin) - TOLERANCE)
    L = np.clip(L, abs(thigh - shin), thigh + shin)
    along = (thigh**2 - shin**2 + L**2) / (2 * np.maximum(L, 1e-300))   # law of cosines
    across = np.sqrt(np.maximum(thigh**2 - along**2, 0))
    knee = hip + along[:, None] * u + across[:, None] * _unit_perpendicular(u, bend)
    return knee, reached
