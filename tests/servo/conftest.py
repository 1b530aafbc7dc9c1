"""Makes the numpy-only helpers of this folder importable (``import synthetic``)."""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
