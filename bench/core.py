"""Benchmark of one step of the servo core (not a test): prints one line per case.

    core n=12 m=8 method=REDUNDANCY us_per_step=37.2 bare_pinv_us=28.8 ratio=1.29

(bare_pinv_us: the bare step -lambda pinv(H) e of the same size, H = L J included, timed beside it:
absolute times differ from machine to machine, the ratio less.) A ``# floor`` line per size times the
numpy calls a step that brakes one axis cannot do without, with none of the law's logic between them.

A step is what the frame-change handler runs once a frame after the rig layer has read
the scene: H = L J from the features' interaction matrices and the chain Jacobian, then
``servo_step`` (rank, combination matrix, main task, joint-limit avoidance, final bound
check). Joints start inside their critical zones a third of the time, so the avoidance
code is exercised. Run: .venv/bin/python bench/core.py
"""

import os
import sys
import timeit

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from addon.servo import JointLimits, ServoSettings, servo_step  # noqa: E402

CASES = [(5, 2), (9, 8), (12, 8), (30, 16), (60, 64)]
METHODS = ("NONE", "GRADIENT", "REDUNDANCY")
DT = 1 / 30


def make_case(n, m, rng):
    L = rng.normal(size=(m, 6))
    J = rng.normal(size=(6, n))
    error = rng.normal(size=m) * 0.05
    limits = JointLimits.make(-np.ones(n), np.ones(n), np.full(n, 20.0))
    q = rng.uniform(-0.95, 0.95, n)
    return L, J, error, q, limits


def time_case(n, m, method, repeats=2000):
    rng = np.random.default_rng(n * 100 + m)
    cases = [make_case(n, m, rng) for _ in range(16)]
    settings = ServoSettings(gain=3.0, method=method)
    index = [0]

    def step():
        L, J, error, q, limits = cases[index[0] & 15]
        index[0] += 1
        servo_step(L @ J, error, q, DT, limits, settings)

    step()
    best = min(timeit.repeat(step, number=repeats, repeat=5)) / repeats
    return best * 1e6


def time_bare(n, m, repeats=2000):
    """The bare step -lambda pinv(H) e of the same size (H = L J included): no rank, no limits."""
    rng = np.random.default_rng(n * 100 + m)
    cases = [make_case(n, m, rng) for _ in range(16)]
    index = [0]

    def step():
        L, J, error, q, limits = cases[index[0] & 15]
        index[0] += 1
        -3.0 * (np.linalg.pinv(L @ J) @ error)

    step()
    return min(timeit.repeat(step, number=repeats, repeat=5)) / repeats * 1e6


def time_floor(n, m, repeats=2000):
    """The numpy calls a REDUNDANCY step that brakes one axis cannot do without, one after the other with
    no Python logic between them (no checks, no rank or weak-direction tests, no limits' tests, no result):
    H = L J, the Gram matrix, its eigendecomposition, the main task's three products, the row basis, the
    braked axis' kernel column and the correction, the step's bound test. What the law's logic may cost
    is what is left of the goal beside it."""
    from addon.servo.split import _eigh
    rng = np.random.default_rng(n * 100 + m)
    cases = [make_case(n, m, rng) for _ in range(16)]
    index = [0]
    rank = min(6, m, n)

    def step():
        L, J, error, q, limits = cases[index[0] & 15]
        index[0] += 1
        H = L.dot(J)
        left = m < n
        squares, vectors = _eigh(H.dot(H.T) if left else H.T.dot(H))
        squares, vectors = squares[-rank:], vectors[:, -rank:]
        rate = error * -3.0
        coefficients = rate.dot(vectors) if left else H.T.dot(rate).dot(vectors)
        solved = vectors.dot(coefficients / squares)
        primary = H.T.dot(solved) if left else solved
        rows = H.T.dot(vectors) / np.sqrt(squares) if left else vectors
        column = rows.dot(rows[0])
        column *= -1.0
        column[0] += 1.0
        velocity = primary + column * (-0.5 * primary[0] / column[0])
        after = q + velocity * DT
        bool(((after >= limits.lower) & (after <= limits.upper) & (np.abs(velocity) <= limits.max_velocity)).all())

    step()
    return min(timeit.repeat(step, number=repeats, repeat=5)) / repeats * 1e6


def main():
    for n, m in CASES:
        bare = time_bare(n, m)
        for method in METHODS:
            ours = time_case(n, m, method)
            print(f"core n={n} m={m} method={method} us_per_step={ours:.1f} bare_pinv_us={bare:.1f} "
                  f"ratio={ours / bare:.2f}", flush=True)
        floor = time_floor(n, m)
        goal = "; the goal here: 0.6" if (n, m) == (12, 8) else ""
        print(f"# floor n={n} m={m}: the numpy calls of a step braking one axis, without the law's logic: "
              f"{floor:.1f} us ({floor / bare:.2f} of the bare step{goal})", flush=True)


if __name__ == "__main__":
    main()
