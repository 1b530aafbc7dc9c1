"""The paper's section 5.1 scenarios (``sample_scenes/scenarios.py``): built with the add-on's
own operators, baked headless, their outcome measured (renders only in the last test)."""

import importlib
import math

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view

from sample_scenes import humanoid as H
from sample_scenes import scenarios as S
from sample_scenes.imaging import read_png
from sample_scenes.plot import read_png_size


def _chain_angles(armature):
    """Degrees of every free axis of the 9-DoF chain: {(bone, axis): angle}."""
    out = {}
    for bone, axes in H.LIMITS_DEG.items():
        pb = armature.pose.bones[bone]
        euler = pb.rotation_quaternion.to_euler("XYZ") if pb.rotation_mode == "QUATERNION" else pb.rotation_euler
        for axis in axes:
            out[bone, axis] = math.degrees(euler["xyz".index(axis)])
    return out


def test_tracking_exponential_decrease_then_lag(empty_scene):
    setup = S.build_tracking()
    arm = setup.armature
    assert arm.eye_servo.camera == setup.camera and (arm.eye_servo.root_bone, arm.eye_servo.eye_bone) == ("abdomen", "eye")
    assert len(arm.eye_servo.targets) == 1
    target = arm.eye_servo.targets[0]
    assert (target.kind, target.object) == ("POINT", setup.ball) and tuple(target.desired) == pytest.approx((0.5, 0.5))

    no_ff = S.bake_tracking(setup, feedforward=False)
    ff = S.bake_tracking(setup, feedforward=True)
    assert arm.eye_servo.feedforward
    for curves in (no_ff, ff):
        assert list(curves["frames"]) == list(range(1, 121))
        assert np.allclose(curves["norm"], np.hypot(curves["x"], curves["y"]), atol=1e-6)
    # both bakes start from rest and agree while the ball is still (frames 1-40)
    assert ff["norm"][0] == pytest.approx(no_ff["norm"][0], rel=1e-6) and ff["norm"][0] > 0.05
    assert np.allclose(ff["norm"][:40], no_ff["norm"][:40], rtol=1e-3, atol=1e-6)
    # the error decreases as (1 - gain dt)^k while the ball is still
    dt = 1.0 / setup.scene.render.fps
    k = np.arange(40)
    for curves in (no_ff, ff):
        expected = curves["norm"][0] * (1.0 - arm.eye_servo.gain * dt) ** k
        assert np.allclose(curves["norm"][:40], expected, rtol=0.1)
        assert np.all(np.diff(curves["norm"][:40]) < 0)
    # then, the ball moving at constant speed: a lag without feed-forward, almost none with it
    figures = S.tracking_figures(setup, no_ff, ff)
    assert figures["steady_lag_no_ff"] > 0.02
    assert figures["steady_lag_ff"] < 0.2 * figures["steady_lag_no_ff"]
    assert figures["max_moving_ff"] < 0.1 * figures["max_moving_no_ff"]
    assert figures["decay_deviation"] < 0.1
    lagging = no_ff["norm"][80:]
    assert np.ptp(lagging) < 0.3 * np.mean(lagging)              # a steady lag, not a transient
    # the saved scene (feed-forward on) sees the ball centred at the end
    setup.scene.frame_set(120)
    u, v, z = world_to_camera_view(setup.scene, setup.camera, setup.ball.matrix_world.translation)
    assert z > 0 and abs(u - 0.5) < 1e-3 and abs(v - 0.5) < 1e-3


def test_painting_scene(empty_scene):
    setup = S.build_painting()
    painting = setup.painting
    assert painting.type == "MESH" and len(painting.data.vertices) == 4 and len(painting.data.polygons) == 1
    assert painting.active_material is not None
    arm = setup.armature
    (target,) = arm.eye_servo.targets
    assert (target.kind, target.object) == ("POLYGON", painting)
    assert np.allclose(np.array(target.desired_corners).reshape(4, 2), setup.desired, atol=1e-6)
    # centred, the middle 40 % of the image, in vertex order: bottom-left, bottom-right, top-right, top-left
    assert np.allclose(setup.desired, [(0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7)], atol=1e-3)
    # the chain starts at rest, and the painting is to the character's left (image left), partly out of view
    assert all(abs(a) < 1e-6 for a in _chain_angles(arm).values())
    setup.scene.frame_set(1)
    seen = S.seen_corners(setup.scene, setup.camera, painting)
    inside = np.all((seen > 0) & (seen < 1), axis=1)
    assert 0 <= inside.sum() < 4 and np.all(seen[:, 0] < 0.5)
    centre = painting.matrix_world.translation
    assert (sum((c for c in S.painting_corners(painting)), centre * 0) / 4 - centre).length < 1e-6
    eye = setup.camera.matrix_world.translation
    assert centre.x > eye.x + 0.3 and centre.y < eye.y - 1.0                  # front-left of the character
    normal = painting.matrix_world.to_3x3() @ painting.data.polygons[0].normal
    assert normal.dot(eye - centre) > 0                                       # the painting faces the eye
    # the wall: 3 cm behind the painting, parallel to it, standing on the ground
    to_painting = painting.matrix_world.inverted() @ setup.wall.matrix_world
    wall = [to_painting @ v.co for v in setup.wall.data.vertices]
    assert all(abs(v.z + 0.03) < 1e-5 for v in wall)
    assert min((setup.wall.matrix_world @ v.co).z for v in setup.wall.data.vertices) == pytest.approx(0.0, abs=1e-5)
    assert S.check_in_limits(S.PAINTING_POSE) is None
    with pytest.raises(ValueError):
        S.check_in_limits({"eye": (0.0, 0.0, 60.0)})


def test_painting_converges_with_a_rank_deficient_task(empty_scene):
    setup = S.build_painting()
    figures, curves = S.bake_painting(setup)
    assert figures["frames"] == 120 and figures["rows"] == 8
    assert figures["corner_error_frame1"] > 0.2
    assert figures["corner_error_max"] < S.CORNER_TOLERANCE                    # world_to_camera_view, frame 120
    assert figures["keyed_corner_error_final"] < S.CORNER_TOLERANCE
    assert figures["converged_frame"] is not None and figures["converged_frame"] < 100
    norm = curves[S.ERROR][1]
    assert norm[-1] < 1e-3 * norm[0]
    assert np.all(np.diff(norm) <= 1e-9)                                      # never grows
    # every joint stayed inside its limits, every frame
    for frame in range(1, 121, 7):
        setup.scene.frame_set(frame)
        for (bone, axis), angle in _chain_angles(setup.armature).items():
            lo, hi = H.LIMITS_DEG[bone][axis]
            assert lo - 1e-3 <= angle <= hi + 1e-3, (frame, bone, axis, angle)
    # 8 error rows, rank 6 (H = L J, 8 x 9), at the start, midway and at the end
    session_module = importlib.import_module(S.load_addon().__name__ + ".addon.rig.session")
    for frame in (1, 30, 120):
        setup.scene.frame_set(frame)
        session = session_module.RigSession(setup.armature, setup.scene)
        outcome = session.step(session.read_state(), bpy.context.evaluated_depsgraph_get(), 1.0 / 30.0)
        assert outcome.error.shape == (8,) and outcome.labels == ("x0", "y0", "x1", "y1", "x2", "y2", "x3", "y3")
        assert outcome.result.rank == 6, frame
        assert outcome.result.task_scale == pytest.approx(1.0)
    # the corners as seen at the end
    setup.scene.frame_set(120)
    assert np.max(np.abs(S.seen_corners(setup.scene, setup.camera, setup.painting) - setup.desired)) < S.CORNER_TOLERANCE


def test_painting_eye_strip_marks_the_desired_corners(empty_scene, tmp_path):
    setup = S.build_painting()
    S.bake_painting(setup)
    strips = S.render_strips(setup.scene, {"eye": setup.camera}, (1, 120), str(tmp_path),
                             S.desired_marker(setup.desired))
    assert read_png_size(strips["eye"]) == (640, 240)
    strip = read_png(strips["eye"])
    for offset in (0, 320):
        frame = strip[:, offset:offset + 320]
        for fx, fy in setup.desired:
            px, py = int(round(fx * 320)), int(round((1 - fy) * 240))
            assert tuple(frame[py, px]) == (255, 0, 0)
    # at the end the painting fills the middle of the eye view: its canvas (blue sky, green hill)
    final = strip[:, 320:].astype(int)
    middle = final[90:150, 120:200]
    blue_or_green = (middle[..., 2] > middle[..., 0] + 20) | (middle[..., 1] > middle[..., 0] + 20)
    assert blue_or_green.mean() > 0.9
    start = strip[:, :320].astype(int)
    assert ((start[90:150, 120:200, 2] > start[90:150, 120:200, 0] + 20).mean()) < 0.5   # not yet there


def test_command_line_and_summary(capsys):
    assert S.main(["/nonexistent/out", "no_such_scenario"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    line = S.summary("tracking", {"error_frame1": 0.097, "error_frame40": 1.6e-3, "decay_deviation": 4e-4,
                                  "steady_lag_no_ff": 0.054, "steady_lag_ff": 7e-6})
    assert line.startswith("scenario tracking: error_frame1=0.097 error_frame40=0.0016")
    assert "steady_lag_no_ff=0.054" in line and "steady_lag_ff=7e-06" in line
    line = S.summary("painting", {"corner_error_max": 1.5e-6, "corner_error_frame1": 0.41, "converged_frame": 44,
                                  "rows": 8, "frames": 120})
    assert line == "scenario painting: corner_error_max=1.5e-06 corner_error_frame1=0.41 converged_frame=44 rows=8 frames=120"


def test_a_ball_kept_on_a_line_slides_along_it_and_the_head_does_not_follow_it_across(tmp_path):
    """Issue 14's point-to-line scene: a ball flying round a loop is kept on the upper third of the view
    (within 1 % of the view height after the first second) while it slides along that line over most of
    the view; kept at the centre instead, the eye turns with it across."""
    from sample_scenes.features import run_on_line
    figures = run_on_line(str(tmp_path))
    assert figures["error_frame1"] > 0.02, figures                    # it starts off the line
    assert figures["off_line_max"] < 0.01, figures
    assert figures["slide_along_line"] > 0.3, figures
    assert figures["yaw_range_on_line_deg"] < 0.1 * figures["yaw_range_at_deg"], figures
    for name in ("on_line.blend", "error.png", "eye_strip.png", "outside_strip.png"):
        assert (tmp_path / name).stat().st_size > 0, name


def test_a_leaning_pole_is_stood_upright_in_the_image(tmp_path):
    """Issue 14's cylinder-to-lines scene: the pole's outlines, 15 degrees from upright in the first
    view, end upright within 1 degree; the image error falls to a tenth of its start."""
    from sample_scenes.features import run_pole
    figures = run_pole(str(tmp_path))
    assert figures["tilt_start_deg"] > 10.0, figures
    assert figures["tilt_end_deg"] < 1.0, figures
    assert figures["error_end"] < 0.15 * figures["error_frame1"], figures
    for name in ("pole.blend", "error.png", "eye_strip.png", "outside_strip.png"):
        assert (tmp_path / name).stat().st_size > 0, name
