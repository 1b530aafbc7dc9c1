"""Eye Servo: animate a humanoid through its eyes (visual servoing, Courty et al. 2001).

This file only registers; the code lives in ``addon/`` (``servo``: the mathematics,
``rig``: the Blender glue), ``operators/`` and ``panels/``.
"""

import bpy

from .addon import handlers, properties
from . import operators, panels

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(
    properties.CLASSES + operators.CLASSES + panels.CLASSES)


def register():
    _register_classes()
    properties.register()
    handlers.register()
    panels.register()


def unregister():
    panels.unregister()
    handlers.unregister()
    properties.unregister()
    _unregister_classes()
