"""The sidebar panels (View3D > Sidebar > Eye Servo)."""

from . import rig

CLASSES = rig.CLASSES
