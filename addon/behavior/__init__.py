"""Eye Servo's behaviours above the servo core: pure Python, no ``bpy``.

* ``passive``: passive perception (section 5.2), a hierarchical state machine that stacks
  the targets entering the field of view and says which one the eye servos on.
"""

from .passive import (
    ATTEND, DWELL, GAZE, IDLE, RELEASE, Decision, PassiveParams, PassiveState, step,
)

__all__ = [
    "ATTEND", "DWELL", "Decision", "GAZE", "IDLE", "PassiveParams", "PassiveState",
    "RELEASE", "step",
]
