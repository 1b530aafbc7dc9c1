"""The rig layer's user-facing error: what is wrong with the rig or the scene, in plain words."""


class RigError(ValueError):
    """Raised when an armature, its eye camera or a target cannot be servoed; the message says why."""
