"""The sample humanoid: the add-on's own ``addon/sample/humanoid.py`` (it ships with the extension for
Add > Armature > Eye Servo Humanoid), under the name the sample scenes, tests and benchmarks import."""

import os
import sys

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

from addon.sample import humanoid as _humanoid  # noqa: E402

sys.modules[__name__] = _humanoid
