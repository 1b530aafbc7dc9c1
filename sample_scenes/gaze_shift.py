"""A gaze shift (issue 13) as a scene and its measure: a 40 degree horizontal shift to a static ball
2 m away, baked over 90 frames at 24 fps, on two rigs:

* humanoid: the sample 9-DoF humanoid (its ``eye`` bone is a joint of its own, +-30/40 degrees);
* rigify: Blender's human metarig with an ``eye`` bone added under ``spine.006`` between the eyes,
  Limit Rotation +-0.6 rad on its X and Z (its Y locked), chain from ``spine.001``;
* humanoid_eyes, rigify_eyes: the same with two eyes (Set Up Eye's Two Eyes): the humanoid built with
  ``eye.L``/``eye.R`` (6.6 cm apart), the metarig's own ``eye.L``/``eye.R`` (10.4 cm apart) limited
  as the one eye; a camera on each.

With two eyes the gaze is the mean of the two lines of sight, and the miss, the eye-in-head angle,
its speed and the torsion are the worse eye's.

``figures`` (``bench/motion.py`` prints them, ``tests/blender/test_human_gaze.py`` checks them):

* settle_s: first time after which the ball stays within 1 % of the image width of its desired
  place (the centre), measured with Blender's ``world_to_camera_view``;
* head_share_1s: the head's yaw (the eye bone's parent frame, with the trunk under it) over the final
  gaze yaw, at 1.0 s; eye_in_head_1s_deg: the angle between the eye's line of sight and the
  head's straight-ahead at 1.0 s;
* eye_leads: the eye-in-head angle reaches half the shift before the head does;
* peak_eye_in_head_deg, peak_eye_speed_dps: the largest eye-in-head angle and its fastest change
  between two frames (degrees per second);
* reversals: channel values that move back and forth by more than 1e-4 rad after settle_s;
* torsion_deg: the largest roll of the eye camera about its line of sight (the angle between the
  image's up and the world's up seen in the image plane).

``measure_vergence`` (two eyes): a ball straight ahead at a given distance; each eye's miss and the
angle between the two lines of sight (vergence) against the angle the eyes' centres make at the ball.

``run_gaze_shift`` is ``make scenarios``' gaze-shift scene; ``run_binocular`` its two-eyed part (a ball
coming from 1.5 m to 0.3 m in front of the humanoid with two eyes, each eye's view rendered).
"""

import math
import os

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Matrix, Vector

from sample_scenes.addon_loader import load_addon

FPS, FRAMES, SHIFT_DEG, DISTANCE = 24, 90, 40.0, 2.0
WITHIN = 0.01                 # of the image width
PLOTTED_S = 2.0               # the eye-head plot's time axis


def _ball(scene, location):
    mesh = bpy.data.meshes.new("Ball")
    ball = bpy.data.objects.new("Ball", mesh)
    scene.collection.objects.link(ball)
    ball.location = location
    return ball


def _humanoid(scene):
    from addon.sample.humanoid import add_eye_camera, build_humanoid
    armature = build_humanoid(scene, chain="9DOF")
    camera = add_eye_camera(armature, scene=scene)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="abdomen")
    armature.eye_servo.camera = camera
    return armature


def _humanoid_eyes(scene):
    from addon.sample.humanoid import build_humanoid
    armature = build_humanoid(scene, chain="9DOF", two_eyes=True)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.setup(eye_bone="head", root_bone="abdomen", two_eyes=True)
    return armature


def _limit_eye(bone):
    """An eye bone in XYZ Euler, its roll (Y) locked, Limit Rotation +-0.6 rad on X and Z."""
    bone.rotation_mode = "XYZ"
    bone.lock_rotation = (False, True, False)
    limit = bone.constraints.new("LIMIT_ROTATION")
    limit.owner_space = "LOCAL"
    for axis in "xz":
        setattr(limit, f"use_limit_{axis}", True)
        setattr(limit, f"min_{axis}", -0.6)
        setattr(limit, f"max_{axis}", 0.6)


def _metarig():
    import addon_utils
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    return bpy.context.active_object


def _rigify_eyes(scene):
    armature = _metarig()
    for name in ("eye.L", "eye.R"):
        _limit_eye(armature.pose.bones[name])
    bpy.ops.eye_servo.setup(two_eyes=True, root_bone="spine.001")
    return armature


def _rigify(scene):
    armature = _metarig()
    data = armature.data
    bpy.ops.object.mode_set(mode="EDIT")
    eye = data.edit_bones.new("eye")
    left, right = data.edit_bones["eye.L"].head, data.edit_bones["eye.R"].head
    eye.head = (left + right) / 2
    eye.tail = eye.head + Vector((0.0, -0.03, 0.0))
    eye.align_roll(Vector((0.0, 0.0, 1.0)))
    eye.parent = data.edit_bones["spine.006"]
    eye.use_deform = False
    bpy.ops.object.mode_set(mode="OBJECT")
    _limit_eye(armature.pose.bones["eye"])
    bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="spine.001")
    return armature


RIGS = {"humanoid": _humanoid, "rigify": _rigify, "humanoid_eyes": _humanoid_eyes, "rigify_eyes": _rigify_eyes}
#: the rigs with two eyes
TWO_EYED = ("humanoid_eyes", "rigify_eyes")


def _yaw(vector):
    return math.degrees(math.atan2(-vector[0], -vector[1]))      # 0 along -Y, positive toward -X... (left)


class GazeShiftScene:
    """A rig set up with a POINT target on a ball ``shift`` degrees to its side, DISTANCE from its eye."""

    def __init__(self, rig, style, shift=SHIFT_DEG, distance=DISTANCE):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        load_addon()
        scene = self.scene = bpy.context.scene
        scene.render.fps, scene.frame_start, scene.frame_end = FPS, 1, FRAMES
        scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
        armature = self.armature = RIGS[rig](scene)
        settings = armature.eye_servo
        settings.gaze_style = style
        bpy.context.view_layer.update()
        camera = self.camera = settings.camera
        self.cameras = [camera] + ([settings.right_camera] if settings.right_camera else [])
        start = np.array(camera.matrix_world)
        self.forward = -start[:3, 2] / np.linalg.norm(start[:3, 2])
        middle = np.mean([np.array(c.matrix_world)[:3, 3] for c in self.cameras], axis=0)    # between the eyes
        turn = np.array(Matrix.Rotation(math.radians(shift), 3, "Z"))
        ball = self.ball = _ball(scene, tuple(middle + distance * (turn @ self.forward)))
        ball.select_set(True)
        bpy.context.view_layer.objects.active = armature
        bpy.ops.eye_servo.target_add(kind="POINT")
        # the head: what the eye bone hangs from (with two eyes, the Eye Bone itself)
        self.head = settings.eye_bone if settings.right_camera else armature.data.bones[settings.eye_bone].parent.name
        head_rest = np.array(armature.matrix_world @ armature.pose.bones[self.head].matrix)[:3, :3]
        self.ahead_in_head = head_rest.T @ self.forward            # straight ahead, in the head's frame

    def bake(self):
        bpy.ops.eye_servo.bake(frame_start=1, frame_end=FRAMES)

    def series(self):
        """Per frame: time (s), gaze yaw, head yaw (degrees from the start), eye-in-head angle, the
        ball's miss (fraction of the image width), torsion (degrees); and the chain's channel values."""
        scene, armature, settings = self.scene, self.armature, self.armature.eye_servo
        rows, channels = [], []
        chain = _chain(settings, armature)
        for frame in range(1, FRAMES + 1):
            scene.frame_set(frame)
            head = np.array(armature.matrix_world @ armature.pose.bones[self.head].matrix)[:3, :3]
            ahead = head @ self.ahead_in_head
            sights, misses, torsions, in_head = [], [], [], []
            for camera in self.cameras:
                world = np.array(camera.matrix_world)
                sight = -world[:3, 2] / np.linalg.norm(world[:3, 2])
                view = world_to_camera_view(scene, camera, self.ball.location)
                misses.append(math.hypot(view.x - 0.5, (view.y - 0.5) * scene.render.resolution_y / scene.render.resolution_x))
                up_in_image = np.array([0.0, 0.0, 1.0]) - sight[2] * sight
                image_up = world[:3, 1] / np.linalg.norm(world[:3, 1])
                torsions.append(math.degrees(math.atan2(np.cross(up_in_image, image_up) @ sight, up_in_image @ image_up)))
                in_head.append(math.degrees(math.acos(np.clip(sight @ ahead / np.linalg.norm(ahead), -1, 1))))
                sights.append(sight)
            gaze = np.mean(sights, axis=0)
            rows.append(((frame - 1) / FPS, _yaw(gaze) - _yaw(self.forward), _yaw(ahead) - _yaw(self.forward),
                         max(in_head), max(misses), max(torsions, key=abs)))
            channels.append([v for b in armature.pose.bones if b.name in chain
                             for v in (tuple(b.rotation_quaternion) + tuple(b.rotation_euler))])
        scene.frame_set(1)
        return np.array(rows), np.array(channels)


def figures(rows, channels):
    """The figures of the module docstring from ``GazeShiftScene.series``."""
    t, gaze, head, eye, miss, torsion = rows.T
    outside = np.nonzero(miss > WITHIN)[0]
    settle = t[outside[-1] + 1] if outside.size and outside[-1] + 1 < len(t) else (0.0 if not outside.size else math.inf)
    one = int(round(1.0 * FPS))
    final = gaze[-1] if abs(gaze[-1]) > 1e-6 else 1.0
    half = SHIFT_DEG / 2
    eye_half = np.nonzero(eye >= half)[0]
    head_half = np.nonzero(np.abs(head) >= half)[0]
    eye_leads = bool(eye_half.size and (not head_half.size or eye_half[0] < head_half[0]))
    speeds = np.abs(np.diff(eye)) * FPS
    after = channels[t >= settle] if math.isfinite(settle) else channels[-1:]
    steps = np.diff(after, axis=0)
    reversals = int(np.sum((steps[1:] * steps[:-1] < 0) & (np.abs(steps[1:]) > 1e-4))) if len(steps) > 1 else 0
    return {"settle_s": float(settle), "head_share_1s": float(head[one] / final), "eye_in_head_1s_deg": float(eye[one]),
            "eye_leads": eye_leads, "peak_eye_in_head_deg": float(eye.max()), "peak_eye_speed_dps": float(speeds.max()),
            "reversals": reversals, "torsion_deg": float(np.abs(torsion).max()), "final_gaze_deg": float(gaze[-1])}


def vergence_now(cameras):
    """The angle (degrees) between the lines of sight of two cameras."""
    a, b = (-np.array(c.matrix_world)[:3, 2] for c in cameras)
    return math.degrees(math.acos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0)))


def measure_vergence(rig, distance, style="HUMAN"):
    """Two eyes on a ball straight ahead ``distance`` m away, baked: each eye's miss (fraction of the image
    width) at the end and at most over the last half second, the vergence (degrees) at the end and the
    vergence the eyes' centres make at the ball then (what fixating it takes)."""
    shift = GazeShiftScene(rig, style, shift=0.0, distance=distance)
    shift.bake()
    scene, cameras, ball = shift.scene, shift.cameras, shift.ball
    misses = []
    for frame in range(FRAMES - FPS // 2, FRAMES + 1):
        scene.frame_set(frame)
        view = [world_to_camera_view(scene, c, ball.location) for c in cameras]
        misses.append([math.hypot(v.x - 0.5, (v.y - 0.5) * scene.render.resolution_y / scene.render.resolution_x)
                       for v in view])
    to_ball = [np.array(ball.location) - np.array(c.matrix_world)[:3, 3] for c in cameras]
    geometric = math.degrees(math.acos(np.clip(to_ball[0] @ to_ball[1] / np.prod([np.linalg.norm(v) for v in to_ball]),
                                               -1.0, 1.0)))
    return {"miss_left": misses[-1][0], "miss_right": misses[-1][1], "worst_miss_last_half_s": float(np.max(misses)),
            "vergence_deg": vergence_now(cameras), "geometric_vergence_deg": geometric}


def measure_behind(rig, style):
    """A ball 180 degrees behind the eye: whether the bake was refused, the largest turn of any
    bone's own rotation between two frames (degrees), where the eye looks at the end (degrees
    off the ball) and, with two eyes, the largest vergence on the way (degrees: eyes that cross or
    splay would show it)."""
    shift = GazeShiftScene(rig, style, shift=180.0)
    try:
        refused = bpy.ops.eye_servo.bake(frame_start=1, frame_end=FRAMES) != {"FINISHED"}
    except RuntimeError:
        refused = True
    scene, armature, camera = shift.scene, shift.armature, shift.camera
    largest, previous, vergence = 0.0, None, 0.0
    for frame in range(1, FRAMES + 1):
        scene.frame_set(frame)
        if len(shift.cameras) == 2:
            vergence = max(vergence, vergence_now(shift.cameras))
        rotations = [np.array(b.matrix_basis.to_3x3()) for b in armature.pose.bones]
        if previous is not None:
            largest = max(largest, max(math.degrees(math.acos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)))
                                       for a, b in zip(previous, rotations)))
        previous = rotations
    world = np.array(camera.matrix_world)
    to_ball = np.array(shift.ball.location) - world[:3, 3]
    off = math.degrees(math.acos(np.clip(-world[:3, 2] @ to_ball / np.linalg.norm(to_ball), -1.0, 1.0)))
    result = {"refused": refused, "largest_bone_turn_deg": largest, "final_off_ball_deg": off}
    if len(shift.cameras) == 2:
        result["largest_vergence_deg"] = vergence
    return result


def measure(rig, style):
    """The figures of one bake of rig ``rig`` (``RIGS``) in gaze style ``style``."""
    shift = GazeShiftScene(rig, style)
    shift.bake()
    return figures(*shift.series())


def run_gaze_shift(out):
    """``make scenarios``' gaze shift: the sample humanoid baked in the human style (saved as a .blend),
    the classic eye-head plot (gaze, head and eye-in-head angles against time) of the human and the
    paper's styles, and the eye-view and outside strips; the human style's figures."""
    from sample_scenes.plot import line_plot_png
    os.makedirs(out, exist_ok=True)
    curves = {}
    for style in ("PAPER", "HUMAN"):
        shift = GazeShiftScene("humanoid", style)
        shift.bake()
        rows, channels = shift.series()
        curves[style] = (rows, figures(rows, channels))
    rows = curves["HUMAN"][0][: int(PLOTTED_S * FPS) + 1]
    paper = curves["PAPER"][0][: int(PLOTTED_S * FPS) + 1]
    series = [("gaze (human)", rows[:, 0], -rows[:, 1], (200, 30, 30)),
              ("head (human)", rows[:, 0], -rows[:, 2], (30, 90, 200)),
              ("eye in head (human)", rows[:, 0], rows[:, 3], (30, 160, 60)),
              ("gaze (paper)", paper[:, 0], -paper[:, 1], (240, 170, 170)),
              ("eye in head (paper)", paper[:, 0], paper[:, 3], (160, 220, 160))]
    line_plot_png(os.path.join(out, "gaze_shift.png"), series, title=f"a {SHIFT_DEG:g} degree gaze shift",
                  xlabel="time (s)", ylabel="degrees", size=(720, 400), ylim=(0.0, 1.6 * SHIFT_DEG))
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "gaze_shift.blend")))
    result = dict(curves["HUMAN"][1])
    result["paper_settle_s"] = curves["PAPER"][1]["settle_s"]
    result.update(run_binocular(out))
    return result


#: the two-eyed scene: the ball's distance from between the eyes at its first and its last key
NEAR_FROM_M, NEAR_TO_M, NEAR_FRAMES = 1.5, 0.3, 72
#: the frames of the eyes' strips
BINOCULAR_SHOTS = (1, 18, 36, 54, 72)


def run_binocular(out):
    """The humanoid with two eyes watching a ball come from NEAR_FROM_M to NEAR_TO_M in front of it (a
    little to its left, below the eyes), baked in the human style, with a box behind: the left and right
    eyes' views at BINOCULAR_SHOTS, one strip above the other (``binocular_eyes.png``): the ball stays
    centred in both while the box behind moves apart, the eyes converging. Saved as
    ``binocular.blend``; the figures: the vergence at the end and the angle the eyes' centres make at
    the ball then, and the worse eye's largest miss after the first half second."""
    from addon.sample import humanoid as H
    from sample_scenes.imaging import render_camera_png, strip_png
    from sample_scenes.scenarios import stack_png
    scene_shift = GazeShiftScene("humanoid_eyes", "HUMAN", shift=0.0, distance=NEAR_FROM_M)
    scene, ball, cameras = scene_shift.scene, scene_shift.ball, scene_shift.cameras
    H.add_sun_and_sky(scene)
    visible = H.add_ball(scene, "BallMesh", (0.0, 0.0, 0.0), radius=0.012)
    visible.parent = ball
    start = np.array(ball.location)
    toward = np.mean([np.array(c.matrix_world)[:3, 3] for c in cameras], axis=0)
    ahead = (start - toward) / np.linalg.norm(start - toward)
    aside = np.array([0.04, 0.0, -0.03])
    ball.location = tuple(toward + NEAR_FROM_M * ahead + aside)
    ball.keyframe_insert("location", frame=1)
    ball.location = tuple(toward + NEAR_TO_M * ahead + aside * NEAR_TO_M / NEAR_FROM_M)
    ball.keyframe_insert("location", frame=NEAR_FRAMES)
    box = H.add_ball(scene, "Behind", tuple(toward + 3.0 * ahead + np.array([0.0, 0.0, 0.2])), radius=0.25,
                     color=(0.1, 0.3, 0.9, 1.0))
    box.scale = (1.0, 1.0, 3.0)
    scene.frame_start, scene.frame_end = 1, NEAR_FRAMES
    bpy.ops.eye_servo.bake(frame_start=1, frame_end=NEAR_FRAMES)
    misses = []
    for frame in range(FPS // 2, NEAR_FRAMES + 1):
        scene.frame_set(frame)
        for camera in cameras:
            view = world_to_camera_view(scene, camera, ball.matrix_world.translation)
            misses.append(math.hypot(view.x - 0.5, (view.y - 0.5) * scene.render.resolution_y / scene.render.resolution_x))
    to_ball = [np.array(ball.matrix_world.translation) - np.array(c.matrix_world)[:3, 3] for c in cameras]
    geometric = math.degrees(math.acos(np.clip(to_ball[0] @ to_ball[1] / np.prod([np.linalg.norm(v) for v in to_ball]),
                                               -1.0, 1.0)))
    figures = {"binocular_vergence_end_deg": vergence_now(cameras), "binocular_geometric_end_deg": geometric,
               "binocular_worst_miss": float(max(misses))}
    folder = os.path.join(out, "frames")
    strips = []
    for side, camera in zip(("left", "right"), cameras):
        camera.data.clip_start = 0.005
        shots = []
        for frame in BINOCULAR_SHOTS:
            scene.frame_set(frame)
            shots.append(render_camera_png(scene, camera, os.path.join(folder, f"{side}_eye_{frame:03d}.png")))
        strips.append(strip_png(shots, os.path.join(out, f"{side}_eye_strip.png")))
    stack_png(strips, os.path.join(out, "binocular_eyes.png"))
    scene.frame_set(1)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(os.path.join(out, "binocular.blend")))
    return figures


def _chain(settings, armature):
    names = [settings.camera.parent_bone, settings.right_camera.parent_bone] if settings.right_camera else []
    bone = armature.data.bones[settings.eye_bone]
    while bone is not None:
        names.append(bone.name)
        if bone.name == settings.root_bone:
            break
        bone = bone.parent
    return set(names)
