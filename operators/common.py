"""What the operators share: finding the active rig, the usual operator on it."""


def active_armature(context):
    """The active object if it is an armature, else None."""
    obj = context.active_object
    return obj if obj is not None and obj.type == "ARMATURE" else None


def armature_poll(cls, context):
    if active_armature(context) is None:
        cls.poll_message_set("Select an armature first (make it the active object)")
        return False
    return True


class ArmatureOperator:
    """Mixin of an undoable operator on the active armature (``poll`` says why it is greyed out)."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)
