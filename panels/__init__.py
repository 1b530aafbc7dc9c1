"""The sidebar panels (View3D > Sidebar > Eye Servo) and the eye-view overlay."""

from . import behavior, control, overlay, rig, targets

CLASSES = rig.CLASSES + targets.CLASSES + control.CLASSES + behavior.CLASSES


def register():
    overlay.register()


def unregister():
    overlay.unregister()
