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
        features = np.asarray(features, dtype=float)
        q = np.asarray(q, dtype=float)
        H = np.asarray(H, dtype=float)
        if self._features is not None and self._features.shape == features.shape and self._q.shape == q.shape:
            camera_part = ((self._H + H) @ (q - self._q)) * 0.5
            raw = (features - self._features - camera_part) * (1.0 / dt)
            if self.estimate is None or self.estimate.shape != raw.shape or self.smoothing == 0.0:
                self.estimate = raw
            else:
                self.estimate = self.smoothing * self.estimate + (1.0 - self.smoothing) * raw
        else:
            self.estimate = None
        self._features, self._H, self._q = features.copy(), H.copy(), q.copy()
        return self.estimate
