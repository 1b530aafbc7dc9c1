"""Seeded random joint-limit trials: random chains, limits, speed limits, targets (static,
reachable or not, and moving) and methods. Used by test_joint_limits.py and bench/limits.py.

A trial records whether any joint ever left its limits (it must never happen) and, for
a static target made from a pose inside the limits (so a solution exists), whether the
error converged.
"""

from typing import NamedTuple

import numpy as np

from addon.servo import (
    JointLimits, ServoError, ServoSettings, camera_jacobian, point_to_point, polygon_to_polygon,
    servo_step,
)
from synthetic import Chain, in_front_of, to_camera

DT = 1 / 30
GAIN = 3.0
STEPS = 150
CONVERGED = 1e-4
METHODS = ("NONE", "GRADIENT", "REDUNDANCY")
KINDS = ("reachable", "unreachable", "moving")


class Trial(NamedTuple):
    seed: int
    n: int
    method: str
    kind: str
    task: str
    crossings: int
    worst_excess: float
    speed_violations: int
    final_error: float
    converged: bool
    aborted: str


FIELD_OF_VIEW = 0.7     # |x|, |y| of a visible point in normalized coordinates (about 70 degrees)


def _visible(points_camera):
    points_camera = np.atleast_2d(points_camera)
    return bool(np.all(points_camera[:, 2] > 0.2)
                and np.all(np.abs(points_camera[:, :2] / points_camera[:, 2:]) < FIELD_OF_VIEW))


def make_trial(seed):
    """A random chain, limits, start pose, method and task for ``seed``.

    A reachable target is made from a pose q* inside the limits near q0, and is visible
    from q0 (a servo needs to see its target).
    """
    rng = np.random.default_rng(seed)
    n = int(rng.choice([5, 9, 12]))
    method = METHODS[seed % 3]
    kind = KINDS[(seed // 3) % 3]
    chain = Chain(rng, n)
    lower = -rng.uniform(0.15, 1.2, n)
    upper = rng.uniform(0.15, 1.2, n)
    speed = np.where(rng.random(n) < 0.5, rng.uniform(1.0, 8.0, n), np.inf)
    limits = JointLimits.make(lower, upper, speed)
    q0 = rng.uniform(lower, upper)
    R0, o0 = chain.camera(q0)
    use_painting = n >= 9 and rng.random() < 0.3 and kind != "moving"
    for attempt in range(50):
        spread = 0.25 * 0.9 ** attempt
        if kind == "reachable":
            q_star = np.clip(q0 + rng.normal(0, spread, n), lower, upper)
            R, o = chain.camera(q_star)
        else:
            R, o = R0, o0
        if use_painting:
            centre = in_front_of(R, o, rng.uniform(-0.2, 0.2, 2), rng.uniform(1.5, 3.0))
            corners = np.array([centre + sx * 0.3 * R[:, 0] + sy * 0.2 * R[:, 1] for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
            seen = to_camera(R, o, corners)
            desired = seen[:, :2] / seen[:, 2:]
            if kind != "reachable":
                desired = np.array([[-0.25, -0.2], [0.25, -0.2], [0.25, 0.2], [-0.25, 0.2]]) + rng.uniform(-0.3, 0.3, 2)
            if _visible(to_camera(R0, o0, corners)):
                break
        else:
            if kind == "reachable":
                xy = rng.uniform(-0.3, 0.3, 2)
                X = in_front_of(R, o, xy, rng.uniform(1.0, 4.0))
            else:
                xy = rng.uniform(-0.2, 0.2, 2)
                X = in_front_of(R, o, rng.uniform(-0.6, 0.6, 2), rng.uniform(1.0, 4.0))
            if _visible(to_camera(R0, o0, X)):
                break
    if use_painting:
        task = ("painting", lambda R, o, t: polygon_to_polygon(to_camera(R, o, corners), desired))
    else:
        motion = rng.normal(0, 0.4, 3) if kind == "moving" else np.zeros(3)
        task = ("point", lambda R, o, t: point_to_point(to_camera(R, o, X + motion * t), xy))
    return chain, limits, q0, method, kind, task


def run_trial(seed, steps=STEPS):
    chain, limits, q0, method, kind, (task_name, make_task) = make_trial(seed)
    settings = ServoSettings(gain=GAIN, method=method)
    q = q0.copy()
    crossings, worst, too_fast = 0, 0.0, 0
    aborted = ""
    for k in range(1, steps + 1):
        axes, pivots, R, o = chain.forward(q)
        try:
            task = make_task(R, o, k * DT)
        except ServoError as exc:      # the target left the view (behind the eye)
            aborted = str(exc)
            break
        H = task.interaction @ camera_jacobian(axes, pivots, chain.prismatic, R, o)
        velocity = servo_step(H, task.error, q, DT, limits, settings).velocity
        too_fast += int(np.any(np.abs(velocity) > limits.max_velocity * (1 + 1e-9)))
        q = q + velocity * DT
        excess = max(np.max(q - limits.upper), np.max(limits.lower - q))
        if excess > 0.0:
            crossings += 1
            worst = max(worst, excess)
    error = np.inf
    if not aborted:
        try:
            error = float(np.linalg.norm(make_task(*chain.camera(q), steps * DT).error))
        except ServoError as exc:
            aborted = str(exc)
    converged = kind == "reachable" and not aborted and error < CONVERGED
    return Trial(seed, chain.n, method, kind, task_name, crossings, worst, too_fast, error, converged, aborted)


def summarize(trials):
    """Text lines: crossings and, per method, the share of reachable trials that converged."""
    lines = [f"trials={len(trials)} limit_crossings={sum(t.crossings for t in trials)} "
             f"worst_excess={max((t.worst_excess for t in trials), default=0):.3g} "
             f"speed_violations={sum(t.speed_violations for t in trials)} "
             f"aborted={sum(bool(t.aborted) for t in trials)}"]
    for method in METHODS:
        reachable = [t for t in trials if t.method == method and t.kind == "reachable"]
        if reachable:
            share = sum(t.converged for t in reachable) / len(reachable)
            lines.append(f"method={method} reachable={len(reachable)} converged_share={share:.4f}")
    for t in trials:
        if t.kind == "reachable" and not t.converged:
            lines.append(f"  not converged: seed={t.seed} n={t.n} method={t.method} task={t.task} "
                         f"final_error={t.final_error:.3g} {t.aborted}")
    return lines


def run_campaign(count, processes=2):
    """``count`` trials (seeds 0..count-1) over ``processes`` worker processes."""
    import multiprocessing
    if processes <= 1:
        return [run_trial(seed) for seed in range(count)]
    with multiprocessing.get_context("fork").Pool(processes) as pool:
        return pool.map(run_trial, range(count), chunksize=50)
