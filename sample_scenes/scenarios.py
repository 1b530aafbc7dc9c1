"""The paper's first experiments (section 5.1) as scenes to open, play and bake.

``tracking``: the 9-DoF humanoid keeps a red ball centred. The ball is still for 40
frames (the image error decreases exponentially, as (1 - gain * dt)^k), then moves at
constant speed (without feed-forward the eye lags behind it; with feed-forward it does
not). Baked twice, feed-forward off then on; the paper's Figures 3 and 4.

``painting``: a painting hangs on a wall to the character's left, at the edge of the
initial view (two of its corners outside the image). A polygon target on its four corners
asks to see it centred, filling the middle 40 % of the image: 8 error rows, an interaction
matrix of rank 6. The desired corners are those seen from an in-limit reference pose of
the chain (the painting is placed facing the eye at that pose), so the task is exactly
reachable. The paper's Figure 5, with the desired corners drawn in red in the eye view.

Why only 20 degrees to the side: the image-based law (eq. 1) moves the corners along
straight lines in the image, and for a painting seen far to the side this asks the eye
to move *forward* as well as turn (at frame 1, about 0.7 m/s for a 20 degree turn,
1.3 m/s for 28 degrees, 25 m/s for 70 degrees); the chain can only do it by leaning the
abdomen. Up to about 20 degrees the character leans in a little (abdomen flexion up to
about 11 degrees) and straightens up as the painting comes to the centre; from about 28
degrees the joints hit their speed limits and the redundant motion ends in a contorted
(though converged) posture.

    .venv/bin/python sample_scenes/scenarios.py out/scenarios [tracking|painting ...]

writes ``<out>/<scenario>/`` (``<scenario>.blend``, ``error.png``, ``outside_strip.png``,
``eye_strip.png``, the single frames under ``frames/``) and prints one line of figures per
scenario. ``build_*`` make the scene (add-on set up, targets added, nothing baked),
``bake_*`` bake it and measure, ``run_*`` do everything and return the figures.
"""

import importlib
import math
import os
import sys
from dataclasses import dataclass, field

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402  (before bmesh: the bpy wheel provides it)
import bmesh  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Euler, Matrix  # noqa: E402

from sample_scenes import humanoid as H  # noqa: E402
from sample_scenes.addon_loader import load_addon  # noqa: E402
from sample_scenes.imaging import read_png, render_camera_png, strip_png  # noqa: E402
from sample_scenes.plot import line_plot_png, write_png  # noqa: E402

SCENARIOS = ("tracking", "painting", "approach", "passive", "gaze_shift", "on_line", "pole")
ERROR = "eye_servo_error"

TRACKING_FRAMES = (1, 120)
TRACKING_SHOTS = (1, 20, 45, 80, 120)
BALL_STILL_UNTIL = 40                  # H.build_tracking_scene: still 1-40, constant speed 40-120
STEADY = (81, 120)                     # frames where the tracking lag is measured

PAINTING_FRAMES = (1, 120)
PAINTING_SHOTS = (1, 10, 25, 50, 120)
PAINTING_SIZE = (0.8, 0.6)             # metres, width x height (4:3 like the image)
PAINTING_FILL = 0.4                    # fraction of the image width (and height) it should cover
#: The in-limit pose (degrees, per bone: Euler XYZ of its local axes) the desired corners are
#: seen from: a turn of 20 degrees to the character's left (abdomen twist, neck twist, eye yaw).
PAINTING_POSE = {"abdomen": (0.0, 4.0, 0.0), "neck": (0.0, 8.0, 0.0), "eye": (0.0, 0.0, 8.0)}
CORNER_TOLERANCE = 5e-3                # view fractions: "the corners match"

WALL = (0.93, 0.9, 0.82, 1.0)
CANVAS = (0.42, 0.62, 0.9, 1.0)
HILL = (0.2, 0.55, 0.22, 1.0)
SUN = (1.0, 0.85, 0.15, 1.0)
WOOD = (0.3, 0.17, 0.07, 1.0)


# ---------------------------------------------------------------- shared helpers

def _mesh(scene, name, verts, faces, color, parent=None):
    """A mesh object from vertices and faces (``from_pydata``) with one material of ``color``."""
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
    me.update()
    me.materials.append(H.make_material(name + "Material", color))
    obj = bpy.data.objects.new(name, me)
    scene.collection.objects.link(obj)
    if parent is not None:
        obj.parent = parent
    return obj


def _box(scene, name, centre, size, color, parent=None):
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0, matrix=Matrix.Translation(centre) @ Matrix.Diagonal((*size, 1.0)))
    me = bpy.data.meshes.new(name)
    bm.to_mesh(me)
    bm.free()
    me.materials.append(H.make_material(name + "Material", color))
    obj = bpy.data.objects.new(name, me)
    scene.collection.objects.link(obj)
    obj.parent = parent
    return obj


def environment(scene, outside_location, outside_look_at, frames):
    """Ground, sun, sky, an outside camera and the render settings of ``H.build_tracking_scene``."""
    ground = bmesh.new()
    bmesh.ops.create_grid(ground, x_segments=1, y_segments=1, size=30.0)
    me = bpy.data.meshes.new("Ground")
    ground.to_mesh(me)
    ground.free()
    me.materials.append(H.make_material("Ground", H.GREY))
    scene.collection.objects.link(bpy.data.objects.new("Ground", me))

    H.add_sun_and_sky(scene)

    outside = bpy.data.objects.new("OutsideCamera", bpy.data.cameras.new("OutsideCamera"))
    outside.data.lens = 28.0
    scene.collection.objects.link(outside)
    outside.location = outside_location
    H.look_at(outside, outside_look_at)
    scene.camera = outside

    H.set_sample_render(scene, frames)
    return outside


def set_up_eye(armature, camera):
    """The add-on's own set-up: this eye camera, the chain abdomen -> eye (9 DoF)."""
    load_addon()
    for obj in bpy.context.scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    armature.eye_servo.camera = camera
    if bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="abdomen") != {"FINISHED"}:
        raise RuntimeError(f"eye_servo.setup failed: {armature.eye_servo.status}")
    armature.eye_servo.gaze_style = "PAPER"        # the paper's experiments, with the paper's law


def add_target(armature, obj, kind):
    """``eye_servo.target_add`` with ``obj`` selected and the armature active; returns the target."""
    for other in bpy.context.scene.objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = armature
    if bpy.ops.eye_servo.target_add(kind=kind) != {"FINISHED"}:
        raise RuntimeError(f"eye_servo.target_add({kind}) failed on {obj.name}")
    obj.select_set(False)
    return armature.eye_servo.targets[len(armature.eye_servo.targets) - 1]


def rest_pose(armature):
    """Every pose bone back to rest (location, rotation in any mode, scale)."""
    for pb in armature.pose.bones:
        pb.location = (0.0, 0.0, 0.0)
        pb.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
        pb.rotation_euler = (0.0, 0.0, 0.0)
        pb.rotation_axis_angle = (0.0, 0.0, 1.0, 0.0)
        pb.scale = (1.0, 1.0, 1.0)
    bpy.context.view_layer.update()


def check_in_limits(pose_degrees, margin=5.0):
    """ValueError unless every angle is a free axis of the 9-DoF chain, ``margin`` degrees inside its limits."""
    for bone, angles in pose_degrees.items():
        for axis, angle in zip("xyz", angles):
            lo, hi = H.LIMITS_DEG.get(bone, {}).get(axis, (0.0, 0.0))
            if angle and not lo + margin <= angle <= hi - margin:
                raise ValueError(f"{bone} {axis} = {angle} degrees is not inside its limits ({lo}, {hi})")


def set_pose(armature, pose_degrees):
    """Pose chain bones from ``{bone: Euler XYZ degrees}`` (quaternion bones converted)."""
    for bone, angles in pose_degrees.items():
        pb = armature.pose.bones[bone]
        euler = Euler([math.radians(a) for a in angles], "XYZ")
        if pb.rotation_mode == "QUATERNION":
            pb.rotation_quaternion = euler.to_quaternion()
        else:
            pb.rotation_euler = euler
    bpy.context.view_layer.update()


def bake(armature, frames):
    """``eye_servo.bake`` over ``frames`` (first, last) with the armature active."""
    bpy.context.view_layer.objects.active = armature
    if bpy.ops.eye_servo.bake(frame_start=frames[0], frame_end=frames[1]) != {"FINISHED"}:
        raise RuntimeError(f"eye_servo.bake failed: {armature.eye_servo.status}")


def clear_bake(armature, frames):
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.clear(frame_start=frames[0], frame_end=frames[1])
    rest_pose(armature)


def addon_module(name):
    """A module of the registered add-on, e.g. ``addon_module("rig.keys")``."""
    return importlib.import_module(f"{load_addon().__name__}.addon.{name}")


def keyed_error(armature, names):
    """``{name: (frames, values)}`` of the error properties the bake keyed (``read_keys``)."""
    read_keys = addon_module("rig.keys").read_keys
    return {name: tuple(np.asarray(a) for a in read_keys(armature, f'["{name}"]', 0)) for name in names}


def render_strips(scene, cameras, frames, out, draw=None):
    """Render ``frames`` through each ``{label: camera}`` into ``out/frames/``; join each label's
    frames into ``out/<label>_strip.png``. ``draw(label, frame, pixels)`` may mark a frame
    (an (h, w, 3) uint8 array, row 0 = top) before it joins the strip. Returns the strip paths."""
    folder = os.path.join(out, "frames")
    shots = {label: [] for label in cameras}
    for frame in frames:
        scene.frame_set(frame)
        for label, camera in cameras.items():
            path = render_camera_png(scene, camera, os.path.join(folder, f"{label}_{frame:03d}.png"))
            if draw is not None:
                pixels = read_png(path)[:, :, :3].copy()
                if draw(label, frame, pixels):
                    write_png(path, pixels)
            shots[label].append(path)
    return {label: strip_png(paths, os.path.join(out, f"{label}_strip.png")) for label, paths in shots.items()}


def stack_png(paths, out_path):
    """Equally wide PNGs one above the other."""
    images = [read_png(p)[:, :, :3] for p in paths]
    return write_png(out_path, np.concatenate(images, axis=0))


# ---------------------------------------------------------------- tracking

@dataclass
class Tracking:
    scene: object
    armature: object
    camera: object
    ball: object
    outside_camera: object
    frames: tuple = TRACKING_FRAMES


def build_tracking(feedforward=True):
    """The ball scene of ``H.build_tracking_scene`` in the current scene, the eye set up and a
    point target on the ball (desired: the image centre). Nothing is baked."""
    load_addon()
    built = H.build_tracking_scene()
    camera = H.add_eye_camera(built.armature)
    set_up_eye(built.armature, camera)
    target = add_target(built.armature, built.ball, "POINT")
    target.desired = (0.5, 0.5)
    built.armature.eye_servo.feedforward = feedforward
    built.scene.frame_set(built.scene.frame_start)
    return Tracking(built.scene, built.armature, camera, built.ball, built.outside_camera)


def bake_tracking(setup, feedforward):
    """Bake from rest with feed-forward off or on; the keyed error curves (norm, x, y)."""
    clear_bake(setup.armature, setup.frames)
    setup.armature.eye_servo.feedforward = feedforward
    bake(setup.armature, setup.frames)
    curves = keyed_error(setup.armature, (ERROR, ERROR + "_0_x", ERROR + "_1_y"))
    return {"frames": curves[ERROR][0], "norm": curves[ERROR][1],
            "x": curves[ERROR + "_0_x"][1], "y": curves[ERROR + "_1_y"][1]}


def tracking_figures(setup, no_ff, ff):
    """The measured figures of the two bakes (index i is frame frames[0] + i)."""
    settings = setup.armature.eye_servo
    dt = setup.scene.render.fps_base / setup.scene.render.fps
    start = setup.frames[0]
    still = BALL_STILL_UNTIL - start + 1                          # frames before the ball moves
    k = np.arange(still)
    expected = ff["norm"][0] * (1.0 - settings.gain * dt) ** k
    steady = slice(STEADY[0] - start, STEADY[1] - start + 1)
    return {
        "frames": len(ff["frames"]),
        "error_frame1": float(ff["norm"][0]),
        "error_frame40": float(ff["norm"][still - 1]),
        # |e_k / ((1 - gain dt)^k e_0) - 1| over the still part: 0 for an exact exponential
        "decay_deviation": float(np.max(np.abs(ff["norm"][:still] / expected - 1.0))),
        "steady_lag_no_ff": float(np.mean(no_ff["norm"][steady])),
        "steady_lag_ff": float(np.mean(ff["norm"][steady])),
        "max_moving_no_ff": float(np.max(no_ff["norm"][still:])),
        "max_moving_ff": float(np.max(ff["norm"][still:])),
    }


def tracking_error_png(path, no_ff, ff):
    """The paper's Figure 4: x and y image error against frame, without and with feed-forward."""
    folder = os.path.dirname(path)
    panels = []
    for name, curves in (("without feed-forward", no_ff), ("with feed-forward", ff)):
        panel = os.path.join(folder, "frames", f"error_{name.split()[0]}.png")
        os.makedirs(os.path.dirname(panel), exist_ok=True)
        line_plot_png(panel, [("x", curves["frames"], curves["x"], (30, 90, 200)),
                              ("y", curves["frames"], curves["y"], (30, 160, 60))],
                      title=f"image error, {name}", xlabel="frame", ylabel="error", size=(640, 300))
        panels.append(panel)
    return stack_png(panels, path)


def run_tracking(out):
    """Build, bake without then with feed-forward, save, plot, render; returns the figures."""
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    setup = build_tracking()
    no_ff = bake_tracking(setup, feedforward=False)
    ff = bake_tracking(setup, feedforward=True)
    figures = tracking_figures(setup, no_ff, ff)
    setup.scene.frame_set(setup.frames[0])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "tracking.blend")))
    tracking_error_png(os.path.join(out, "error.png"), no_ff, ff)
    render_strips(setup.scene, {"outside": setup.outside_camera, "eye": setup.camera}, TRACKING_SHOTS, out)
    setup.scene.frame_set(setup.frames[0])
    return figures


# ---------------------------------------------------------------- painting

@dataclass
class Painting:
    scene: object
    armature: object
    camera: object
    painting: object
    wall: object
    outside_camera: object
    desired: np.ndarray            # (4, 2) desired corners, view fractions, vertex order
    frames: tuple = PAINTING_FRAMES
    decorations: list = field(default_factory=list)


def painting_corners(painting):
    """The painting's four corners in world space (its mesh's vertices, in order)."""
    return [painting.matrix_world @ v.co for v in painting.data.vertices[:4]]


def seen_corners(scene, camera, painting):
    """(4, 2) view fractions of the painting's corners seen by ``camera`` (``world_to_camera_view``)."""
    return np.array([tuple(world_to_camera_view(scene, camera, p))[:2] for p in painting_corners(painting)])


def _add_painting(scene, frame_matrix, size):
    """Canvas (4 vertices: bottom-left, bottom-right, top-right, top-left seen from the front,
    normal +Z toward the viewer), a wooden frame and a little landscape, at ``frame_matrix``."""
    w, h = size
    canvas = _mesh(scene, "Painting", [(-w / 2, -h / 2, 0), (w / 2, -h / 2, 0), (w / 2, h / 2, 0), (-w / 2, h / 2, 0)],
                   [(0, 1, 2, 3)], CANVAS)
    canvas.matrix_world = frame_matrix
    decorations = []
    hill = [(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, -0.05 * h), (0.25 * w, 0.05 * h), (0.0, -0.02 * h),
            (-0.2 * w, 0.12 * h), (-w / 2, -0.08 * h)]
    decorations.append(_mesh(scene, "PaintingHill", [(x, y, 0.003) for x, y in hill], [range(len(hill))], HILL, canvas))
    sun = [(0.3 * w + 0.07 * math.cos(a), 0.28 * h + 0.07 * math.sin(a), 0.003)
           for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)]
    decorations.append(_mesh(scene, "PaintingSun", sun, [range(16)], SUN, canvas))
    t = 0.045                                                      # frame bar width
    for name, centre, extent in (("Bottom", (0, -(h + t) / 2, 0.01), (w + 2 * t, t, 0.03)),
                                 ("Top", (0, (h + t) / 2, 0.01), (w + 2 * t, t, 0.03)),
                                 ("Left", (-(w + t) / 2, 0, 0.01), (t, h, 0.03)),
                                 ("Right", ((w + t) / 2, 0, 0.01), (t, h, 0.03))):
        decorations.append(_box(scene, f"PaintingFrame{name}", centre, extent, WOOD, canvas))
    return canvas, decorations


def build_painting(pose=None, size=PAINTING_SIZE, fill=PAINTING_FILL):
    """The painting scene in the current scene (nothing baked).

    The humanoid (9 DoF) at rest looks along -Y; the painting hangs on a wall to its left,
    half outside its initial view. Where: the chain is posed to ``pose`` (in its limits, default
    ``PAINTING_POSE``), the painting placed facing the eye camera, on its optical axis, at
    the distance where its width covers ``fill`` of the image; the desired corners are its
    corners seen from there (``world_to_camera_view``: about (0.3, 0.3), (0.7, 0.3),
    (0.7, 0.7), (0.3, 0.7)); then the chain goes back to rest.
    """
    load_addon()
    scene = bpy.context.scene
    arm = H.build_humanoid(scene, chain="9DOF")
    camera = H.add_eye_camera(arm)
    outside = environment(scene, (-2.4, -1.6, 1.7), (0.3, -1.0, 1.25), PAINTING_FRAMES)
    pose = pose or PAINTING_POSE
    check_in_limits(pose)
    set_pose(arm, pose)
    m = camera.matrix_world.copy()
    right, up, forward = m.col[0].xyz.normalized(), m.col[1].xyz.normalized(), -m.col[2].xyz.normalized()
    data = camera.data
    distance = size[0] * data.lens / (fill * data.sensor_width)
    centre = m.translation + distance * forward
    placement = Matrix.Translation(centre) @ Matrix((right, up, -forward)).transposed().to_4x4()
    painting, decorations = _add_painting(scene, placement, size)
    wall = _mesh(scene, "Wall", [(-2.5, -centre.z, -0.03), (2.5, -centre.z, -0.03), (2.5, 3.0 - centre.z, -0.03),
                                 (-2.5, 3.0 - centre.z, -0.03)], [(0, 1, 2, 3)], WALL)
    wall.matrix_world = placement
    bpy.context.view_layer.update()
    desired = seen_corners(scene, camera, painting)
    rest_pose(arm)

    set_up_eye(arm, camera)
    target = add_target(arm, painting, "POLYGON")
    target.desired_corners = tuple(desired.ravel())
    arm.eye_servo.feedforward = True
    scene.frame_set(scene.frame_start)
    return Painting(scene, arm, camera, painting, wall, outside, desired, decorations=decorations)


def corner_error(setup, frame):
    """Largest |seen - desired| of the four corners at ``frame``, view fractions (world_to_camera_view)."""
    setup.scene.frame_set(frame)
    return float(np.max(np.abs(seen_corners(setup.scene, setup.camera, setup.painting) - setup.desired)))


def bake_painting(setup):
    """Bake from rest; the keyed error norm and the figures (corner errors in view fractions)."""
    clear_bake(setup.armature, setup.frames)
    bake(setup.armature, setup.frames)
    labels = [f"{axis}{i}" for i in range(4) for axis in "xy"]
    names = [f"{ERROR}_{row}_{label}" for row, label in enumerate(labels)]
    curves = keyed_error(setup.armature, [ERROR] + names)
    frames, norm = curves[ERROR]
    first, last = setup.frames
    # the eye view's largest corner error per frame, from the keyed (normalized) error
    intrinsics = addon_module("rig.targets").intrinsics_of(setup.camera, setup.scene)
    desired = intrinsics.normalized_from_view_fraction(setup.desired)
    rows = np.stack([curves[n][1] for n in names], axis=1).reshape(len(frames), 4, 2)
    fractions = np.stack([intrinsics.view_fraction_from_normalized(desired + r) for r in rows])
    per_frame = np.max(np.abs(fractions - setup.desired), axis=(1, 2))
    below = np.nonzero(per_frame < CORNER_TOLERANCE)[0]
    settled = next((i for i in below if np.all(per_frame[i:] < CORNER_TOLERANCE)), None)
    visible = [bool(np.all((s > 0) & (s < 1))) for s in fractions]
    figures = {
        "frames": len(frames),
        "rows": len(names),
        "error_frame1": float(norm[0]),
        "error_final": float(norm[-1]),
        "corner_error_frame1": corner_error(setup, first),
        "corner_error_max": corner_error(setup, last),
        "keyed_corner_error_final": float(per_frame[-1]),
        "converged_frame": int(frames[settled]) if settled is not None else None,
        "initially_visible_corners": int(np.sum((fractions[0] > 0).all(axis=1) & (fractions[0] < 1).all(axis=1))),
        "first_frame_all_visible": int(frames[visible.index(True)]) if True in visible else None,
    }
    curves["per_frame_corner_error"] = (frames, per_frame)
    setup.scene.frame_set(first)
    return figures, curves


def draw_squares(pixels, fractions, color=(255, 0, 0), half=3):
    """Small filled squares at view fractions (x right, y up) into an (h, w, 3) image."""
    h, w = pixels.shape[:2]
    for fx, fy in fractions:
        px, py = int(round(fx * w)), int(round((1.0 - fy) * h))
        pixels[max(0, py - half):min(h, py + half + 1), max(0, px - half):min(w, px + half + 1)] = color
    return pixels


def desired_marker(desired, label="eye"):
    """A ``render_strips`` ``draw``: the desired corners as red squares on the ``label`` frames."""
    def draw(frame_label, frame, pixels):
        if frame_label != label:
            return False
        draw_squares(pixels, desired)
        return True
    return draw


def painting_error_png(path, curves):
    """Image error against frame: the norm and the 8 rows (normalized units)."""
    frames, norm = curves[ERROR]
    series = [("norm", frames, norm, (200, 30, 30))]
    for row in range(8):
        name = next(n for n in curves if n.startswith(f"{ERROR}_{row}_"))
        label = name.split("_")[-1]
        blues = ((20, 50, 150), (40, 90, 200), (70, 130, 230), (110, 165, 250))
        greens = ((20, 100, 40), (40, 140, 60), (80, 175, 90), (125, 200, 125))
        color = (blues if label.startswith("x") else greens)[row // 2]
        series.append((label, frames, curves[name][1], color))
    return line_plot_png(path, series, title="painting: image error (4 corners)", xlabel="frame", ylabel="error")


def run_painting(out):
    """Build, bake, save, plot, render (desired corners in red in the eye view); the figures."""
    os.makedirs(out, exist_ok=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    setup = build_painting()
    figures, curves = bake_painting(setup)
    setup.scene.frame_set(setup.frames[0])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "painting.blend")))
    painting_error_png(os.path.join(out, "error.png"), curves)

    render_strips(setup.scene, {"outside": setup.outside_camera, "eye": setup.camera}, PAINTING_SHOTS, out,
                  desired_marker(setup.desired))
    setup.scene.frame_set(setup.frames[0])
    return figures


# ---------------------------------------------------------------- command line

def summary(name, figures):
    keys = {"tracking": ("error_frame1", "error_frame40", "decay_deviation", "steady_lag_no_ff", "steady_lag_ff"),
            "painting": ("corner_error_max", "corner_error_frame1", "converged_frame", "rows", "frames"),
            "approach": ("error_frame1", "error_end", "converged_frame", "walked_m", "lean_two_phase_deg",
                         "lean_direct_deg", "steps", "unreached", "planted_slip_mm", "ankle_target_error_mm"),
            "passive": ("frames", "pushes", "releases", "gaze_order", "dwell_error_max", "clip_identical"),
            "gaze_shift": ("settle_s", "paper_settle_s", "head_share_1s", "eye_in_head_1s_deg", "eye_leads",
                           "peak_eye_speed_dps", "torsion_deg", "binocular_vergence_end_deg",
                           "binocular_geometric_end_deg", "binocular_worst_miss"),
            "on_line": ("error_frame1", "off_line_max", "slide_along_line", "yaw_range_on_line_deg", "yaw_range_at_deg"),
            "pole": ("tilt_start_deg", "tilt_end_deg", "error_frame1", "error_end")}[name]
    parts = []
    for key in keys:
        value = figures[key]
        parts.append(f"{key}={value:.3g}" if isinstance(value, float) else f"{key}={value}")
    return f"scenario {name}: " + " ".join(parts)


def runner(name):
    """The ``run_*`` function of a scenario (the later experiments have modules of their own)."""
    if name == "approach":
        from sample_scenes.approach import run_approach
        return run_approach
    if name == "passive":
        from sample_scenes.passive import run_passive
        return run_passive
    if name == "gaze_shift":
        from sample_scenes.gaze_shift import run_gaze_shift
        return run_gaze_shift
    if name in ("on_line", "pole"):
        from sample_scenes import features
        return {"on_line": features.run_on_line, "pole": features.run_pole}[name]
    return {"tracking": run_tracking, "painting": run_painting}[name]


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    out = argv.pop(0) if argv and argv[0] not in SCENARIOS else os.path.join(ROOT, "out", "scenarios")
    names = argv or list(SCENARIOS)
    unknown = [n for n in names if n not in SCENARIOS]
    if unknown:
        print(f"unknown scenario(s) {', '.join(unknown)}; choose from {', '.join(SCENARIOS)}", file=sys.stderr)
        return 2
    load_addon()
    results = {}
    for name in names:
        folder = os.path.join(out, name)
        results[name] = runner(name)(folder)
        print(summary(name, results[name]), flush=True)
    print(f"scenarios: wrote {', '.join(names)} under {os.path.abspath(out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
