"""Benchmark of a crowd served live (not a test): 100 small rigs looking at one ball, per played frame.

    crowd rigs=100 frames=119 ours_ms_per_frame=... native_ms_per_frame=... ratio=...

* ours: ``RIGS`` copies of the sample humanoid (``sample_scenes/humanoid.py``, chain abdomen -> eye,
  9 DoF over 6 bones), in a grid 1.5 m apart, each with its own eye camera (``eye_servo.setup``), a
  POINT target on the one ball (keyed as the sample's) and ``live`` on (record off); the mean time of
  ``scene.frame_set(f)`` for f = 2..120 in sequence after frame 1, so that every frame change runs the
  add-on's handlers over every live rig: Blender's own evaluation included.
* native: the same crowd where each rig's chain has Damped Track constraints toward the ball instead
  (``bench/bake.py``'s ``NATIVE_TRACK``), no servo.
* ``# ours:`` also the live servo's own time a frame in its two handlers (``rig/live.py``'s
  ``on_frame_change_pre``, where the rigs whose targets are predicted are stepped and written, and
  ``on_frame_change``, where they are checked), Blender's evaluation and the frame change being the rest
  (with Blender's calls into Python and ``addon/handlers.py``'s guards, a few microseconds a frame).
* ``# floor``: the same crowd where a handler only writes each rig's pose (one ``foreach_set`` and
  the transform tag a rig, as the servo's write, no servo), in ``frame_change_post`` and in
  ``frame_change_pre`` (where the servo writes them): what the pose writes and their evaluation alone cost.

Fresh scene per side, best of ``RUNS`` (five, as the issue measured), the sides taking turns; the
floors best of ``FLOOR_RUNS``. Goal (the issue): ratio <= 8. ``# each frame at its fastest`` also gives
each side's frames at their fastest over its runs, averaged (every crowd plays the same frames): the
machine's spells, which last longer than a play, move it less than the best whole play.

    .venv/bin/python bench/crowd.py [--rigs=N]
"""

import contextlib
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402

RIGS = 100
FRAMES = (1, 120)
RUNS = 5
FLOOR_RUNS = 2
SPACING = 1.5


if HERE not in sys.path:
    sys.path.insert(0, HERE)
import bake as bench  # noqa: E402  (bench/bake.py: its scenes, Damped Track set-up and output helpers)


def build_crowd(side, rigs):
    """A fresh scene: ``rigs`` sample humanoids in a grid facing -Y, one ball ahead of them, moving;
    ``side``: "servo" (each live on the ball), "native" (Damped Track) or "bare" (neither)."""
    servo = side == "servo"
    from mathutils import Vector
    from sample_scenes.addon_loader import load_addon
    from sample_scenes.humanoid import BALL_END, BALL_START, add_ball, add_eye_camera, animate_ball, build_humanoid
    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_addon()
    scene = bpy.context.scene
    scene.render.fps = 30
    side = max(1, int(round(rigs ** 0.5)))
    armatures = []
    for index in range(rigs):
        row, column = divmod(index, side)
        armature = build_humanoid(scene, name=f"Humanoid.{index:03d}", chain="9DOF",
                                  location=(SPACING * (column - side / 2), SPACING * row, 0.0))
        armatures.append(armature)
    centre = Vector((0.0, -3.0, 0.0))
    ball = add_ball(scene, "Ball", centre + Vector(BALL_START), 0.1)
    animate_ball(ball, [(1, centre + Vector(BALL_START)), (40, centre + Vector(BALL_START)),
                        (FRAMES[1], centre + Vector(BALL_END))])
    scene.frame_start, scene.frame_end = FRAMES
    view_layer = bpy.context.view_layer
    for armature in armatures:
        camera = add_eye_camera(armature, name=f"Eye.{armature.name}")
        if side == "native":
            bench.add_damped_tracks(armature, ball, bench.SAMPLE)
        if not servo:
            continue
        for obj in scene.objects:
            obj.select_set(False)
        view_layer.objects.active = armature
        armature.eye_servo.camera = camera
        if bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="abdomen") != {"FINISHED"}:
            raise SystemExit(f"eye_servo.setup failed on {armature.name}")
        if bench.STYLE:
            armature.eye_servo.gaze_style = bench.STYLE
        ball.select_set(True)
        if bpy.ops.eye_servo.target_add(kind="POINT") != {"FINISHED"}:
            raise SystemExit(f"eye_servo.target_add failed on {armature.name}")
        ball.select_set(False)
        armature.eye_servo.feedforward = True
        armature.eye_servo.record = False
    scene.frame_set(FRAMES[0])
    if servo:
        for armature in armatures:
            armature.eye_servo.live = True
        scene.frame_set(FRAMES[0])                 # every rig reads its starting pose
    return scene, armatures


def play(scene, frame_times=None):
    """The mean seconds of ``scene.frame_set(f)`` for f = 2..120 in sequence; ``frame_times``: a list each
    frame's own seconds are appended to."""
    frames = range(FRAMES[0] + 1, FRAMES[1] + 1)
    times = [] if frame_times is None else frame_times
    clock = time.perf_counter
    for frame in frames:
        before = clock()
        scene.frame_set(frame)
        times.append(clock() - before)
    return sum(times[-len(frames):]) / len(frames)


def time_side(servo, rigs, frame_times=None):
    """(seconds a frame, the rigs' Status messages, their image errors, the handlers' own seconds a frame
    as (frame_change_pre, frame_change_post)) of one play on a fresh crowd (``frame_times``: as ``play``)."""
    with bench.captured_stdout():
        scene, armatures = build_crowd("servo" if servo else "native", rigs)
        with _handler_clock() as handlers:
            per_frame = play(scene, frame_times)
    frames = FRAMES[1] - FRAMES[0]
    status = [a.eye_servo.status for a in armatures if servo and a.eye_servo.status]
    errors = [a.eye_servo.error_norm for a in armatures] if servo else []
    return per_frame, status, errors, tuple(handlers[name] / frames for name in ("pre", "post"))


@contextlib.contextmanager
def _handler_clock():
    """The live servo's two frame-change handlers (``rig/live.py``, as ``addon/handlers.py`` calls them) timed
    while it lasts: their seconds summed into the dict it gives."""
    import importlib
    live = importlib.import_module("eye_servo.addon.rig.live")
    spent = {"pre": 0.0, "post": 0.0}
    originals = live.on_frame_change_pre, live.on_frame_change

    def clocked(name, handler):
        def timed(*args):
            started = time.perf_counter()
            try:
                return handler(*args)
            finally:
                spent[name] += time.perf_counter() - started
        return timed
    live.on_frame_change_pre, live.on_frame_change = clocked("pre", originals[0]), clocked("post", originals[1])
    try:
        yield spent
    finally:
        live.on_frame_change_pre, live.on_frame_change = originals


def time_floor(rigs, when="post"):
    """A handler that only writes every rig's pose (as the servo's handler writes it), no servo, in
    ``frame_change_post`` or (``when`` "pre") ``frame_change_pre``."""
    import numpy as np
    with bench.captured_stdout():
        scene, armatures = build_crowd("bare", rigs)
        values = {a.name: np.zeros(4 * len(a.pose.bones), dtype=np.float32) for a in armatures}   # (single: as the servo's)

        def write(scene_, depsgraph=None):
            for armature in armatures:
                quaternions = values[armature.name]
                quaternions[0::4] = 1.0
                quaternions[1::4] = 1e-3 * (scene_.frame_current % 7)
                armature.pose.bones.foreach_set("rotation_quaternion", quaternions)
                armature.update_tag(refresh={"OBJECT"})         # as ``ChainState.write``: the pose re-evaluates
        handlers = bpy.app.handlers.frame_change_pre if when == "pre" else bpy.app.handlers.frame_change_post
        handlers.append(write)
        try:
            per_frame = play(scene)
        finally:
            handlers.remove(write)
    return per_frame


def main():
    rigs = RIGS
    for argument in sys.argv[1:]:
        if argument.startswith("--rigs="):
            rigs = int(argument.split("=", 1)[1])
    ours = native = float("inf")
    status, errors, handlers = [], [], (0.0, 0.0)
    ours_frames, native_frames = [], []              # each run's frame times, frame by frame
    for _ in range(RUNS):
        ours_frames.append([])
        seconds, found, reached, spent = time_side(True, rigs, ours_frames[-1])
        if seconds < ours:
            ours, status, errors, handlers = seconds, found, reached, spent
        native_frames.append([])
        native = min(native, time_side(False, rigs, native_frames[-1])[0])
    floors = {"post": float("inf"), "pre": float("inf")}
    for _ in range(FLOOR_RUNS):                          # (the two floors taking turns too)
        for when in floors:
            floors[when] = min(floors[when], time_floor(rigs, when))
    frames = FRAMES[1] - FRAMES[0]
    print(f"crowd rigs={rigs} frames={frames} ours_ms_per_frame={1000 * ours:.2f} "
          f"native_ms_per_frame={1000 * native:.2f} ratio={ours / native:.2f}")
    print(f"# blender {bpy.app.version_string}, python {sys.version.split()[0]}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; best of {RUNS} fresh crowds a side")
    fastest_ours, fastest_native = (sum(map(min, zip(*runs))) / len(runs[0]) for runs in (ours_frames, native_frames))
    print(f"# each frame at its fastest over the {RUNS} crowds a side, averaged: ours {1000 * fastest_ours:.2f} ms, "
          f"native {1000 * fastest_native:.2f} ms, ratio {fastest_ours / fastest_native:.2f} (less moved by the "
          "machine's spells than the totals)")
    print(f"# ours: {1000 * ours / rigs:.3f} ms a rig a frame; rigs reporting an error: {len(status)}"
          + (f" ({status[0]})" if status else ""))
    print(f"# ours: the handlers' own time {1000 * sum(handlers):.2f} ms a frame (frame_change_pre "
          f"{1000 * handlers[0]:.2f}, frame_change_post {1000 * handlers[1]:.2f}); Blender's evaluation and the "
          f"frame change the rest, {1000 * (ours - sum(handlers)):.2f} ms")
    if errors:
        print(f"# ours: image error at the last frame: median {sorted(errors)[len(errors) // 2]:.2e}, "
              f"largest {max(errors):.2e}")
    print(f"# native: Damped Track on each rig ({bench.SAMPLE.track_text()})")
    for when, name in (("post", "frame_change_post"), ("pre", "frame_change_pre")):
        print(f"# floor: a handler writing every rig's pose only, in {name}: {1000 * floors[when]:.2f} ms a frame "
              f"({floors[when] / native:.2f} x native)")
    print("# goal: ratio <= 8")


if __name__ == "__main__":
    bench.run(main)
