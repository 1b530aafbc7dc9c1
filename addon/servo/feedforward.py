"""Feed-forward for moving targets: the feature motion the eye did not cause.

The paper's Figure 4 shows a constant lag while the ball moves, which "can be fully
compensated by introducing a term" that accounts for the target's own motion. Between
two frames the features change by s_k - s_k-1 = H dq + dt ds/dt: the part H dq is due to
the chain's own motion dq = q_k - q_k-1, the rest is the target's. ``TargetMotion``
estimates ds/dt from successive frames (optionally smoothed) for ``servo_step``.
"""

import numpy as np

from .errors import ServoError


class TargetMotion:
    """Running estimate of ds/dt (the target-caused feature velocity) from successive frames.

    ``smoothing`` in [0, 1): weight of the previous estimate (0: no smoothing).
    """

    def __init__(self, smoothing=0.0):
        if not 0.0 <= smoothing < 1.0:
            raise ServoError(f"smoothing must be in [0, 1), got {smoothing}")
        self.smoothing = smoothing
        self.reset()

    def reset(self):
        """Forget the history (after a jump in time or a change of task)."""
        self._features = None
        self._H = None
        self._q = None
        self.estimate = None

    def update(self, features, H, q, dt):
        """Record this frame (features s measured before moving, H, q) and return ds/dt or None.

        Returns None until two frames of the same task have been seen.
        """
        features = np.array(features, dtype=float)           # (copies: kept for the next frame)
        q = np.array(q, dtype=float)
        H = np.array(H, dtype=float)
        last = self._features
        if last is not None and last.shape == features.shape and self._q.shape == q.shape:
            raw = features - last
            raw -= (self._H + H).dot(q - self._q) * 0.5        # the camera's part (trapezoidal in H)
            raw *= 1.0 / dt
            if self.estimate is None or self.estimate.shape != raw.shape or self.smoothing == 0.0:
                self.estimate = raw
            else:
                self.estimate = self.smoothing * self.estimate + (1.0 - self.smoothing) * raw
        else:
            self.estimate = None
        self._features, self._H, self._q = features, H, q
        return self.estimate
