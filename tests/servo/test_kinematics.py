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


def test_a_mirrored_camera_frame_sees_the_motion_its_jacobian_predicts():
    # a camera frame with det -1 (a mirrored eye): w is an axial vector, so H = L J must still give
    # the image motion of a fixed point, x = X / Z with X = R^T (P - o)
    from addon.servo import point_to_point
    rng = np.random.default_rng(7)
    mirror = np.diag([-1.0, 1.0, 1.0])
    for _ in range(30):
        chain = Chain(rng, 9, 0)
        q = rng.uniform(-1, 1, 9)
        axes, pivots, R, o = chain.forward(q)
        R = R @ mirror
        P = o + R @ np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(1.0, 3.0)])

        def image(q):
            _, _, R_q, o_q = chain.forward(q)
            X = (R_q @ mirror).T @ (P - o_q)
            return X[:2] / X[2]

        H = point_to_point(R.T @ (P - o), np.zeros(2)).interaction @ camera_jacobian(axes, pivots, chain.prismatic, R, o)
        h = 1e-6
        numeric = np.column_stack([(image(q + h * e) - image(q - h * e)) / (2 * h) for e in np.eye(9)])
        assert np.max(np.abs(H - numeric)) / max(1, np.max(np.abs(numeric))) < 1e-6
