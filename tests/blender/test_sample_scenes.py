"""The sample scenes: the scripted humanoid, the eye camera, the ball scene, renders and plots."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Euler, Quaternion, Vector

from sample_scenes import humanoid as H
from sample_scenes.imaging import read_png, render_camera_png, strip_png
from sample_scenes.plot import line_plot_png, read_png_size, write_png

DOF = {"5DOF": 5, "9DOF": 9, "12DOF": 12}
FREE_ROTATION = {
    "5DOF": {"neck": "xyz", "eye": "xz"},
    "9DOF": {"abdomen": "xyz", "spine": "x", "neck": "xyz", "eye": "xz"},
    "12DOF": {"abdomen": "xyz", "spine": "x", "neck": "xyz", "eye": "xz"},
}
LIMITS = {  # degrees
    "abdomen": {"x": (-30, 45), "y": (-35, 35), "z": (-30, 30)},
    "spine": {"x": (-20, 30)},
    "neck": {"x": (-40, 50), "y": (-70, 70), "z": (-35, 35)},
    "eye": {"x": (-30, 30), "z": (-40, 40)},
}


def close(a, b, tol=1e-5):
    return (Vector(a) - Vector(b)).length < tol


def red_pixels(img):
    r, g, b = (img[:, :, i].astype(int) for i in range(3))
    return (r > 60) & (r > 2 * g + 25) & (r > 2 * b + 25)


@pytest.mark.parametrize("chain", ["5DOF", "9DOF", "12DOF"])
def test_bones_locks_and_dof(empty_scene, chain):
    arm = H.build_humanoid(empty_scene, chain=chain)
    assert arm.type == "ARMATURE" and arm.name == "Humanoid"
    names = {b.name for b in arm.data.bones}
    assert names == set(H.CHAIN_BONES) | set(H.BODY_BONES)
    parents = {b.name: b.parent.name if b.parent else None for b in arm.data.bones}
    assert [parents[b] for b in H.CHAIN_BONES] == [None, "root", "abdomen", "spine", "neck", "head"]
    assert parents["thigh.L"] == parents["thigh.R"] == "root"
    assert parents["upper_arm.L"] == parents["upper_arm.R"] == "spine"
    assert parents["shin.L"] == "thigh.L" and parents["forearm.R"] == "upper_arm.R"

    unlocked = 0
    for bone in H.CHAIN_BONES:
        pb = arm.pose.bones[bone]
        assert pb.rotation_mode == ("QUATERNION" if bone == "neck" else "XYZ")
        free = FREE_ROTATION[chain].get(bone, "")
        assert tuple(pb.lock_rotation) == tuple(ax not in free for ax in "xyz"), bone
        root_moves = bone == "root" and chain == "12DOF"
        assert tuple(pb.lock_location) == (not root_moves,) * 3, bone
        unlocked += sum(not v for v in pb.lock_rotation) + sum(not v for v in pb.lock_location)
    assert unlocked == DOF[chain]
    assert len(H.free_axes(arm)) == DOF[chain]
    assert tuple(arm.pose.bones["spine"].lock_rotation) == ((True,) * 3 if chain == "5DOF"
                                                           else (False, True, True))
    assert tuple(arm.pose.bones["eye"].lock_rotation) == (False, True, False)


@pytest.mark.parametrize("chain", ["5DOF", "9DOF", "12DOF"])
def test_limit_constraints(empty_scene, chain):
    arm = H.build_humanoid(empty_scene, chain=chain)
    for bone in H.CHAIN_BONES:
        pb = arm.pose.bones[bone]
        limits = [c for c in pb.constraints if c.type == "LIMIT_ROTATION"]
        free = FREE_ROTATION[chain].get(bone, "")
        if not free:
            assert not limits, bone
            continue
        (c,) = limits
        assert c.owner_space == "LOCAL" and c.euler_order == "XYZ"
        for ax in "xyz":
            assert getattr(c, f"use_limit_{ax}")
            lo, hi = LIMITS[bone][ax] if ax in free else (0.0, 0.0)
            assert getattr(c, f"min_{ax}") == pytest.approx(math.radians(lo), abs=1e-6), (bone, ax)
            assert getattr(c, f"max_{ax}") == pytest.approx(math.radians(hi), abs=1e-6), (bone, ax)
    locs = [c for c in arm.pose.bones["root"].constraints if c.type == "LIMIT_LOCATION"]
    if chain != "12DOF":
        assert not locs
        return
    (c,) = locs
    assert c.owner_space == "LOCAL"
    for ax, (lo, hi) in zip("xyz", [(-5, 5), (-5, 5), (0, 0)]):
        assert getattr(c, f"use_min_{ax}") and getattr(c, f"use_max_{ax}")
        assert (getattr(c, f"min_{ax}"), getattr(c, f"max_{ax}")) == pytest.approx((lo, hi))
    # root's local frame is the world frame: its X/Y location channels slide along the ground
    pb = arm.pose.bones["root"]
    pb.location = (1.0, 2.0, 0.0)
    bpy.context.view_layer.update()
    assert close(pb.matrix.translation, (1.0, 2.0, 0.95))
    pb.location = (7.0, 0.0, 0.3)          # the constraint clamps the evaluated pose
    bpy.context.view_layer.update()
    assert close(pb.matrix.translation, (5.0, 0.0, 0.95))


def test_rest_axes_and_proportions(empty_scene):
    arm = H.build_humanoid(empty_scene)
    bones = arm.data.bones
    assert bones["root"].matrix_local.to_3x3().is_orthogonal
    assert all(close(bones["root"].matrix_local.col[i][:3], v)
               for i, v in enumerate([(1, 0, 0), (0, 1, 0), (0, 0, 1)]))
    for name in ("abdomen", "spine", "neck", "head"):
        m = bones[name].matrix_local
        assert close(m.col[0][:3], (1, 0, 0)) and close(m.col[1][:3], (0, 0, 1)), name
        assert close(m.col[2][:3], (0, -1, 0)), name
    eye = bones["eye"]
    assert close(eye.matrix_local.col[1][:3], (0, -1, 0)) and close(eye.matrix_local.col[2][:3], (0, 0, 1))
    assert 1.6 < eye.head_local.z < 1.7
    # eye pitch: +X looks up; eye yaw: +Z looks to the character's left (world +X)
    pb = arm.pose.bones["eye"]
    pb.rotation_euler = (0.3, 0, 0)
    bpy.context.view_layer.update()
    assert pb.matrix.col[1].z > 0.25
    pb.rotation_euler = (0, 0, 0.3)
    bpy.context.view_layer.update()
    assert pb.matrix.col[1].x > 0.25
    tops = [max((o.matrix_world @ Vector(c)).z for c in o.bound_box) for o in empty_scene.objects
            if o.type == "MESH"]
    assert max(tops) == pytest.approx(1.75, abs=0.03)
    head = bpy.data.objects["Humanoid.head"]
    front = min((head.matrix_world @ v.co).y for v in head.data.vertices)
    assert front < -0.09                                     # the face looks toward -Y


def test_body_meshes_follow_bones(empty_scene):
    arm = H.build_humanoid(empty_scene, location=(1.0, 2.0, 0.0))
    bpy.context.view_layer.update()
    for bone in (set(H.CHAIN_BONES) | set(H.BODY_BONES)) - {"eye"}:
        obj = bpy.data.objects[f"Humanoid.{bone}"]
        assert obj.type == "MESH" and obj.parent == arm
        assert obj.parent_type == "BONE" and obj.parent_bone == bone
        assert obj.active_material is not None and len(obj.data.polygons) > 0
        # modelled in armature space: at rest the object's frame is the armature's
        assert np.allclose(np.array(obj.matrix_world), np.array(arm.matrix_world), atol=1e-5)
    eyes = bpy.data.objects["Humanoid.eye_discs"]
    assert eyes.parent_bone == "head" and max(eyes.active_material.diffuse_color[:3]) < 0.1
    skin = bpy.data.objects["Humanoid.head"].active_material.diffuse_color
    assert skin[0] > skin[1] > skin[2] > 0.3
    # posing the abdomen carries the head mesh with it, rigidly with the head bone
    head = bpy.data.objects["Humanoid.head"]
    vertex = head.data.vertices[0].co.copy()
    rest_pb = arm.matrix_world @ arm.pose.bones["head"].matrix
    rest_local = rest_pb.inverted() @ head.matrix_world @ vertex
    arm.pose.bones["abdomen"].rotation_euler = (0.5, 0.2, -0.1)
    bpy.context.view_layer.update()
    posed_pb = arm.matrix_world @ arm.pose.bones["head"].matrix
    assert (head.matrix_world @ vertex - rest_pb @ rest_local).length > 0.2
    assert close(head.matrix_world @ vertex, posed_pb @ rest_local, 1e-5)
    assert not [o for o in empty_scene.objects if o.type == "CAMERA"]


@pytest.mark.parametrize("chain", ["5DOF", "9DOF", "12DOF"])
def test_eye_camera_orientation(empty_scene, chain):
    arm = H.build_humanoid(empty_scene, chain=chain, location=(0.5, -0.2, 0.0))
    cam = H.add_eye_camera(arm)
    assert cam.name == "EyeCamera" and cam.type == "CAMERA"
    assert cam.parent == arm and cam.parent_type == "BONE" and cam.parent_bone == "eye"
    assert cam.data.lens == pytest.approx(35.0) and cam.data.clip_start == pytest.approx(0.01)
    poses = [{}, {"abdomen": Euler((0.3, -0.2, 0.1)), "spine": Euler((0.2, 0, 0)),
                  "neck": Quaternion((0.9, 0.2, -0.3, 0.1)).normalized(), "eye": Euler((-0.4, 0, 0.5))},
             {"neck": Euler((-0.5, 0.9, 0.3)).to_quaternion(), "eye": Euler((0.5, 0, -0.6)),
              "root": Vector((0.4, -1.2, 0.0))}]
    for pose in poses:
        for bone, value in pose.items():
            pb = arm.pose.bones[bone]
            if isinstance(value, Vector):
                pb.location = value
            elif pb.rotation_mode == "QUATERNION":
                pb.rotation_quaternion = value
            else:
                pb.rotation_euler = value
        bpy.context.view_layer.update()
        bone = arm.matrix_world @ arm.pose.bones["eye"].matrix
        m = cam.matrix_world
        assert close(-m.col[2].xyz, bone.col[1].xyz), pose
        assert close(m.col[1].xyz, bone.col[2].xyz), pose
        assert close(m.col[0].xyz, bone.col[0].xyz), pose
        assert close(m.translation, bone.translation), pose          # at the eye bone's head
        assert close(m.translation, arm.matrix_world @ arm.pose.bones["eye"].head), pose
    # at rest the eye looks straight ahead (-Y), image up = world up
    for pb in arm.pose.bones:
        pb.location, pb.rotation_euler, pb.rotation_quaternion = (0, 0, 0), (0, 0, 0), (1, 0, 0, 0)
    bpy.context.view_layer.update()
    assert close(-cam.matrix_world.col[2].xyz, (0, -1, 0)) and close(cam.matrix_world.col[1].xyz, (0, 0, 1))


def test_ball(empty_scene):
    ball = H.add_ball(empty_scene, "B", location=(1, 2, 3), radius=0.25, color=(0, 1, 0, 1))
    assert ball.name == "B" and tuple(ball.scale) == (1, 1, 1) and close(ball.location, (1, 2, 3))
    radii = [v.co.length for v in ball.data.vertices]
    assert min(radii) == pytest.approx(0.25, abs=1e-5) and max(radii) == pytest.approx(0.25, abs=1e-5)
    assert tuple(ball.active_material.diffuse_color) == pytest.approx((0, 1, 0, 1))
    red = H.add_ball(empty_scene)
    assert tuple(red.active_material.diffuse_color) == pytest.approx((1, 0, 0, 1))
    H.animate_ball(ball, [(1, (0, 0, 0)), (11, (1, 2, 3))])
    empty_scene.frame_set(6)
    assert close(ball.location, (0.5, 1.0, 1.5))


def test_tracking_scene(empty_scene):
    ts = H.build_tracking_scene()
    scene = ts.scene
    assert scene.render.engine == "BLENDER_WORKBENCH"
    assert (scene.frame_start, scene.frame_end, scene.render.fps) == (1, 120, 30)
    assert (scene.render.resolution_x, scene.render.resolution_y) == (320, 240)
    assert ts.outside_camera.name == "OutsideCamera" and scene.camera == ts.outside_camera
    assert ts.sun.data.type == "SUN" and scene.world is not None
    assert ts.armature.get("eye_servo_chain") == "9DOF" and len(H.free_axes(ts.armature)) == 9
    assert ts.ball.name == "Ball"
    eye = ts.armature.matrix_world @ ts.armature.pose.bones["eye"].head
    path = []
    for frame in range(1, 121):
        scene.frame_set(frame)
        path.append(ts.ball.matrix_world.translation.copy())
    start = path[0]
    assert (start - eye).length == pytest.approx(1.5, abs=0.05)
    assert 0.03 < math.hypot(start.x - eye.x, start.z - eye.z) < 0.3          # slightly off-centre
    assert all(close(p, start) for p in path[:40])                          # still 1..40
    steps = [(path[i + 1] - path[i]) for i in range(39, 119)]               # frames 40 -> 120
    assert all(close(s, steps[0], 1e-5) for s in steps) and steps[0].length > 1e-3
    assert steps[0].x > 0 and steps[0].z > 0                                 # sideways and up
    # the outside camera sees the humanoid's head and the ball
    from bpy_extras.object_utils import world_to_camera_view
    for frame in (1, 120):
        scene.frame_set(frame)
        for p in (eye, ts.ball.matrix_world.translation, ts.armature.matrix_world.translation):
            u, v, z = world_to_camera_view(scene, ts.outside_camera, p)
            assert 0.05 < u < 0.95 and 0.02 < v < 0.98 and z > 0, (frame, p)


def test_render_through_the_eye(empty_scene, tmp_path):
    ts = H.build_tracking_scene()
    cam = H.add_eye_camera(ts.armature)
    scene = ts.scene
    scene.render.resolution_percentage = 50
    before = (scene.camera, scene.render.engine, scene.render.filepath, scene.render.resolution_x,
              scene.render.resolution_percentage, scene.render.image_settings.file_format)
    path = render_camera_png(scene, cam, str(tmp_path / "eye.png"), resolution=(320, 240))
    assert (scene.camera, scene.render.engine, scene.render.filepath, scene.render.resolution_x,
            scene.render.resolution_percentage, scene.render.image_settings.file_format) == before
    assert read_png_size(path) == (320, 240)
    img = read_png(path)
    assert img.shape[:2] == (240, 320)
    red = red_pixels(img)
    assert red.sum() > 400                       # ball of radius ~20 px: ~1250 px
    ys, xs = np.nonzero(red)
    assert 80 < xs.mean() < 240 and 60 < ys.mean() < 180
    assert xs.mean() < 160                       # ball at world +X = the character's left = image left
    assert not red[:, 200:].any()
    # the decoder agrees with Blender's own loader
    loaded = bpy.data.images.load(path)
    pixels = np.empty(len(loaded.pixels), np.float32)
    loaded.pixels.foreach_get(pixels)
    ours = np.round(pixels.reshape(240, 320, -1)[::-1, :, :3] * 255).astype(int)
    assert np.array_equal(ours, img[:, :, :3])
    # the outside view: ball and humanoid (skin) visible; then a strip of the two
    outside = render_camera_png(scene, ts.outside_camera, str(tmp_path / "outside.png"))
    out = read_png(outside)
    assert red_pixels(out).sum() > 50
    skin = (out[:, :, 0] > out[:, :, 1]) & (out[:, :, 1] > out[:, :, 2]) & (out[:, :, 0] > 80) & ~red_pixels(out)
    assert skin.sum() > 300
    strip = strip_png([outside, path, outside], str(tmp_path / "strip.png"))
    assert read_png_size(strip) == (960, 240)
    joined = read_png(strip)
    assert np.array_equal(joined[:, 320:640], img[:, :, :3])


def test_strip_rejects_mixed_sizes(tmp_path):
    a = write_png(str(tmp_path / "a.png"), np.zeros((10, 20, 3), np.uint8))
    b = write_png(str(tmp_path / "b.png"), np.zeros((10, 30, 4), np.uint8))
    c = write_png(str(tmp_path / "c.png"), np.full((10, 30, 4), 200, np.uint8))
    assert read_png_size(strip_png([b, c], str(tmp_path / "bc.png"))) == (60, 10)
    with pytest.raises(ValueError):
        strip_png([a, b], str(tmp_path / "ab.png"))


def test_line_plot(tmp_path):
    frames = np.arange(1, 121)
    ex = 0.2 * np.exp(-frames / 15.0) - 0.05 * (frames > 40)
    ey = -0.1 * np.exp(-frames / 10.0)
    path = line_plot_png(str(tmp_path / "error.png"),
                         [("error x", frames, ex, (220, 30, 30)), ("error y", frames, ey, (30, 60, 220))],
                         title="Image error", ylabel="error")
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert read_png_size(path) == (640, 360)
    img = read_png(path)
    assert img.shape == (360, 640, 3) and (img < 255).any()
    assert ((img[:, :, 0] > 180) & (img[:, :, 1] < 80) & (img[:, :, 2] < 80)).sum() > 200
    assert ((img[:, :, 2] > 180) & (img[:, :, 0] < 80)).sum() > 200
    dark = (img.sum(axis=2) < 150).sum()
    assert dark > 1000                           # axes, ticks, labels, title (matplotlib draws them)
    small = line_plot_png(str(tmp_path / "small.png"), [("", [0, 1], [5, 5], (0, 0, 0))], size=(200, 100))
    assert read_png_size(small) == (200, 100)
    nan = line_plot_png(str(tmp_path / "nan.png"), [("a", [0, 1, 2, 3], [1, np.nan, 2, 1e-5], (0, 0, 0))])
    assert read_png_size(nan) == (640, 360)


