"""Benchmark of the live servo (the frame-change handler) against Blender's own look-at (not a test).

    live frames=250 ours_ms_per_frame=0.744 native_ms_per_frame=0.052 ratio=14.368
    live rig=rigify frames=250 ours_ms_per_frame=... native_ms_per_frame=... ratio=...

* ours: the mean time of ``scene.frame_set(f)`` for f = 1..250 in sequence on the sample
  scene of ``bench/bake.py`` with ``armature.eye_servo.live = True`` (record off): each
  frame change runs the add-on's frame_change_post handler, one servo step, pose written.
* native: the same loop on the same scene where the chain has Damped Track constraints
  toward the ball instead (no servo; see ``bench/bake.py`` for the bones and influences).
* rig=rigify: the same on Blender's Rigify human metarig (159 bones), the scenes of
  ``bench/bake.py`` (``build_rigify_scene``: eye on ``spine.006``, chain from ``spine.001``,
  a POINT target on the moving ball; native: Damped Track on those bones). Rigify is
  disabled and the add-on unregistered before exit.

Fresh scene per run, best of 3. Extra lines start with ``#``. Target (the issue):
ratio <= 1.5. The ``# floor`` line times a handler that only writes the pose (no servo at all):
writing pose bones through RNA makes Blender re-evaluate the armature (copy on evaluation
included) at the next frame change, which the native rig (constraints only) never pays. With ``--profile`` it also prints (as ``#`` lines) where the handler spends
its time per frame and a cProfile of one run on the sample rig (``--profile=rigify``: on
the metarig; both options may be given).

    .venv/bin/python bench/live.py [--profile] [--profile=rigify]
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
SAMPLE, RIGIFY = bench.SAMPLE, bench.RIGIFY


def live_scene(servo, rig=SAMPLE):
    built = bench.build_scene(servo=servo, rig=rig)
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


def time_run(servo, rig=SAMPLE):
    with bench.captured_stdout() as lines:
        built = live_scene(servo, rig)
        per_frame = play(built.scene)
    return per_frame, lines, built


def live_check(built):
    """What the handler left: the rig's status and image error, and how far the pose moved."""
    settings = built.armature.eye_servo
    bone = built.armature.pose.bones[built.rig.eye_bone]
    if bone.rotation_mode == "QUATERNION":
        name, eye = f"{bone.name} quaternion", bone.rotation_quaternion
    else:
        name, eye = "eye rotation", bone.rotation_euler
    return (f"status '{settings.status}', image error at frame {FRAMES[1]} {settings.error_norm:.2e}, "
            f"{name} ({', '.join(f'{v:.3f}' for v in eye)})")


def breakdown_ours(rig=SAMPLE):
    frames = FRAMES[1] - FRAMES[0] + 1
    with bench.captured_stdout():
        idle = live_scene(servo=True, rig=rig)
        idle.armature.eye_servo.live = False
        per_frame_set = play(idle.scene)
        built = live_scene(servo=True, rig=rig)
        breakdown = bench.Breakdown(bench.BREAKDOWN_TARGETS)
        try:
            total = play(built.scene)
        finally:
            breakdown.restore()
    out = breakdown.lines(frames, f"ours, one run of {frames} frame changes on the {rig.name} rig (wrapped functions)")
    out.append(f"#   whole frame_set, live               {1e6 * total:9.1f} us/frame (with the wrappers)")
    out.append(f"#   scene.frame_set, live off           {1e6 * per_frame_set:9.1f} us/frame (same scene, handler idle)")
    return out


def profile_ours(limit=30, rig=SAMPLE):
    import cProfile
    import io
    import pstats
    with bench.captured_stdout():
        built = live_scene(servo=True, rig=rig)
        profiler = cProfile.Profile()
        profiler.enable()
        play(built.scene)
        profiler.disable()
    for key in ("tottime", "cumulative"):
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).strip_dirs().sort_stats(key).print_stats(limit)
        print(f"# --- profile of one live run on the {rig.name} rig, sorted by {key} ---")
        for line in text.getvalue().splitlines():
            if line.strip():
                print("# " + line)


def time_pose_writer(rig=SAMPLE):
    """The floor of any live servo: frame changes with a ``frame_change_post`` handler that does
    nothing but write the pose (one ``foreach_set`` of the rotations, as ``ChainState.write``)."""
    import numpy as np
    with bench.captured_stdout():
        built = live_scene(servo=False, rig=rig)
        for constraint in [c for b in built.armature.pose.bones for c in b.constraints if c.type == "DAMPED_TRACK"]:
            constraint.mute = True                       # no constraint work: only the write's own cost
        pose = built.armature.pose.bones
        buffer = np.empty(len(pose) * 4)

        def write_pose(scene, depsgraph=None):
            pose.foreach_get("rotation_quaternion", buffer)
            buffer[0] += 1e-7                             # a new value every frame, as the servo writes
            pose.foreach_set("rotation_quaternion", buffer)
            built.armature.update_tag()

        bpy.app.handlers.frame_change_post.append(write_pose)
        try:
            return min(play(built.scene) for _ in range(RUNS))
        finally:
            bpy.app.handlers.frame_change_post.remove(write_pose)


class Result:
    """Best-of-RUNS mean frame-change times of both sides on one rig."""

    def __init__(self, rig):
        self.rig = rig
        self.ours_times, self.native_times = [], []
        self.check = None
        for _ in range(RUNS):
            per_frame, lines, built = time_run(servo=True, rig=rig)
            self.ours_times.append(per_frame)
            self.check = live_check(built)
        for _ in range(RUNS):
            per_frame, lines, built = time_run(servo=False, rig=rig)
            self.native_times.append(per_frame)
        self.ours, self.native = min(self.ours_times), min(self.native_times)
        self.floor = time_pose_writer(rig)

    def line(self):
        frames = FRAMES[1] - FRAMES[0] + 1
        rig = "" if self.rig is SAMPLE else f" rig={self.rig.name}"
        return (f"live{rig} frames={frames} ours_ms_per_frame={1000 * self.ours:.3f} "
                f"native_ms_per_frame={1000 * self.native:.3f} ratio={self.ours / self.native:.3f}")

    def details(self):
        return [
            "# ours runs (ms/frame): " + ", ".join(f"{1000 * t:.3f}" for t in self.ours_times),
            f"# ours: {self.check}",
            "# native runs (ms/frame): " + ", ".join(f"{1000 * t:.3f}" for t in self.native_times),
            f"# native: {self.rig.track_text()}, no servo (the add-on registered, its handler idle)",
            f"# floor: a handler that only writes the pose, no servo: {1000 * self.floor:.3f} ms/frame, "
            f"ratio {self.floor / self.native:.2f} against native before any servo work",
        ]


def main():
    sample = Result(SAMPLE)
    rigify = Result(RIGIFY)
    print(sample.line())
    print(rigify.line())
    print(f"# blender {bpy.app.version_string}, python {sys.version.split()[0]}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    for line in sample.details():
        print(line)
    print(f"# rigify: human metarig, chain {bench.RIGIFY_ROOT} -> {bench.RIGIFY_EYE} (quaternions), "
          "the scenes of bench/bake.py")
    for line in rigify.details():
        print("# rigify:" + line[1:])
    print("# target: ratio <= 1.5")
    profile = [a.split("=", 1)[1] if "=" in a else "sample" for a in sys.argv[1:] if a.startswith("--profile")]
    for name in profile:        # --profile (the sample rig) or --profile=rigify
        rig = RIGIFY if name == "rigify" else SAMPLE
        for line in breakdown_ours(rig):
            print(line)
        profile_ours(rig=rig)


if __name__ == "__main__":
    bench.run(main)
