"""Benchmark of the live servo (the frame-change handler) against Blender's own look-at (not a test).

    live frames=250 ours_ms_per_frame=0.744 native_ms_per_frame=0.052 ratio=14.368

* ours: the mean time of ``scene.frame_set(f)`` for f = 1..250 in sequence on the sample
  scene of ``bench/bake.py`` with ``armature.eye_servo.live = True`` (record off): each
  frame change runs the add-on's frame_change_post handler, one servo step, pose written.
* native: the same loop on the same scene where the chain has Damped Track constraints
  toward the ball instead (no servo; see ``bench/bake.py`` for the bones and influences).

Fresh scene per run, best of 3. Extra lines start with ``#``. Target (the issue):
ratio <= 1.5. With ``--profile`` it also prints (as ``#`` lines) where the handler spends
its time per frame and a cProfile of one run.

    .venv/bin/python bench/live.py [--profile]
"""

import importlib.util
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402


def _load_bake_bench():
    # bench/ is not a package (and another ``bench`` module may come first on sys.path): load by path.
    spec = importlib.util.spec_from_file_location("eye_servo_bench_bake", os.path.join(HERE, "bake.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench = _load_bake_bench()
FRAMES = bench.FRAMES
RUNS = 3


def live_scene(servo):
    built = bench.build_scene(servo=servo)
    if servo:
        built.armature.eye_servo.record = False
        built.armature.eye_servo.live = True
    return built


def play(scene):
    """Mean seconds per scene.frame_set over the range, in sequence."""
    frames = range(FRAMES[0], FRAMES[1] + 1)
    frame_set = scene.frame_set
    started = time.perf_counter()
    for frame in frames:
        frame_set(frame)
    return (time.perf_counter() - started) / len(frames)


def time_run(servo):
    with bench.captured_stdout() as lines:
        built = live_scene(servo)
        per_frame = play(built.scene)
    return per_frame, lines, built


def live_check(built):
    """What the handler left: the rig's status and image error, and how far the pose moved."""
    settings = built.armature.eye_servo
    eye = built.armature.pose.bones["eye"].rotation_euler
    return (f"status '{settings.status}', image error at frame {FRAMES[1]} {settings.error_norm:.2e}, "
            f"eye rotation ({eye[0]:.3f}, {eye[1]:.3f}, {eye[2]:.3f})")


def breakdown_ours():
    frames = FRAMES[1] - FRAMES[0] + 1
    with bench.captured_stdout():
        idle = live_scene(servo=True)
        idle.armature.eye_servo.live = False
        per_frame_set = play(idle.scene)
        built = live_scene(servo=True)
        breakdown = bench.Breakdown(bench.BREAKDOWN_TARGETS)
        try:
            total = play(built.scene)
        finally:
            breakdown.restore()
    out = breakdown.lines(frames, "ours, one run of 250 frame changes (wrapped functions)")
    out.append(f"#   whole frame_set, live               {1e6 * total:9.1f} us/frame (with the wrappers)")
    out.append(f"#   scene.frame_set, live off           {1e6 * per_frame_set:9.1f} us/frame (same scene, handler idle)")
    return out


def profile_ours(limit=30):
    import cProfile
    import io
    import pstats
    with bench.captured_stdout():
        built = live_scene(servo=True)
        profiler = cProfile.Profile()
        profiler.enable()
        play(built.scene)
        profiler.disable()
    for key in ("tottime", "cumulative"):
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).strip_dirs().sort_stats(key).print_stats(limit)
        print(f"# --- profile of one live run, sorted by {key} ---")
        for line in text.getvalue().splitlines():
            if line.strip():
                print("# " + line)


def main():
    ours_times, native_times = [], []
    check = None
    for _ in range(RUNS):
        per_frame, lines, built = time_run(servo=True)
        ours_times.append(per_frame)
        check = live_check(built)
    for _ in range(RUNS):
        per_frame, lines, built = time_run(servo=False)
        native_times.append(per_frame)
    ours, native = min(ours_times), min(native_times)
    frames = FRAMES[1] - FRAMES[0] + 1
    print(f"live frames={frames} ours_ms_per_frame={1000 * ours:.3f} native_ms_per_frame={1000 * native:.3f} "
          f"ratio={ours / native:.3f}")
    print(f"# blender {bpy.app.version_string}, python {sys.version.split()[0]}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print("# ours runs (ms/frame): " + ", ".join(f"{1000 * t:.3f}" for t in ours_times))
    print(f"# ours: {check}")
    print("# native runs (ms/frame): " + ", ".join(f"{1000 * t:.3f}" for t in native_times))
    print("# native: Damped Track TRACK_Y on " + ", ".join(f"{n} ({i:g})" for n, i in bench.NATIVE_TRACK)
          + ", no servo (the add-on registered, its handler idle)")
    print("# target: ratio <= 1.5")
    if "--profile" in sys.argv[1:]:
        for line in breakdown_ours():
            print(line)
        profile_ours()


if __name__ == "__main__":
    try:
        main()
    finally:
        bench.unload_addon()
