"""Benchmark of how a gaze shift moves (issue 13; not a test): prints the figures of a 40 degree
horizontal shift to a static ball 2 m away, baked over 90 frames at 24 fps, on two rigs:

* humanoid: the sample 9-DoF humanoid (its ``eye`` bone is a joint of its own, +-30/40 degrees);
* rigify: Blender's human metarig with an ``eye`` bone added under ``spine.006`` between the eyes,
  Limit Rotation +-0.6 rad on its X and Z (its Y locked), chain from ``spine.001``.

For each rig and each gaze style (``Object.eye_servo.gaze_style``: HUMAN, the default, and PAPER,
the paper's plain law) one line:

    motion rig=humanoid style=HUMAN settle_s=... head_share_1s=... eye_in_head_1s_deg=...
        eye_leads=... peak_eye_in_head_deg=... peak_eye_speed_dps=... reversals=... torsion_deg=...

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

    .venv/bin/python bench/motion.py [--rigs=humanoid,rigify] [--styles=HUMAN,PAPER]
"""

import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from bpy_extras.object_utils import world_to_camera_view  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402

from sample_scenes.addon_loader import load_addon  # noqa: E402

FPS, FRAMES, SHIFT_DEG, DISTANCE = 24, 90, 40.0, 2.0
WITHIN = 0.01                 # of the image width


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


def _rigify(scene):
    import addon_utils
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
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
    bone = armature.pose.bones["eye"]
    bone.rotation_mode = "XYZ"
    bone.lock_rotation = (False, True, False)
    limit = bone.constraints.new("LIMIT_ROTATION")
    limit.owner_space = "LOCAL"
    for axis in "xz":
        setattr(limit, f"use_limit_{axis}", True)
        setattr(limit, f"min_{axis}", -0.6)
        setattr(limit, f"max_{axis}", 0.6)
    bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="spine.001")
    return armature


RIGS = {"humanoid": _humanoid, "rigify": _rigify}


def _yaw(vector):
    return math.degrees(math.atan2(-vector[0], -vector[1]))      # 0 along -Y, positive toward -X... (left)


def measure(rig, style):
    """The figures of one bake (see the module docstring)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_addon()
    scene = bpy.context.scene
    scene.render.fps, scene.frame_start, scene.frame_end = FPS, 1, FRAMES
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    armature = RIGS[rig](scene)
    settings = armature.eye_servo
    if hasattr(settings, "gaze_style"):
        settings.gaze_style = style
    elif style != "PAPER":
        return None
    bpy.context.view_layer.update()
    camera = settings.camera
    start = np.array(camera.matrix_world)
    forward = -start[:3, 2] / np.linalg.norm(start[:3, 2])
    turn = np.array(Matrix.Rotation(math.radians(SHIFT_DEG), 3, "Z"))
    ball = _ball(scene, tuple(start[:3, 3] + DISTANCE * (turn @ forward)))
    ball.select_set(True)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.eye_servo.target_add(kind="POINT")
    head_name = armature.data.bones[settings.eye_bone].parent.name
    head_rest = np.array(armature.matrix_world @ armature.pose.bones[head_name].matrix)[:3, :3]
    eye_in_head_rest = head_rest.T @ forward                 # straight ahead, in the head's frame
    bpy.ops.eye_servo.bake(frame_start=1, frame_end=FRAMES)
    rows = []
    channels = []
    for frame in range(1, FRAMES + 1):
        scene.frame_set(frame)
        world = np.array(camera.matrix_world)
        sight = -world[:3, 2] / np.linalg.norm(world[:3, 2])
        head = np.array(armature.matrix_world @ armature.pose.bones[head_name].matrix)[:3, :3]
        ahead = head @ eye_in_head_rest
        view = world_to_camera_view(scene, camera, ball.location)
        miss = math.hypot(view.x - 0.5, (view.y - 0.5) * 1080 / 1920)
        up_in_image = np.array([0.0, 0.0, 1.0]) - sight[2] * sight
        image_up = world[:3, 1] / np.linalg.norm(world[:3, 1])
        torsion = math.degrees(math.atan2(np.cross(up_in_image, image_up) @ sight, up_in_image @ image_up))
        eye_in_head = math.degrees(math.acos(np.clip(sight @ ahead / np.linalg.norm(ahead), -1, 1)))
        rows.append((frame, _yaw(sight) - _yaw(forward), _yaw(ahead) - _yaw(forward), eye_in_head, miss, torsion))
        channels.append([v for b in armature.pose.bones if b.name in _chain(settings, armature)
                         for v in (tuple(b.rotation_quaternion) + tuple(b.rotation_euler))])
    rows = np.array(rows)
    t = (rows[:, 0] - 1) / FPS
    gaze, head, eye, miss, torsion = rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5]
    outside = np.nonzero(miss > WITHIN)[0]
    settle = t[outside[-1] + 1] if outside.size and outside[-1] + 1 < len(t) else (0.0 if not outside.size else math.inf)
    one = int(round(1.0 * FPS))
    final = gaze[-1] if abs(gaze[-1]) > 1e-6 else 1.0
    half = SHIFT_DEG / 2
    eye_half = np.nonzero(eye >= half)[0]
    head_half = np.nonzero(np.abs(head) >= half)[0]
    eye_leads = bool(eye_half.size and (not head_half.size or eye_half[0] < head_half[0]))
    speeds = np.abs(np.diff(eye)) * FPS
    channels = np.array(channels)
    after = channels[t >= settle] if math.isfinite(settle) else channels[-1:]
    steps = np.diff(after, axis=0)
    reversals = int(np.sum((steps[1:] * steps[:-1] < 0) & (np.abs(steps[1:]) > 1e-4))) if len(steps) > 1 else 0
    return {"settle_s": settle, "head_share_1s": head[one] / final, "eye_in_head_1s_deg": eye[one],
            "eye_leads": eye_leads, "peak_eye_in_head_deg": eye.max(), "peak_eye_speed_dps": speeds.max(),
            "reversals": reversals, "torsion_deg": np.abs(torsion).max(), "final_gaze_deg": gaze[-1]}


def _chain(settings, armature):
    names, bone = [], armature.data.bones[settings.eye_bone]
    while bone is not None:
        names.append(bone.name)
        if bone.name == settings.root_bone:
            break
        bone = bone.parent
    return set(names)


def main(argv):
    rigs, styles = list(RIGS), ["HUMAN", "PAPER"]
    for arg in argv:
        if arg.startswith("--rigs="):
            rigs = arg.split("=", 1)[1].split(",")
        elif arg.startswith("--styles="):
            styles = arg.split("=", 1)[1].split(",")
    print(f"# Blender {bpy.app.version_string}; {SHIFT_DEG:g} deg shift, ball {DISTANCE:g} m, {FRAMES} frames at {FPS} fps")
    try:
        for rig in rigs:
            for style in styles:
                figures = measure(rig, style)
                if figures is None:
                    print(f"motion rig={rig} style={style} unavailable (no gaze_style setting)")
                    continue
                text = " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in figures.items())
                print(f"motion rig={rig} style={style} {text}", flush=True)
    finally:
        import addon_utils
        addon_utils.disable("rigify", default_set=True)


if __name__ == "__main__":
    main(sys.argv[1:])
