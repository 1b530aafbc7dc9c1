"""What the operators share: finding the active rig, the usual operator on it."""

from ..addon.rig.chain import linked_reason


def active_armature(context):
    """The active object if it is an armature, else None."""
    obj = context.active_object
    return obj if obj is not None and obj.type == "ARMATURE" else None


def armature_poll(cls, context):
    armature = active_armature(context)
    if armature is None:
        cls.poll_message_set("Select an armature first (make it the active object)")
        return False
    reason = linked_reason(armature)
    if reason:
        cls.poll_message_set(reason[0].upper() + reason[1:])
        return False
    return True


class ArmatureOperator:
    """Mixin of an undoable operator on the active armature (``poll`` says why it is greyed out)."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)
