"""`make demo`: the sample humanoid keeps a moving red ball centred (the paper's section 5.1).

Builds the tracking scene (9-DoF chain: abdomen 3, spine 1, neck 3, eyes 2), sets up the
eye and a point target on the ball with the add-on's own operators, bakes 120 frames,
saves the .blend, plots the image error against frame (the paper's Figure 4) and renders
eye-view and outside-view strips with Workbench, all under the output folder.

    .venv/bin/python sample_scenes/demo.py out/demo
"""

import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [ROOT]

import bpy  # noqa: E402
import numpy as np  # noqa: E402

from sample_scenes.addon_loader import load_addon  # noqa: E402
from sample_scenes.humanoid import add_eye_camera, build_tracking_scene  # noqa: E402
from sample_scenes.imaging import render_camera_png, strip_png  # noqa: E402
from sample_scenes.plot import line_plot_png  # noqa: E402

FRAMES = (1, 120)
SHOTS = (1, 20, 45, 80, 120)


def error_curves(armature, frames):
    """Frame by frame, the keyed image error (norm and x, y) the bake wrote."""
    from addon.rig.keys import read_keys
    curves = {}
    for name in ("eye_servo_error", "eye_servo_error_0_x", "eye_servo_error_1_y"):
        keyed_frames, values = read_keys(armature, f'["{name}"]', 0)
        curves[name] = (keyed_frames, values)
    return curves


def main(out):
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_addon()
    built = build_tracking_scene()
    scene, armature, ball = built.scene, built.armature, built.ball
    camera = add_eye_camera(armature)
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    armature.eye_servo.camera = camera
    bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="abdomen")
    armature.eye_servo.gaze_style = "PAPER"        # the paper's plain law: its Figure 4
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind="POINT")
    armature.eye_servo.feedforward = True

    started = time.perf_counter()
    bpy.ops.eye_servo.bake(frame_start=FRAMES[0], frame_end=FRAMES[1])
    print(f"demo: baked {FRAMES[1] - FRAMES[0] + 1} frames in {time.perf_counter() - started:.2f} s")
    blend = os.path.abspath(os.path.join(out, "demo.blend"))
    bpy.ops.wm.save_as_mainfile(filepath=blend)

    curves = error_curves(armature, FRAMES)
    frames, norm = curves["eye_servo_error"]
    series = [("error norm", frames, norm, (200, 30, 30)),
              ("x", *curves["eye_servo_error_0_x"], (30, 90, 200)),
              ("y", *curves["eye_servo_error_1_y"], (30, 160, 60))]
    line_plot_png(os.path.join(out, "error.png"), series, title="image error (normalized units)",
                  xlabel="frame", ylabel="error")

    eye_shots, outside_shots = [], []
    for frame in SHOTS:
        scene.frame_set(frame)
        eye_shots.append(render_camera_png(scene, camera, os.path.join(out, f"eye_{frame:03d}.png")))
        outside_shots.append(render_camera_png(scene, built.outside_camera, os.path.join(out, f"outside_{frame:03d}.png")))
    strip_png(eye_shots, os.path.join(out, "eye_strip.png"))
    strip_png(outside_shots, os.path.join(out, "outside_strip.png"))
    print(f"demo: error at frame 1 {norm[0]:.4f}, at frame 40 {norm[39]:.2e}, "
          f"largest while the ball moves (41-120) {np.max(np.abs(norm[40:])):.2e}")
    print(f"demo: wrote {blend}, error.png, eye_strip.png, outside_strip.png in {os.path.abspath(out)}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "out", "demo"))
