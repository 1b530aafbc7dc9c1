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
ratio <= 1.5. The ``# floor`` lines time handlers that only move the pose (no servo at all),
three ways: one ``foreach_set`` in ``frame_change_post`` (as the add-on's handler), the same in
``frame_change_pre`` (one evaluation a frame instead of two), and drivers on the chain's channels
reading a proxy object written in ``frame_change_pre`` (no copy of the armature for evaluation).
Writing pose bones through RNA makes Blender copy and re-evaluate the armature at the next
evaluation, which the native rig (constraints only) never pays. With ``--profile`` it also prints (as ``#`` lines) where the handler spends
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


#: The ways a handler can move the pose, each timed alone (no servo): where it runs and how it writes.
WRITERS = (("frame_change_post", "rna"), ("frame_change_pre", "rna"), ("frame_change_pre", "drivers"))


def _driven_by_proxy(built):
    """Drivers on the chain's rotation channels reading a float array on a small proxy object:
    writing the proxy re-evaluates the pose without copying the armature (``write`` returns the writer)."""
    armature, scene = built.armature, built.scene
    proxy = bpy.data.objects.new("EyeServoBenchProxy", None)
    scene.collection.objects.link(proxy)
    channels = []
    for name, _ in built.rig.track:
        bone = armature.pose.bones[name]
        path = "rotation_quaternion" if bone.rotation_mode == "QUATERNION" else "rotation_euler"
        channels += [(bone, path, i) for i in range(4 if path == "rotation_quaternion" else 3)]
    values = [getattr(bone, path)[i] for bone, path, i in channels]
    proxy["q"] = values
    for k, (bone, path, i) in enumerate(channels):
        driver = bone.driver_add(path, i).driver
        driver.type, driver.expression = "SCRIPTED", "v"
        variable = driver.variables.new()
        variable.name, variable.type = "v", "SINGLE_PROP"
        variable.targets[0].id, variable.targets[0].data_path = proxy, f'["q"][{k}]'
    bpy.context.view_layer.update()

    def write():
        values[0] += 1e-7                                 # a new value every frame, as the servo writes
        proxy["q"] = values
        proxy.update_tag()
    return write


def time_pose_writer(rig=SAMPLE, where="frame_change_post", how="rna"):
    """The floor of any live servo: frame changes with a handler that does nothing but move the pose.

    ``how`` 'rna': one ``foreach_set`` of the rotations, as ``ChainState.write`` (every RNA write
    makes Blender copy the armature for evaluation); 'drivers': the chain's channels driven from a
    proxy object the handler writes. ``where``: frame_change_post (after the targets are evaluated,
    as the add-on's handler) or frame_change_pre (before: one evaluation a frame, but the handler
    would have to know where the targets will be)."""
    import numpy as np
    with bench.captured_stdout():
        built = live_scene(servo=False, rig=rig)
        for constraint in [c for b in built.armature.pose.bones for c in b.constraints if c.type == "DAMPED_TRACK"]:
            constraint.mute = True                       # no constraint work: only the write's own cost
        if how == "drivers":
            write = _driven_by_proxy(built)
        else:
            pose = built.armature.pose.bones
            attribute = "rotation_quaternion" if pose[0].rotation_mode == "QUATERNION" else "rotation_euler"
            buffer = np.empty(len(pose) * (4 if attribute == "rotation_quaternion" else 3))

            def write():
                pose.foreach_get(attribute, buffer)
                buffer[0] += 1e-7                         # a new value every frame, as the servo writes
                pose.foreach_set(attribute, buffer)
                built.armature.update_tag()

        def handler(scene, depsgraph=None):
            write()

        handlers = getattr(bpy.app.handlers, where)
        handlers.append(handler)
        try:
            return min(play(built.scene) for _ in range(RUNS))
        finally:
            handlers.remove(handler)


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
        self.floors = [(where, how, time_pose_writer(rig, where, how)) for where, how in WRITERS]
        self.floor = min(seconds for _, _, seconds in self.floors)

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
            f"# floor: a handler that only moves the pose, no servo, the cheapest way: {1000 * self.floor:.3f} ms/frame, "
            f"ratio {self.floor / self.native:.2f} against native before any servo work",
            "# floor, each way: " + "; ".join(
                f"{how} in {where} {1000 * seconds:.3f} ms (ratio {seconds / self.native:.2f})" for where, how, seconds in self.floors),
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
