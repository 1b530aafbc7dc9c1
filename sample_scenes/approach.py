"""The paper's third experiment (section 5.1, Figure 6): looking closely at a distant ball.

The 12-DoF humanoid (the 9-DoF chain plus the root's translation) stands 4.5 m from a red
ball on a post. A sphere target asks to see the ball centred and big (apparent radius
``BALL_SIZE`` of the image width): the eye can only get that close by walking. Baked twice:

* ``TWO_PHASE`` (the paper's strategy, the add-on's default): the ball is centred while the
  root walks toward it as a secondary task, then the complete task (centre and size) ends
  the approach. The body stays upright.
* ``DIRECT``: the complete task from the first frame. The fastest way to make the ball look
  bigger is to lean toward it: the abdomen and spine go to their limits before the root
  has walked far (the "unnatural motion" the paper avoids).

The legs are stepped by the add-on's procedural walk (``addon/rig/walk.py``): footholds that
never slide, knees bent to reach them, feet kept level.

    .venv/bin/python sample_scenes/scenarios.py out/scenarios approach
"""

import math
import os
from dataclasses import dataclass

import bpy
import numpy as np

from sample_scenes import humanoid as H
from sample_scenes import scenarios as S
from sample_scenes.plot import line_plot_png

FRAMES = (1, 200)
SHOTS = (1, 30, 60, 90, 120, 200)
BALL_AT = (0.8, -4.5, 1.1)
BALL_RADIUS = 0.12
BALL_SIZE = 0.12                 # desired apparent radius, fraction of the image width
WALK_SPEED = 0.9                 # m/s: short steps (soft-kneed legs), about 3.5 steps a second
STEP_LENGTH = 0.25                # within the soft-kneed legs' reach (0.95 x 0.16 m / 0.6 lead = 0.253)
SIZE_TOLERANCE = 5e-3            # view fractions: "seen as wanted"


@dataclass
class Approach:
    scene: object
    armature: object
    camera: object
    ball: object
    outside_camera: object
    frames: tuple = FRAMES


def build_approach(strategy="TWO_PHASE"):
    """The scene: humanoid (12 DoF), eye camera, ball on a post, a sphere target; nothing baked."""
    S.load_addon()
    scene = bpy.context.scene
    outside = S.environment(scene, (4.2, 0.6, 1.6), (0.2, -2.4, 0.9), FRAMES)
    armature = H.build_humanoid(scene, chain="12DOF")
    camera = H.add_eye_camera(armature)
    ball = H.add_ball(scene, location=BALL_AT, radius=BALL_RADIUS)
    S._box(scene, "Post", (BALL_AT[0], BALL_AT[1], 0.5 * (BALL_AT[2] - BALL_RADIUS)),
           (0.05, 0.05, BALL_AT[2] - BALL_RADIUS), S.WOOD)
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    armature.eye_servo.camera = camera
    if bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="root") != {"FINISHED"}:
        raise RuntimeError(f"eye_servo.setup failed: {armature.eye_servo.status}")
    settings = armature.eye_servo
    settings.gaze_style = "PAPER"                  # the paper's locomotion (4.2), with the paper's law
    settings.use_root_translation = True
    settings.walk_speed = WALK_SPEED
    settings.step_length = STEP_LENGTH
    settings.approach = strategy
    if bpy.ops.eye_servo.legs_find() != {"FINISHED"}:            # thigh.L, shin.L, thigh.R, shin.R
        raise RuntimeError("eye_servo.legs_find failed")
    target = S.add_target(armature, ball, "SPHERE")
    target.desired = (0.5, 0.5)
    target.desired_radius = BALL_SIZE
    scene.frame_set(FRAMES[0])
    return Approach(scene, armature, camera, ball, outside)


def measure(setup):
    """Per frame: the keyed image error, the lean (abdomen and spine flexion, degrees), the eye's
    distance to the ball, the ankles (world) -- read back from the baked keys."""
    scene, arm = setup.scene, setup.armature
    rows = []
    for frame in range(FRAMES[0], FRAMES[1] + 1):
        scene.frame_set(frame)
        pose = arm.pose.bones
        eye = np.array(setup.camera.matrix_world.translation)
        rows.append((math.degrees(pose["abdomen"].rotation_euler.x), math.degrees(pose["spine"].rotation_euler.x),
                     float(np.linalg.norm(np.array(BALL_AT) - eye)),
                     *(arm.matrix_world @ pose["shin.L"].tail), *(arm.matrix_world @ pose["shin.R"].tail)))
    rows = np.array(rows)
    frames, norm = S.keyed_error(arm, (S.ERROR,))[S.ERROR]
    return {"frames": frames, "error": norm, "abdomen": rows[:, 0], "spine": rows[:, 1],
            "distance": rows[:, 2], "left": rows[:, 3:6], "right": rows[:, 6:9]}


def planted_slip(measured, plan):
    """Largest motion (m) of an evaluated ankle between two frames where the plan has it planted."""
    worst = 0.0
    for ankles, planted in ((measured["left"], plan.left_planted), (measured["right"], plan.right_planted)):
        both = planted[1:] & planted[:-1]
        if both.any():
            worst = max(worst, float(np.linalg.norm(np.diff(ankles, axis=0), axis=1)[both].max()))
    return worst


def bake_approach(setup, strategy):
    S.clear_bake(setup.armature, FRAMES)
    setup.armature.eye_servo.approach = strategy
    S.bake(setup.armature, FRAMES)
    return measure(setup)


def figures_of(two, direct, walk):
    above = np.nonzero(two["error"] > SIZE_TOLERANCE)[0]
    first_below = above[-1] + 1 if above.size else 0            # from here on the error stays below
    slip = planted_slip(two, walk.plan)
    return {
        "error_frame1": float(two["error"][0]),
        "error_end": float(two["error"][-1]),
        "converged_frame": int(two["frames"][first_below]) if first_below < len(two["frames"]) else -1,
        "walked_m": float(two["distance"][0] - two["distance"][-1]),
        "lean_two_phase_deg": float(max(two["abdomen"].max(), two["spine"].max())),
        "lean_direct_deg": float(max(direct["abdomen"].max(), direct["spine"].max())),
        "error_end_direct": float(direct["error"][-1]),
        "steps": walk.steps if walk else 0,
        "unreached": walk.unreached if walk else -1,
        "planted_slip_mm": float(1000 * slip),
        "ankle_target_error_mm": float(1000 * max(np.abs(two["left"] - walk.plan.left).max(),
                                                  np.abs(two["right"] - walk.plan.right).max())),
    }


def approach_png(path, two, direct):
    folder = os.path.dirname(path)
    os.makedirs(os.path.join(folder, "frames"), exist_ok=True)
    a = os.path.join(folder, "frames", "error.png")
    line_plot_png(a, [("walk, then look", two["frames"], two["error"], (30, 90, 200)),
                      ("all at once", direct["frames"], direct["error"], (200, 60, 30))],
                  title="image error (centre and size)", xlabel="frame", ylabel="error", size=(640, 280))
    b = os.path.join(folder, "frames", "lean.png")
    line_plot_png(b, [("walk, then look: abdomen", two["frames"], two["abdomen"], (30, 90, 200)),
                      ("walk, then look: spine", two["frames"], two["spine"], (90, 150, 230)),
                      ("all at once: abdomen", direct["frames"], direct["abdomen"], (200, 60, 30)),
                      ("all at once: spine", direct["frames"], direct["spine"], (230, 140, 60))],
                  title="lean (flexion, degrees)", xlabel="frame", ylabel="degrees", size=(640, 280))
    return S.stack_png([a, b], path)


def run_approach(out):
    """Build, bake both ways, keep the two-phase bake, save, plot, render; the figures."""
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    setup = build_approach()
    direct = bake_approach(setup, "DIRECT")
    S.render_strips(setup.scene, {"direct": setup.outside_camera}, SHOTS, out)
    two = bake_approach(setup, "TWO_PHASE")
    walk = S.addon_module("rig.walk").step_feet(setup.scene, setup.armature, range(FRAMES[0], FRAMES[1] + 1))
    two = measure(setup)
    figures = figures_of(two, direct, walk)
    setup.scene.frame_set(FRAMES[0])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "approach.blend")))
    approach_png(os.path.join(out, "error.png"), two, direct)
    S.render_strips(setup.scene, {"outside": setup.outside_camera, "eye": setup.camera}, SHOTS, out)
    setup.scene.frame_set(FRAMES[0])
    return figures
