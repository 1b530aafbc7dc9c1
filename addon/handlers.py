"""The frame-change and file-load handlers (registered by the add-on, removed on unregister)."""

import bpy
from bpy.app.handlers import persistent

from .rig import live

_busy = False


@persistent
def eye_servo_frame_change(scene, depsgraph=None):
    """frame_change_post: servo the live rigs; never raises, never recurses, skips render jobs."""
    global _busy
    if _busy:
        return
    try:
        if bpy.app.is_job_running("RENDER"):
            return
    except Exception:
        return
    _busy = True
    try:
        live.on_frame_change(scene, depsgraph if depsgraph is not None else bpy.context.evaluated_depsgraph_get())
    except Exception as exc:      # on_frame_change already catches per rig; this is the last guard
        print(f"Eye Servo: frame handler: {type(exc).__name__}: {exc}")
    finally:
        _busy = False


@persistent
def eye_servo_load_post(*_args):
    """load_post: forget the live rigs of the previous file."""
    live.reset()


def register():
    if eye_servo_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(eye_servo_frame_change)
    if eye_servo_load_post not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(eye_servo_load_post)


def unregister():
    for handlers, function in ((bpy.app.handlers.frame_change_post, eye_servo_frame_change),
                               (bpy.app.handlers.load_post, eye_servo_load_post)):
        while function in handlers:
            handlers.remove(function)
    live.reset()
