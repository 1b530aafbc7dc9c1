"""The paper's other features as scenes (issue 14, section 4.1's X-to-Y tasks), on the sample humanoid.

``on_line`` (point-to-line): a ball flies round a loop in front of the character (Follow Path on a
curve, so the bake changes frame), and a POINT target On a Line asks to see it anywhere on the
upper-third line of the view. One row of error: the eye keeps the ball on the line and lets it
slide along it, so the head pitches with the ball and hardly turns; the same ball as a POINT At the
image centre makes the head follow it both ways. Figures: the ball's largest distance from the
line after the first second, how far it slides along it, and the head's yaw range in both bakes.

``pole`` (cylinder-to-lines): a pole leans 20 degrees beside the character; a CYLINDER target asks
to see its two outlines as two upright lines in the middle of the view (their gap the pole's
apparent width now), and a POINT target its top a little above the image centre (the outlines are
infinite lines: alone, they stand upright as well with the eye looking past the pole's top). The eye
turns up to the pole and rolls with the head until it stands upright in the image. Figures: the
outlines' tilt from upright (degrees) at the first and last frames, and the error norm's decay.

``run_on_line(out)`` and ``run_pole(out)`` write ``<out>/`` (the .blend, ``error.png``,
``eye_strip.png`` with the desired lines drawn in red, ``outside_strip.png``) and return the figures.
"""

import math
import os

import bmesh
import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view

from sample_scenes import humanoid as H
from sample_scenes.addon_loader import load_addon
from sample_scenes.plot import line_plot_png

FRAMES = (1, 120)
SHOTS = (1, 15, 40, 80, 120)
#: the upper third of the view, as a line through two points (view fractions)
UPPER_THIRD = (0.1, 2.0 / 3.0, 0.9, 2.0 / 3.0)
POLE_LEAN_DEG = 20.0


def _scene():
    """A fresh scene with the sample humanoid (eye camera set up, the paper's law), ground, sun,
    an outside camera and the sample render settings."""
    from sample_scenes.scenarios import environment, set_up_eye
    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_addon()
    scene = bpy.context.scene
    armature = H.build_humanoid(scene, chain="9DOF")
    camera = H.add_eye_camera(armature)
    outside = environment(scene, (-2.4, -3.2, 1.6), (0.2, -1.2, 1.3), FRAMES)
    set_up_eye(armature, camera)
    return scene, armature, camera, outside


def _sight_yaw(camera):
    sight = -np.array(camera.matrix_world)[:3, 2]
    return math.degrees(math.atan2(-sight[0], -sight[1]))


def _draw_line(pixels, points, color=(230, 30, 30)):
    """Mark the segment between two view-fraction points on a rendered frame (row 0 at the top)."""
    height, width = pixels.shape[:2]
    (x0, y0), (x1, y1) = points
    for t in np.linspace(0.0, 1.0, 2 * max(width, height)):
        x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        column, row = int(round(x * (width - 1))), int(round((1.0 - y) * (height - 1)))
        if 0 <= column < width and 0 <= row < height:
            pixels[max(0, row - 1):row + 1, column] = color
    return True


def _ball_loop(scene):
    """A ball following a loop 1.9 m in front of the character (Follow Path, once round in 120 frames)."""
    curve = bpy.data.curves.new("Loop", "CURVE")
    curve.dimensions = "3D"
    spline = curve.splines.new("NURBS")
    points = [(0.6 * math.cos(a), -1.9, 1.55 + 0.35 * math.sin(2 * a)) for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)]
    spline.points.add(len(points) - 1)
    for point, (x, y, z) in zip(spline.points, points):
        point.co = (x, y, z, 1.0)
    spline.use_cyclic_u = True
    spline.order_u = 4
    path = bpy.data.objects.new("Loop", curve)
    scene.collection.objects.link(path)
    curve.path_duration = FRAMES[1] - FRAMES[0]
    ball = H.add_ball(scene, "Ball", (0.0, 0.0, 0.0), 0.08)
    follow = ball.constraints.new("FOLLOW_PATH")
    follow.target = path
    follow.use_fixed_location = True
    follow.offset_factor = 0.0
    follow.keyframe_insert("offset_factor", frame=FRAMES[0])
    follow.offset_factor = 1.0
    follow.keyframe_insert("offset_factor", frame=FRAMES[1])
    from sample_scenes.scenarios import addon_module
    for fcurve in addon_module("rig.keys").fcurves_of(ball):            # once round at an even pace
        for key in fcurve.keyframe_points:
            key.interpolation = "LINEAR"
    return ball


def _bake_and_read(scene, armature, camera, ball, from_rest=True):
    from sample_scenes.scenarios import bake, clear_bake, keyed_error, rest_pose
    clear_bake(armature, FRAMES)
    if from_rest:
        rest_pose(armature)
    bake(armature, FRAMES)
    seen, yaw = [], []
    for frame in range(FRAMES[0], FRAMES[1] + 1):
        scene.frame_set(frame)
        view = world_to_camera_view(scene, camera, ball.matrix_world.translation)
        seen.append((view.x, view.y))
        yaw.append(_sight_yaw(armature.eye_servo.camera))
    error = keyed_error(armature, ("eye_servo_error",))["eye_servo_error"]
    return np.array(seen), np.array(yaw), error


def run_on_line(out):
    """The ``on_line`` scene, baked On a Line then At the centre; figures and pictures under ``out``."""
    from sample_scenes.scenarios import add_target, render_strips
    os.makedirs(out, exist_ok=True)
    scene, armature, camera, outside = _scene()
    ball = _ball_loop(scene)
    target = add_target(armature, ball, "POINT")
    target.relation, target.desired_line = "ON_LINE", UPPER_THIRD
    seen, yaw, error = _bake_and_read(scene, armature, camera, ball)
    target.relation, target.desired = "AT", (0.5, 0.5)
    seen_at, yaw_at, error_at = _bake_and_read(scene, armature, camera, ball)
    target.relation = "ON_LINE"
    _bake_and_read(scene, armature, camera, ball)               # the scene is saved On a Line
    after = slice(int(scene.render.fps), None)                  # after the first second
    line_y = UPPER_THIRD[1]
    figures = {"frames": len(seen), "error_frame1": float(error[1][0]),
               "off_line_max": float(np.abs(seen[after, 1] - line_y).max()),
               "slide_along_line": float(np.ptp(seen[after, 0])),
               "yaw_range_on_line_deg": float(np.ptp(yaw[after])), "yaw_range_at_deg": float(np.ptp(yaw_at[after]))}
    line_plot_png(os.path.join(out, "error.png"),
                  [("ball height in view, On a Line", np.arange(len(seen)) + 1, seen[:, 1], (200, 30, 30)),
                   ("ball left-right, On a Line", np.arange(len(seen)) + 1, seen[:, 0], (240, 150, 150)),
                   ("ball left-right, At the centre", np.arange(len(seen)) + 1, seen_at[:, 0], (30, 90, 200))],
                  title="a ball kept on the upper third (view fractions)", xlabel="frame", ylabel="view fraction",
                  size=(640, 300), ylim=(0.0, 1.0))
    ends = (UPPER_THIRD[:2], UPPER_THIRD[2:])
    render_strips(scene, {"outside": outside, "eye": camera}, SHOTS, out,
                  draw=lambda label, frame, pixels: label == "eye" and _draw_line(pixels, ends))
    scene.frame_set(FRAMES[0])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "on_line.blend")))
    return figures


def _pole(scene):
    """A pole (a 2.4 m cylinder mesh, 5 cm radius) leaning POLE_LEAN_DEG to the side, ahead right."""
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, radius1=0.05, radius2=0.05, depth=2.4, segments=16)
    mesh = bpy.data.meshes.new("Pole")
    bm.to_mesh(mesh)
    bm.free()
    mesh.materials.append(H.make_material("PoleWood", (0.45, 0.28, 0.1, 1.0)))
    pole = bpy.data.objects.new("Pole", mesh)
    scene.collection.objects.link(pole)
    pole.location = (-0.45, -2.3, 1.2)
    pole.rotation_euler = (0.0, math.radians(POLE_LEAN_DEG), 0.0)
    return pole


def _outline_tilts(reading_lines):
    """Degrees from upright of each outline (pairs of view-fraction points, as the overlay draws them)."""
    tilts = []
    for (x0, y0), (x1, y1) in reading_lines:
        tilts.append(abs(math.degrees(math.atan2(x1 - x0, y1 - y0))) % 180.0)
    return [min(t, 180.0 - t) for t in tilts]


def _outlines_now(armature, scene):
    """The pole's two outlines as the eye sees them now (``TargetReading.current``, view fractions)."""
    from sample_scenes.scenarios import addon_module
    session = addon_module("rig.session").RigSession(armature, scene)
    outcome = session.step(session.read_state(), bpy.context.evaluated_depsgraph_get(), 0.0, with_readings=True)
    return outcome.readings[0].current.reshape(2, 2, 2), outcome


def run_pole(out):
    """The ``pole`` scene: baked from rest; figures and pictures under ``out``."""
    from sample_scenes.scenarios import add_target, keyed_error, render_strips
    os.makedirs(out, exist_ok=True)
    scene, armature, camera, outside = _scene()
    pole = _pole(scene)
    target = add_target(armature, pole, "CYLINDER")
    top = bpy.data.objects.new("PoleTop", None)
    scene.collection.objects.link(top)
    top.parent = pole
    top.location = (0.0, 0.0, 1.2)                      # the pole's top (its mesh spans z -1.2 .. 1.2)
    add_target(armature, top, "POINT").desired = (0.5, 0.68)
    bpy.context.view_layer.update()
    lines, _ = _outlines_now(armature, scene)
    half = 0.5 * abs(float(np.mean(lines[0, :, 0]) - np.mean(lines[1, :, 0])))    # the pole's apparent half-width
    target.desired_lines = (0.5 - half, 0.25, 0.5 - half, 0.75, 0.5 + half, 0.25, 0.5 + half, 0.75)
    start_tilts = _outline_tilts(_outlines_now(armature, scene)[0])
    from sample_scenes.scenarios import bake
    bake(armature, FRAMES)
    scene.frame_set(FRAMES[1])
    end_tilts = _outline_tilts(_outlines_now(armature, scene)[0])
    error = keyed_error(armature, ("eye_servo_error",))["eye_servo_error"]
    figures = {"frames": int(len(error[1])), "tilt_start_deg": float(max(start_tilts)), "tilt_end_deg": float(max(end_tilts)),
               "error_frame1": float(error[1][0]), "error_end": float(error[1][-1])}
    line_plot_png(os.path.join(out, "error.png"), [("image error", error[0], error[1], (200, 30, 30))],
                  title="a leaning pole stood upright in the image", xlabel="frame", ylabel="error", size=(640, 300))
    desired = np.array(target.desired_lines).reshape(2, 2, 2)
    render_strips(scene, {"outside": outside, "eye": camera}, SHOTS, out,
                  draw=lambda label, frame, pixels: label == "eye" and all(_draw_line(pixels, d) for d in desired))
    scene.frame_set(FRAMES[0])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "pole.blend")))
    return figures
