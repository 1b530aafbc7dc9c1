"""Blender-side tests: need ``bpy`` (the PyPI wheel, or a real Blender running pytest)."""

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)      # the helpers of this folder (``import rigs``)

bpy = pytest.importorskip("bpy", reason="these tests run inside Blender or with the bpy wheel")


@pytest.fixture
def empty_scene():
    """A fresh, empty factory scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


ROOT = os.path.dirname(os.path.dirname(HERE))


def import_addon():
    """The repository imported as the package ``eye_servo`` (as Blender imports an extension)."""
    import importlib
    import tempfile
    if "eye_servo" in sys.modules:
        return sys.modules["eye_servo"]
    folder = tempfile.mkdtemp(prefix="eye_servo_pkg_")
    os.symlink(ROOT, os.path.join(folder, "eye_servo"))
    sys.path.insert(0, folder)
    return importlib.import_module("eye_servo")


@pytest.fixture(scope="session", autouse=True)
def addon():
    """The add-on, registered for the whole Blender test session."""
    module = import_addon()
    module.register()
    yield module
    module.unregister()
