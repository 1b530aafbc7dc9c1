"""Targets out of sight (issue 13): a point or a sphere behind the eye, or more than 80 degrees aside,
is not refused; its equidistant feature (``servo/features/equidistant.py``) turns the chain toward
it (the paper's law on at most WIDE_ERROR_MAX; the human shift once it is in view), then the
perspective features take over once it is back within ``targets.BACK_IN_SIGHT`` of the line of sight, the
error keyed all along, and no bone turns more than 20 degrees between two frames
(``session.MAX_BONE_TURN``)."""

import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix

from rigs import rig_with_ball


def _bone_rotations(armature):
    return [np.array(b.matrix_basis.to_3x3()) for b in armature.pose.bones]       # each bone's own turn


def _largest_turn(before, after):
    """The largest rotation (radians) of any bone between two frames (whatever its rotation mode)."""
    return max(math.acos(np.clip((np.trace(a.T @ b) - 1.0) / 2.0, -1.0, 1.0)) for a, b in zip(before, after))


@pytest.mark.parametrize("style", ["HUMAN", "PAPER"])
@pytest.mark.parametrize("kind, degrees", [("POINT", 180.0), ("POINT", 120.0), ("SPHERE_CENTRE", 150.0),
                                           ("SPHERE", 100.0)])
def test_a_target_out_of_view_turns_the_eye_round_to_it(empty_scene, kind, degrees, style):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene, kind=kind)
    settings = armature.eye_servo
    settings.gaze_style = style
    settings.targets[0].desired_radius = 0.02
    bpy.context.view_layer.update()
    eye = np.array(camera.matrix_world)
    forward = -eye[:3, 2]
    turn = np.array(Matrix.Rotation(math.radians(degrees), 3, "Z"))
    ball.location = tuple(eye[:3, 3] + 2.0 * (turn @ forward))
    scene.render.fps, frames = 24, 72
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=frames) == {"FINISHED"}
    previous, errors, seen = None, [], []
    for frame in range(1, frames + 1):
        scene.frame_set(frame)
        errors.append(armature["eye_servo_error"])
        rotations = _bone_rotations(armature)
        if previous is not None:                             # no bone turns 20 degrees in a frame
            assert _largest_turn(previous, rotations) <= math.radians(20.0) + 1e-6, frame
        previous = rotations
        world = np.array(camera.matrix_world)
        to_ball = np.array(ball.location) - world[:3, 3]
        seen.append(math.degrees(math.acos(np.clip(-world[:3, 2] @ to_ball / np.linalg.norm(to_ball), -1, 1))))
    assert seen[0] > degrees - 5.0
    assert seen[-1] < 2.0, seen[-1]                          # the chain turned round: it looks at the ball
    # (a SPHERE's size, 2 % of the width, cannot be had from 2 m by turning: its row stays at ~0.03)
    assert errors[-1] < (0.04 if kind == "SPHERE" else 0.01) and errors[0] > 1.0, (errors[0], errors[-1])


def test_a_point_kept_on_a_line_out_of_view_is_drawn_and_turned_round_to(empty_scene):
    # its one row out of view is a distance: what the overlay draws of it comes from the point itself
    from addon.rig.session import RigSession
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    target = armature.eye_servo.targets[0]
    target.relation, target.desired_line = "ON_LINE", (0.2, 0.66, 0.8, 0.66)
    bpy.context.view_layer.update()
    eye = np.array(camera.matrix_world)
    for degrees in (180.0, 100.0):                      # behind the eye, and beside it (in front of its plane)
        turn = np.array(Matrix.Rotation(math.radians(degrees), 3, "Z"))
        ball.location = tuple(eye[:3, 3] + 2.0 * (turn @ -eye[:3, 2]))
        bpy.context.view_layer.update()
        session = RigSession(armature, scene)
        outcome = session.step(session.read_state(), bpy.context.evaluated_depsgraph_get(), 0.0, with_readings=True)
        assert outcome.labels == ("distance",) and outcome.error.size == 1
        reading = outcome.readings[0]
        assert reading.shape == "POINT_ON_LINE" and np.isfinite(reading.current).all()
