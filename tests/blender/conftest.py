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
