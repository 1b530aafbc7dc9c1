"""Bake and Clear: key the servo's motion over a frame range, or remove those keys.

In the UI the bake runs as a modal operator (progress in the status bar, Esc cancels);
in background mode it runs at once and prints its progress every PROGRESS_INTERVAL seconds.
"""

import time

import bpy

from ..addon.handlers import frame_set_unserved
from ..addon.rig.bake import Bake, clear_baked_keys
from ..addon.rig.errors import RigError
from ..addon.rig.live import baking, live_armatures
from ..addon.rig.session import gain_note
from ..addon.servo import convergence
from .common import active_armature, armature_poll

#: Seconds between two progress lines of a bake in background mode (a shorter bake prints none).
PROGRESS_INTERVAL = 0.5


def _range(operator, context):
    """(start, end): the frames given to the operator, else the scene's range (its preview range when
    that is on, as Blender's own tools do). Negative frames are frames like any other."""
    scene = context.scene
    if scene.use_preview_range:
        start, end = scene.frame_preview_start, scene.frame_preview_end
    else:
        start, end = scene.frame_start, scene.frame_end
    properties = operator.properties
    if properties.is_property_set("frame_start"):
        start = operator.frame_start
    if properties.is_property_set("frame_end"):
        end = operator.frame_end
    operator.frame_start, operator.frame_end = start, end        # what the redo panel shows
    return start, end


def _frame_property(end, what):
    """The Start or End property of Bake and Clear: not remembered between calls (SKIP_SAVE), so a
    call without it always takes the scene's (or preview) range."""
    word = "end" if end else "start"
    return bpy.props.IntProperty(name=word.title(), default=250 if end else 1, options={"SKIP_SAVE"},
                                 description=f"{'Last' if end else 'First'} frame to {what} "
                                             f"(not given: the scene's {word}, or the preview range's when it is on)")


class EYE_SERVO_OT_bake(bpy.types.Operator):
    """Servo the active armature over the frame range and key its chain every frame"""

    bl_idname = "eye_servo.bake"
    bl_label = "Bake Gaze"
    bl_options = {"REGISTER", "UNDO"}

    frame_start: _frame_property(False, "bake")
    frame_end: _frame_property(True, "bake")

    _bake = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def _start(self, context):
        start, end = _range(self, context)
        armature = active_armature(context)
        scene = context.scene
        # (decided once: a rig made live while a modal bake runs is served from the bake's end)
        others_live = any(o != armature and o.as_pointer() not in baking for o in live_armatures(scene))
        try:
            self._bake = Bake(scene, armature, start, end, context.evaluated_depsgraph_get,
                              layer=armature.eye_servo.use_layer,
                              frame_set=None if others_live else frame_set_unserved(scene))
        except RigError as exc:
            armature.eye_servo.status = str(exc)
            self.report({"ERROR"}, str(exc))
            return False
        return True

    def _fail(self, context, exc):
        self._bake.cancel()
        message = str(exc) if isinstance(exc, RigError) else f"internal error: {type(exc).__name__}: {exc}"
        active_armature(context).eye_servo.status = message
        self.report({"ERROR"}, message)
        return {"CANCELLED"}

    def _finish(self, context):
        bake = self._bake
        settings = active_armature(context).eye_servo
        kind, verdict = bake.verdict()
        if kind == convergence.NOT_REDUCED:           # refused: nothing changes
            bake.cancel()
            settings.status = "Nothing baked: " + verdict
            self.report({"ERROR"}, settings.status)
            return {"CANCELLED"}
        try:
            bake.finish()
        except Exception as exc:
            return self._fail(context, exc)
        notes = [n for n in (gain_note(bake.session.law.gain, bake.dt), verdict) if n]
        settings.status = "; ".join(notes)
        for note in notes:
            self.report({"WARNING"}, note[0].upper() + note[1:])
        how = "own kinematics" if bake.use_model else "depsgraph: " + bake.blocker
        if bake.trajectory is not None:
            how += ", targets from their F-Curves"
        where = ", as the 'Eye Servo Gaze' layer" if bake.layer else ""
        self.report({"INFO"}, f"Baked {len(bake.frames)} frames ({how}{where})")
        return {"FINISHED"}

    def execute(self, context):
        if not self._start(context):
            return {"CANCELLED"}
        bake = self._bake
        shown = time.perf_counter()
        try:
            while not bake.done:
                bake.advance()
                if bpy.app.background and time.perf_counter() - shown >= PROGRESS_INTERVAL:
                    shown = time.perf_counter()
                    print(f"Eye Servo: baking {bake.position}/{len(bake.frames)} frames")
        except Exception as exc:                 # RigError, or anything unforeseen: nothing is left half done
            return self._fail(context, exc)
        return self._finish(context)

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        if not self._start(context):
            return {"CANCELLED"}
        window_manager = context.window_manager
        window_manager.progress_begin(0, 100)
        self._timer = window_manager.event_timer_add(0.001, window=context.window)
        window_manager.modal_handler_add(self)
        context.workspace.status_text_set("Eye Servo: baking the gaze... Esc to cancel")
        return {"RUNNING_MODAL"}

    def _cleanup(self, context):
        window_manager = context.window_manager
        window_manager.progress_end()
        if self._timer is not None:
            window_manager.event_timer_remove(self._timer)
            self._timer = None
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._cleanup(context)
            self._bake.cancel()
            self.report({"WARNING"}, "Bake cancelled: no key was changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        try:
            started = time.perf_counter()
            while not self._bake.done and time.perf_counter() - started < 0.03:   # keep the UI responsive
                self._bake.advance()
        except Exception as exc:
            self._cleanup(context)
            return self._fail(context, exc)
        context.window_manager.progress_update(int(100 * self._bake.progress))
        if self._bake.done:
            self._cleanup(context)
            return self._finish(context)
        return {"RUNNING_MODAL"}


class EYE_SERVO_OT_clear(bpy.types.Operator):
    """Remove the keys that Bake Gaze wrote on the active armature's chain in the frame range"""

    bl_idname = "eye_servo.clear"
    bl_label = "Clear Gaze Keys"
    bl_options = {"REGISTER", "UNDO"}

    frame_start: _frame_property(False, "clear")
    frame_end: _frame_property(True, "clear")

    @classmethod
    def poll(cls, context):
        return armature_poll(cls, context)

    def execute(self, context):
        start, end = _range(self, context)
        try:
            removed = clear_baked_keys(active_armature(context), start, end)
        except RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Removed {removed} generated keys in frames {start}-{end}")
        return {"FINISHED"}


CLASSES = (EYE_SERVO_OT_bake, EYE_SERVO_OT_clear)
