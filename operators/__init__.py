"""The add-on's operators, one family a module."""

from . import bake, rig, targets

CLASSES = rig.CLASSES + targets.CLASSES + bake.CLASSES
