"""What the Eye Servo panels share: the sidebar tab, and the rig they show."""


class EyeServoPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Eye Servo"

    @staticmethod
    def armature(context):
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE" or getattr(obj, "eye_servo", None) is None:
            return None
        return obj

    def draw(self, context):
        """Draws the panel; a problem in the data is shown, never raised."""
        armature = self.armature(context)
        if armature is None:
            self.layout.label(text="Select an armature", icon="INFO")
            return
        try:
            self.draw_rig(context, armature, armature.eye_servo)
        except Exception as exc:      # a panel must never raise, whatever the data
            self.layout.label(text=f"Cannot show this: {exc}", icon="ERROR")


def wrap(text, width):
    """``text`` cut into lines of at most about ``width`` characters (a panel label does not wrap)."""
    words, lines, line = text.split(), [], ""
    for word in words:
        if len(line) + len(word) + 1 > width and line:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return lines + [line] if line else lines
