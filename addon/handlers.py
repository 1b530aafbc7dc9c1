"""The frame-change, render and file-load handlers (registered by the add-on, removed on unregister).

The live servo runs in ``frame_change_post`` (after Blender evaluates the frame) and, for rigs whose
coming frame is predicted, in ``frame_change_pre`` (``rig/live.py``), a handler there only while such
a rig plays.

Rendering never changes the scene: from a render's start (``render_init``) to its end
(``render_complete`` or ``render_cancel``) the live servo stays off, whether the render is a job
of the window (``is_job_running``) or a script's ``render.render(animation=True)``, which is not.
"""

import bpy
from bpy.app.handlers import persistent

from .rig import live

_busy = False
_rendering = False
_pre_wanted = False       # whether the frame_change_pre handler was last put in (``_sync_pre_handler``)
_registered = False       # between ``register`` and ``unregister``


def _guarded(serve, *arguments):
    """Run ``serve(*arguments)`` unless a handler call is already running (no recursion) or a render is:
    never raises."""
    global _busy
    if _busy or _rendering:
        return
    try:
        if bpy.app.is_job_running("RENDER"):
            return
    except Exception:
        return
    _busy = True
    try:
        serve(*arguments)
    except Exception as exc:      # the live handler already catches per rig; this is the last guard
        print(f"Eye Servo: frame handler: {type(exc).__name__}: {exc}")
    finally:
        _busy = False


@persistent
def eye_servo_frame_change(scene, depsgraph=None):
    """frame_change_post: servo the live rigs; never raises, never recurses, skips render jobs."""
    _guarded(_serve_after, scene, depsgraph)
    if _pre_wanted or live.predicting():
        _sync_pre_handler()


def _serve_after(scene, depsgraph):
    live.on_frame_change(scene, depsgraph if depsgraph is not None else bpy.context.evaluated_depsgraph_get())


def _sync_pre_handler():
    """The frame_change_pre handler is there only while a live rig is served before the evaluation
    (``live.predicting``): each handler costs every frame change Blender's call into Python (about 4 us
    measured), which a bake that changes frame would otherwise pay for nothing. The handlers list is
    looked at only when that need changes."""
    global _pre_wanted
    try:
        wanted = live.predicting()
        if wanted == _pre_wanted:
            return
        _pre_wanted = wanted
        handlers = bpy.app.handlers.frame_change_pre
        while eye_servo_frame_change_pre in handlers:
            handlers.remove(eye_servo_frame_change_pre)
        if wanted:
            handlers.append(eye_servo_frame_change_pre)
    except Exception as exc:      # a handler must never raise
        print(f"Eye Servo: frame handler: {type(exc).__name__}: {exc}")


@persistent
def eye_servo_frame_change_pre(scene, depsgraph=None):
    """frame_change_pre: step the live rigs whose coming frame is predicted (``rig/prediction.py``), so
    Blender evaluates the frame once; never raises, never recurses, skips render jobs."""
    _guarded(live.on_frame_change_pre, scene)


def frame_set_unserved(scene):
    """``frame(f)``: ``scene.frame_set(f)`` without the add-on's live handler, for a bake that changes frame
    while no other rig of the scene is live (the rig it bakes is left alone anyway: ``live.baking``). Each
    handler costs a frame change Blender's call into Python (6-9 us measured, of a Rigify bake's 170 us
    frame when its targets need frame changes). The handler is put back after each change, before the
    handler that followed it, unless the add-on was unregistered (or registered again) meanwhile."""
    def frame(number):
        handlers = bpy.app.handlers.frame_change_post
        try:
            index = handlers.index(eye_servo_frame_change)
        except ValueError:
            scene.frame_set(number)
            return
        following = handlers[index + 1] if index + 1 < len(handlers) else None
        del handlers[index]
        try:
            scene.frame_set(number)
        finally:
            if _registered and eye_servo_frame_change not in handlers:
                handlers.insert(handlers.index(following) if following in handlers else min(index, len(handlers)),
                                eye_servo_frame_change)
    return frame


@persistent
def eye_servo_render_started(*_args):
    """render_init (and render_pre): a render runs; the live servo stays off until it ends."""
    global _rendering
    _rendering = True


@persistent
def eye_servo_render_ended(*_args):
    """render_complete, render_cancel: the render is over; the live servo may run again."""
    global _rendering
    _rendering = False


@persistent
def eye_servo_load_post(*_args):
    """load_post: forget the live rigs of the previous file."""
    global _rendering
    _rendering = False
    live.reset()


def _handlers():
    """The handlers registered with the add-on (the frame_change_pre one comes and goes: ``_sync_pre_handler``)."""
    h = bpy.app.handlers
    return ((h.frame_change_post, eye_servo_frame_change), (h.load_post, eye_servo_load_post),
            (h.render_init, eye_servo_render_started), (h.render_pre, eye_servo_render_started),
            (h.render_complete, eye_servo_render_ended), (h.render_cancel, eye_servo_render_ended))


def register():
    global _registered
    for handlers, function in _handlers():
        if function not in handlers:
            handlers.append(function)
    _registered = True


def unregister():
    global _rendering, _pre_wanted, _registered
    _registered = False
    for handlers, function in (*_handlers(), (bpy.app.handlers.frame_change_pre, eye_servo_frame_change_pre)):
        while function in handlers:
            handlers.remove(function)
    _rendering = _pre_wanted = False
    live.reset()
