"""The add-on's operators, one family a module."""

from . import bake, behavior, pick, rig, sample, targets

CLASSES = rig.CLASSES + targets.CLASSES + pick.CLASSES + bake.CLASSES + behavior.CLASSES + sample.CLASSES
