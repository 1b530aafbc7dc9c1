"""The sidebar panels (View3D > Sidebar > Eye Servo), the menu entries and the eye-view overlay."""

from . import behavior, control, menus, overlay, rig, targets

CLASSES = rig.CLASSES + targets.CLASSES + control.CLASSES + behavior.CLASSES + menus.CLASSES


def register():
    overlay.register()
    menus.register()


def unregister():
    menus.unregister()
    overlay.unregister()
