"""Targets panel: the list of what the eye must see (add, remove, reorder, enable), and the
active target's kind, object, desired position and size, with the pick buttons."""

import bpy

from .base import EyeServoPanel


class EYE_SERVO_UL_targets(bpy.types.UIList):
    """One row a target: enabled, kind, object."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        row.prop(item, "enabled", text="")
        row.label(text=item.object.name if item.object is not None else "(no object)",
                  icon="OBJECT_DATA" if item.object is not None else "ERROR")
        row.label(text=item.kind.title())


class EYE_SERVO_PT_targets(EyeServoPanel, bpy.types.Panel):
    bl_label = "Targets"
    bl_idname = "EYE_SERVO_PT_targets"
    bl_order = 1

    def draw_rig(self, context, armature, settings):
        layout = self.layout
        row = layout.row()
        row.template_list("EYE_SERVO_UL_targets", "", settings, "targets", settings, "active_target", rows=3)
        col = row.column(align=True)
        col.operator_menu_enum("eye_servo.target_add", "kind", icon="ADD", text="")
        col.operator("eye_servo.target_remove", icon="REMOVE", text="")
        col.separator()
        col.operator("eye_servo.target_move", icon="TRIA_UP", text="").direction = "UP"
        col.operator("eye_servo.target_move", icon="TRIA_DOWN", text="").direction = "DOWN"
        if not 0 <= settings.active_target < len(settings.targets):
            layout.label(text="Select objects, then + to add targets", icon="INFO")
            return
        target = settings.targets[settings.active_target]
        col = layout.column()
        col.prop(target, "kind")
        row = col.row(align=True)
        row.prop(target, "object")
        row.operator("eye_servo.pick_object", icon="EYEDROPPER", text="")
        if target.kind == "LINE":
            col.prop(target, "second_object")
        on_line = target.kind in ("POINT", "SPHERE_CENTRE") and target.relation == "ON_LINE"
        if target.kind in ("POINT", "SPHERE_CENTRE"):
            col.prop(target, "relation")
        if target.kind == "POLYGON":
            grid = col.grid_flow(columns=2, align=True)
            grid.prop(target, "desired_corners", text="")
        elif target.kind == "LINE" or on_line:
            grid = col.grid_flow(columns=2, align=True)
            grid.prop(target, "desired_line", text="")
        elif target.kind == "CYLINDER":
            col.label(text="Desired Outlines (two points each):")
            grid = col.grid_flow(columns=2, align=True)
            grid.prop(target, "desired_lines", text="")
        else:
            col.prop(target, "desired")
        if target.kind == "CIRCLE":
            col.prop(target, "desired_ellipse")
        if target.kind == "SPHERE":
            col.prop(target, "desired_radius")
        if target.kind in ("SPHERE", "SPHERE_CENTRE", "CYLINDER"):
            col.prop(target, "radius")
        col.prop(target, "weight")
        col.operator("eye_servo.pick_desired", icon="RESTRICT_SELECT_OFF", text="Pick in Eye View")


CLASSES = (EYE_SERVO_UL_targets, EYE_SERVO_PT_targets)
