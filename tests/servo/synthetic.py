"""Test helpers, numpy only: camera motions, random visible primitives, random chains.

Nothing here is used by the add-on; it is the independent side the core is checked against.
"""

import numpy as np


def rotation(rotvec):
    """Rodrigues' formula: rotation matrix of a rotation vector."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec)
    if angle < 1e-300:
        return np.eye(3)
    k = rotvec / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def moved_camera(twist, h):
    """Camera displaced by h * twist (its own frame): maps old-frame points/dirs to the new frame."""
    twist = np.asarray(twist, dtype=float)
    R = rotation(h * twist[3:])
    t = h * twist[:3]
    return (lambda X: R.T @ (np.asarray(X) - t)), (lambda u: R.T @ np.asarray(u))


def numeric_interaction(value_of, h=1e-6, angle_rows=()):
    """Central finite differences of ``value_of(map_point, map_dir)`` under camera twists.

    Returns the k x 6 matrix d s / d v. Rows listed in ``angle_rows`` are differenced
    modulo 2 pi.
    """
    columns = []
    for j in range(6):
        twist = np.zeros(6)
        twist[j] = 1.0
        plus = np.asarray(value_of(*moved_camera(twist, h)))
        minus = np.asarray(value_of(*moved_camera(twist, -h)))
        diff = plus - minus
        for r in angle_rows:
            diff[r] = np.pi - np.mod(np.pi - diff[r], 2 * np.pi)
        columns.append(diff / (2 * h))
    return np.column_stack(columns)


def relative_error(analytic, numeric):
    """max |A - N| / max(|N|, 1): the figure the tests bound by 1e-6."""
    return np.max(np.abs(analytic - numeric)) / max(1.0, np.max(np.abs(numeric)))


def random_visible_point(rng, depth=(0.5, 5.0), spread=0.6):
    """A point in front of the camera, inside a field of view of about +-spread."""
    z = rng.uniform(*depth)
    return np.array([rng.uniform(-spread, spread) * z, rng.uniform(-spread, spread) * z, z])


def random_unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_rotation(rng, scale=np.pi):
    return rotation(random_unit(rng) * rng.uniform(0, scale))


class Chain:
    """A random serial chain of revolute (and optionally prismatic root) joints ending in a camera.

    Joint i turns (or slides) about the z axis of frame F_i = F_i-1 * offset_i * motion(q_i);
    the camera sits at a fixed transform after the last joint. The base is the world frame.
    """

    def __init__(self, rng, n, prismatic=0, link_length=(0.05, 0.3)):
        self.n = n
        self.prismatic = np.zeros(n, dtype=bool)
        self.prismatic[:prismatic] = True
        self.offsets = []
        for _ in range(n):
            self.offsets.append((random_rotation(rng), random_unit(rng) * rng.uniform(*link_length)))
        self.camera_offset = (random_rotation(rng), random_unit(rng) * 0.1)

    def forward(self, q):
        """(axes (n,3), pivots (n,3), camera rotation (3,3), camera origin (3,)) in world space."""
        if not hasattr(self, "_stacked"):
            self._stacked = (np.array([Ro for Ro, _ in self.offsets]), np.array([po for _, po in self.offsets]))
        rotations, translations = self._stacked
        c, s = np.cos(q), np.sin(q)
        turns = np.zeros((self.n, 3, 3))
        turns[:, 0, 0], turns[:, 0, 1], turns[:, 1, 0], turns[:, 1, 1], turns[:, 2, 2] = c, -s, s, c, 1.0
        turns[self.prismatic] = np.eye(3)
        links = rotations @ turns                  # offset rotation, then the joint's own turn
        local_axes = rotations[:, :, 2]            # the turn leaves the joint's z axis in place
        R, p = np.eye(3), np.zeros(3)
        axes, pivots = np.empty((self.n, 3)), np.empty((self.n, 3))
        for i in range(self.n):
            p = p + R @ translations[i]
            axes[i] = axis = R @ local_axes[i]
            pivots[i] = p
            if self.prismatic[i]:
                p = p + axis * q[i]
            R = R @ links[i]
        Ro, po = self.camera_offset
        return axes, pivots, R @ Ro, p + R @ po

    def camera(self, q):
        _, _, R, o = self.forward(q)
        return R, o

    def jacobian(self, q):
        from addon.servo import camera_jacobian
        axes, pivots, R, o = self.forward(q)
        return camera_jacobian(axes, pivots, self.prismatic, R, o)


def to_camera(R, o, X):
    """World points (..., 3) in the camera frame (R columns: camera axes in world)."""
    return (np.asarray(X) - o) @ R


def in_front_of(R, o, xy, depth):
    """The world point seen at normalized (x, y) and depth from the camera (R, o)."""
    return o + R @ (np.array([xy[0], xy[1], 1.0]) * depth)


def run_servo(chain, q0, make_task, steps, dt, settings, limits=None, weights=None,
              feedforward=False, start_time=0.0):
    """Servo ``chain`` from q0 for ``steps`` frames; returns (q history, error-norm history, results).

    ``make_task(R, o, t)`` gives the task for the camera (R, o) at time t. Frame k reads
    the target at t_k, steps, and the error is measured after the step, at that same t_k
    (what a viewer sees at frame k). errors[0] is the error before the first step.
    """
    from addon.servo import TargetMotion, servo_step
    q = np.array(q0, dtype=float)
    motion = TargetMotion() if feedforward else None
    R, o = chain.camera(q)
    qs, norms, results = [q.copy()], [np.linalg.norm(make_task(R, o, start_time).error)], []
    for k in range(1, steps + 1):
        t = start_time + k * dt
        R, o = chain.camera(q)
        task = make_task(R, o, t)
        H = task.interaction @ chain.jacobian(q)
        velocity = motion.update(task.error, H, q, dt) if motion else None
        result = servo_step(H, task.error, q, dt, limits, settings, weights, velocity)
        q = q + result.velocity * dt
        R, o = chain.camera(q)
        qs.append(q.copy())
        norms.append(np.linalg.norm(make_task(R, o, t).error))
        results.append(result)
    return np.array(qs), np.array(norms), results
