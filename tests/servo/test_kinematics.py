"""J(q) of the core against finite differences of a chain's forward kinematics."""

import numpy as np
import pytest

from addon.servo import ServoError, camera_jacobian
from synthetic import Chain


def numeric_camera_jacobian(chain, q, h=1e-6):
    R0, o0 = chain.camera(q)
    columns = []
    for i in range(chain.n):
        dq = np.zeros(chain.n)
        dq[i] = h
        Rp, op = chain.camera(q + dq)
        Rm, om = chain.camera(q - dq)
        v = R0.T @ (op - om) / (2 * h)
        W = (Rp @ Rm.T - Rm @ Rp.T) / (4 * h)            # skew part ~ [w] in world
        w = R0.T @ np.array([W[2, 1], W[0, 2], W[1, 0]])
        columns.append(np.concatenate([v, w]))
    return np.column_stack(columns)


@pytest.mark.parametrize("n,prismatic", [(5, 0), (9, 0), (12, 3)])
def test_jacobian_matches_finite_differences(n, prismatic):
    rng = np.random.default_rng(n)
    for _ in range(30):
        chain = Chain(rng, n, prismatic)
        q = rng.uniform(-1, 1, n)
        J = chain.jacobian(q)
        numeric = numeric_camera_jacobian(chain, q)
        assert np.max(np.abs(J - numeric)) / max(1, np.max(np.abs(numeric))) < 1e-7


def test_empty_chain_raises():
    with pytest.raises(ServoError):
        camera_jacobian(np.zeros((0, 3)), np.zeros((0, 3)), [], np.eye(3), np.zeros(3))
