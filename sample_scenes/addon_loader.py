"""Loads this repository as the add-on package ``eye_servo`` and registers it (for scripts run
from a checkout, without installing the zip)."""

import importlib
import os
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_addon():
    """The registered ``eye_servo`` module (imported through a symlink named like the extension)."""
    module = sys.modules.get("eye_servo")
    if module is None:
        folder = tempfile.mkdtemp(prefix="eye_servo_pkg_")
        os.symlink(ROOT, os.path.join(folder, "eye_servo"))
        sys.path.insert(0, folder)
        module = importlib.import_module("eye_servo")
    import bpy
    if not hasattr(bpy.types.Object, "eye_servo"):
        module.register()
    return module
