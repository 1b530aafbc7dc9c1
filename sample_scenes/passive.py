"""The paper's fourth experiment (section 5.2, Figure 7): passive perception as a behaviour.

The 9-DoF humanoid plays a rest motion (its own keyed action: the body turns slowly left and
right, the head nods a little). Three red balls stand around it. Passive Perception is on:
a ball that enters the field of view is stacked, the eye turns to it (the gaze is baked as
a layer over the rest motion, so the rest motion's keys stay as they are) until it is seen
centred for the dwell time, then releases it and turns to the next one on the stack, or
back to the rest motion. A ball seen once counts again only after it has left the view.

    .venv/bin/python sample_scenes/scenarios.py out/scenarios passive
"""

import math
import os
from dataclasses import dataclass

import bpy
import numpy as np

from sample_scenes import humanoid as H
from sample_scenes import scenarios as S
from sample_scenes.plot import line_plot_png

FRAMES = (1, 420)
SHOTS = (1, 50, 110, 180, 260, 330, 420)
#: (name, azimuth in degrees to the character's left, distance m, height m)
BALLS = (("BallLeft", 32.0, 2.6, 1.35), ("BallRight", -22.0, 2.2, 1.7), ("BallAhead", 4.0, 3.2, 1.05))
REST_PERIOD = 8.0                # s: one turn left and right of the rest motion
REST_TWIST = 28.0                # degrees, abdomen twist amplitude of the rest motion
REST_NOD = 6.0                   # degrees, neck flexion amplitude
THRESHOLD = 0.01
DWELL = 0.8
REARM = 3.0                      # s out of view before a seen ball draws the eye again
COLOURS = ((200, 60, 30), (30, 90, 200), (30, 160, 60))


@dataclass
class Passive:
    scene: object
    armature: object
    camera: object
    balls: list
    outside_camera: object
    frames: tuple = FRAMES


def key_rest_motion(armature, fps):
    """The rest motion: abdomen twist and neck nod as sines, keyed every 4 frames (the base action)."""
    frames = np.arange(FRAMES[0], FRAMES[1] + 1, 4, dtype=float)
    t = (frames - FRAMES[0]) / fps
    twist = np.radians(REST_TWIST) * np.sin(2 * math.pi * t / REST_PERIOD)
    nod = np.radians(REST_NOD) * np.sin(2 * math.pi * t / (0.5 * REST_PERIOD) + 0.7)
    abdomen = armature.pose.bones["abdomen"]
    neck = armature.pose.bones["neck"]
    for frame, a, b in zip(frames, twist, nod):
        abdomen.rotation_euler = (0.0, a, 0.0)
        abdomen.keyframe_insert("rotation_euler", frame=int(frame))
        neck.rotation_quaternion = H.Matrix.Rotation(b, 3, "X").to_quaternion()
        neck.keyframe_insert("rotation_quaternion", frame=int(frame))
    for pb in (abdomen, neck):
        pb.rotation_euler = (0.0, 0.0, 0.0)
        pb.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)


def build_passive():
    """The scene: humanoid with its rest motion, three balls with a Sphere Centre target each,
    Layer Over Motion and Passive Perception on; nothing baked."""
    S.load_addon()
    scene = bpy.context.scene
    outside = S.environment(scene, (2.6, -4.6, 2.2), (-0.1, -0.9, 1.15), FRAMES)
    armature = H.build_humanoid(scene)
    camera = H.add_eye_camera(armature)
    S.set_up_eye(armature, camera)
    key_rest_motion(armature, scene.render.fps / scene.render.fps_base)
    balls = []
    for name, azimuth, distance, height in BALLS:
        a = math.radians(azimuth)
        ball = H.add_ball(scene, name=name, location=(distance * math.sin(a), -distance * math.cos(a), height), radius=0.1)
        S._box(scene, name + "Post", (ball.location.x, ball.location.y, 0.5 * (height - 0.1)), (0.04, 0.04, height - 0.1), S.WOOD)
        target = S.add_target(armature, ball, "SPHERE_CENTRE")
        target.desired = (0.5, 0.5)
        balls.append(ball)
    settings = armature.eye_servo
    settings.use_layer = True
    settings.gain = 4.0
    behavior = settings.behavior
    behavior.enabled = True
    behavior.threshold = THRESHOLD
    behavior.dwell_time = DWELL
    behavior.rearm_time = REARM
    scene.frame_set(FRAMES[0])
    return Passive(scene, armature, camera, balls, outside)


def bake_passive(setup):
    """Bake (the operator's own ``Bake``, to keep the behaviour's events); the keyed gaze error
    (view fractions), the target looked at, and the events per frame."""
    Bake = S.addon_module("rig.bake").Bake
    bake = Bake(setup.scene, setup.armature, FRAMES[0], FRAMES[1], bpy.context.evaluated_depsgraph_get,
                layer=setup.armature.eye_servo.use_layer)
    while not bake.done:
        bake.advance()
    bake.finish()
    read_keys = S.addon_module("rig.keys").read_keys
    layer = S.addon_module("rig.layer")
    target = layer.layer_keys_target(layer.gaze_layer(setup.armature, create=False))
    frames, error = read_keys(target, f'["{S.ERROR}"]', 0)
    _, active = read_keys(target, '["eye_servo_active"]', 0)
    events = [()] + [e for _, e in bake.perception.history]        # the first frame only measures
    return {"frames": np.asarray(frames), "error": np.asarray(error), "active": np.asarray(active).astype(int),
            "events": events}


def gaze_episodes(active):
    """[(target, first index, last index)] of consecutive frames looking at one target."""
    episodes, start = [], 0
    for i in range(1, len(active) + 1):
        if i == len(active) or active[i] != active[start]:
            if active[start] >= 0:
                episodes.append((int(active[start]), start, i - 1))
            start = i
    return episodes


def figures_of(curves, fps):
    """Pushes, releases (and in which order), and the error while each released ball was dwelt on."""
    pushes, releases, dwell_errors = [], [], []
    dwell_frames = int(round(DWELL * fps))
    for i, events in enumerate(curves["events"]):
        for event in events:
            kind, _, index = event.partition(" ")
            if kind == "push":
                pushes.append(int(index))
            elif kind == "release":
                releases.append(int(index))
                dwell_errors.append(float(curves["error"][i - dwell_frames:i].max()))
    return {
        "frames": len(curves["frames"]),
        "pushes": len(pushes),
        "releases": len(releases),
        "gaze_order": "-".join(BALLS[t][0] for t in releases),
        "dwell_error_max": max(dwell_errors) if dwell_errors else float("nan"),
        "push_order": pushes,
        "release_order": releases,
    }


def passive_png(path, curves):
    folder = os.path.dirname(path)
    os.makedirs(os.path.join(folder, "frames"), exist_ok=True)
    a = os.path.join(folder, "frames", "error.png")
    line_plot_png(a, [("gaze error", curves["frames"], curves["error"], (30, 90, 200))],
                  title="image error of the ball looked at (0: at rest)", xlabel="frame", ylabel="error", size=(640, 260))
    b = os.path.join(folder, "frames", "active.png")
    series = [(f"{name}", curves["frames"], np.where(curves["active"] == i, i + 1.0, np.nan), COLOURS[i])
              for i, (name, *_rest) in enumerate(BALLS)]
    series.append(("rest", curves["frames"], np.where(curves["active"] < 0, 0.0, np.nan), (120, 120, 120)))
    line_plot_png(b, series, title="looking at (0: rest motion)", xlabel="frame", ylabel="ball", size=(640, 220))
    return S.stack_png([a, b], path)


def run_passive(out):
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    setup = build_passive()
    state = S.addon_module("rig.keys").channel_key_state
    before = state(setup.armature)
    curves = bake_passive(setup)
    after = state(setup.armature)
    figures = figures_of(curves, setup.scene.render.fps)
    figures["clip_identical"] = before.keys() == after.keys() and all(
        before[c].tobytes() == after[c].tobytes() for c in before)
    setup.scene.frame_set(FRAMES[0])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "passive.blend")))
    passive_png(os.path.join(out, "error.png"), curves)
    S.render_strips(setup.scene, {"outside": setup.outside_camera, "eye": setup.camera}, SHOTS, out)
    setup.scene.frame_set(FRAMES[0])
    return figures
