"""Targets' world matrices from their own F-Curves (rig/trajectory.py) against Blender's depsgraph,
and the bake that uses them instead of changing frame: same keys as the bake that changes frame,
and the exact path whenever the targets' motion needs the depsgraph."""

import math

import bpy
import numpy as np
import pytest

from addon.rig.bake import Bake
from addon.rig.keys import find_fcurve, read_keys
from addon.rig.trajectory import Trajectory, foreign_frame_handlers, unsupported
import bmesh

from rigs import add_ball, mesh_object, rig_with_ball

FRAMES = list(range(1, 41))


def _key(obj, path, frame, value):
    setattr(obj, path, value)
    obj.keyframe_insert(path, frame=frame)


def moving_objects(scene):
    """Objects that move by their own F-Curves in every way the trajectory must reproduce."""
    made = []
    parent = bpy.data.objects.new("StaticParent", None)
    scene.collection.objects.link(parent)
    parent.location, parent.rotation_euler, parent.scale = (0.5, -0.2, 0.3), (0.2, 0.1, 0.7), (1.0, 2.0, 1.5)
    for mode in ("XYZ", "ZXY", "QUATERNION", "AXIS_ANGLE"):
        obj = add_ball(scene, (0, 0, 0), name=f"Moving{mode}")
        obj.rotation_mode = mode
        _key(obj, "location", 1, (0.1, -1.0, 1.5))
        _key(obj, "location", 40, (-0.4, -2.0, 1.9))
        if mode == "QUATERNION":
            _key(obj, "rotation_quaternion", 1, (1.0, 0.0, 0.0, 0.0))
            _key(obj, "rotation_quaternion", 40, (0.7, 0.3, -0.2, 0.5))      # not normalized: Blender normalizes
        elif mode == "AXIS_ANGLE":
            _key(obj, "rotation_axis_angle", 1, (0.3, 0.0, 0.0, 1.0))
            _key(obj, "rotation_axis_angle", 40, (1.2, 1.0, 0.5, 0.2))
        else:
            _key(obj, "rotation_euler", 1, (0.0, 0.3, 0.1))
            _key(obj, "rotation_euler", 40, (1.0, -0.5, 2.0))
        _key(obj, "scale", 1, (1.0, 1.0, 1.0))
        _key(obj, "scale", 30, (0.5, 2.0, 1.2))
        obj.delta_location = (0.05, 0.0, -0.1)
        obj.delta_scale = (1.0, 1.1, 0.9)
        obj.delta_rotation_quaternion = (0.9, 0.1, 0.0, 0.2)      # used by quaternion objects only
        obj.delta_rotation_euler = (0.1, 0.0, -0.2)               # used by Euler objects only
        made.append(obj)
    child = made[1]
    child.parent = parent
    child.matrix_parent_inverse = parent.matrix_world.inverted()
    # a parent chain that moves by its own keys: a keyed carrier (turning, scaling) under a keyed grandparent
    grandparent = bpy.data.objects.new("KeyedGrandparent", None)
    carrier = bpy.data.objects.new("KeyedCarrier", None)
    for obj in (grandparent, carrier):
        scene.collection.objects.link(obj)
    _key(grandparent, "location", 1, (0.0, 0.0, 0.0))
    _key(grandparent, "location", 40, (0.3, -0.2, 0.1))
    _key(grandparent, "rotation_euler", 1, (0.0, 0.0, 0.0))
    _key(grandparent, "rotation_euler", 40, (0.0, 0.0, 0.8))
    carrier.parent = grandparent
    carrier.location = (0.2, 0.1, 0.0)
    _key(carrier, "rotation_euler", 1, (0.1, 0.0, 0.0))
    _key(carrier, "rotation_euler", 40, (0.6, -0.3, 0.2))
    _key(carrier, "scale", 1, (1.0, 1.0, 1.0))
    _key(carrier, "scale", 40, (1.3, 0.8, 1.1))
    scene.frame_set(17)                                  # a parent inverse taken at another frame than the bake's
    made[3].parent = carrier
    made[3].matrix_parent_inverse = carrier.matrix_world.inverted()
    scene.frame_set(1)
    find_fcurve(made[0], "location", 2).modifiers.new("NOISE").strength = 0.3
    find_fcurve(made[2], "location", 0).keyframe_points[0].interpolation = "BOUNCE"
    return made


def test_the_trajectory_is_the_depsgraph_s_motion(empty_scene):
    scene = empty_scene
    objects = moving_objects(scene)
    scene.frame_set(1)
    trajectory, reason = Trajectory.build(objects, FRAMES, bpy.context.evaluated_depsgraph_get())
    assert reason is None and trajectory is not None
    worst = 0.0
    for frame in FRAMES:
        scene.frame_set(frame)
        for obj in objects:
            evaluated = np.array(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).matrix_world)
            worst = max(worst, float(np.abs(trajectory.world(obj, frame) - evaluated).max()))
    assert worst < 2e-5, worst          # Blender evaluates in single precision


def test_the_targets_placed_over_the_range_are_those_placed_frame_by_frame(empty_scene):
    # TargetReader.along (a bake reads its targets once) against TargetReader.at at every frame
    from addon.rig.session import RigSession
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    objects = moving_objects(scene)
    settings = armature.eye_servo
    settings.targets.clear()
    disc = mesh_object(scene, "Disc", lambda bm: bmesh.ops.create_circle(bm, cap_ends=True, segments=12, radius=0.2))
    _key(disc, "location", 1, (0.2, -1.5, 1.6))
    _key(disc, "location", 40, (-0.3, -2.2, 1.4))
    _key(disc, "rotation_euler", 1, (1.2, 0.0, 0.3))
    _key(disc, "rotation_euler", 40, (0.9, 0.4, -0.2))
    kinds = ("SPHERE", "POINT", "POLYGON", "SPHERE_CENTRE", "LINE", "CYLINDER", "CIRCLE")
    for obj, kind in zip(objects + [objects[0], objects[2], disc], kinds):   # a polygon: the mesh's first 4
        target = settings.targets.add()
        target.kind, target.object = kind, obj
    settings.targets[3].radius = 0.2                        # a given radius (the first: the mesh's sphere)
    settings.targets[4].second_object = objects[3]          # a line between two objects
    settings.targets[5].radius = 0.05                       # a pole along the object's Z axis
    scene.frame_set(1)
    reader = RigSession(armature, scene).freeze_targets()
    trajectory, reason = Trajectory.build(reader.objects, FRAMES, bpy.context.evaluated_depsgraph_get())
    assert reason is None
    placed = reader.along(trajectory.worlds)
    assert len(placed) == len(FRAMES)
    for index, frame in enumerate(FRAMES):
        expected = reader.at(lambda obj: trajectory.world(obj, frame))
        assert [p.kind for p in placed[index]] == list(kinds)
        for got, want in zip(placed[index], expected):
            np.testing.assert_allclose(got.points, want.points, rtol=1e-12, atol=1e-12)
            assert got.radius == pytest.approx(want.radius, rel=1e-12)
            assert got.index == want.index and np.array_equal(got.desired, want.desired)
            assert got.desired_values == want.desired_values == tuple(want.desired.ravel())


def test_motion_that_needs_the_depsgraph_is_refused(empty_scene):
    scene = empty_scene
    ball = add_ball(scene, (0, -1, 1.5))
    assert unsupported(ball) is None
    mover = bpy.data.objects.new("Mover", None)
    scene.collection.objects.link(mover)
    _key(mover, "location", 1, (0, 0, 0))
    _key(mover, "location", 20, (1, 0, 0))
    ball.parent = mover
    assert unsupported(ball) is None                  # a parent moved by its own keys: composed
    mover.constraints.new("COPY_ROTATION").target = add_ball(scene, (1, 0, 0), name="Other")
    reason = unsupported(ball)
    assert "parent" in reason and "constraints" in reason, reason
    ball.parent = None
    constraint = ball.constraints.new("COPY_LOCATION")
    constraint.target = mover
    assert "constraints" in unsupported(ball)
    constraint.mute = True
    assert unsupported(ball) is None
    driver = ball.driver_add("location", 0).driver
    driver.expression = "frame / 10"
    assert "drivers" in unsupported(ball)
    ball.driver_remove("location", 0)
    _key(ball, "location", 1, (0, -1, 1.5))
    track = ball.animation_data.nla_tracks.new()
    track.strips.new("base", 1, ball.animation_data.action)
    assert "NLA" in unsupported(ball)


def _bake_values(scene, armature, frames):
    bake = Bake(scene, armature, frames[0], frames[-1], bpy.context.evaluated_depsgraph_get)
    while not bake.done:
        bake.advance()
    bake.finish()
    values = read_keys(armature, 'pose.bones["neck"].rotation_quaternion', 1)[1]
    errors = read_keys(armature, '["eye_servo_error"]', 0)[1]
    return bake, np.array(values), np.array(errors)


def _moving_ball_rig(scene):
    armature, camera, ball = rig_with_ball(scene)
    _key(ball, "location", 1, (0.35, -1.5, 1.9))
    _key(ball, "location", 60, (-0.3, -1.4, 1.5))
    _key(ball, "rotation_euler", 1, (0.0, 0.0, 0.0))
    _key(ball, "rotation_euler", 60, (0.0, 0.0, math.pi))
    scene.frame_set(1)
    return armature, ball


def _moving_empty(scene, start, end):
    """An empty keyed from ``start`` at frame 1 to ``end`` at frame 60."""
    anchor = bpy.data.objects.new("Anchor", None)
    scene.collection.objects.link(anchor)
    _key(anchor, "location", 1, start)
    _key(anchor, "location", 60, end)
    return anchor


def _idle_handler(scene, depsgraph=None):
    pass


@pytest.mark.parametrize("motion", ["own keys", "keyed parent"])
def test_the_bake_without_frame_changes_keys_what_the_bake_with_them_keys(empty_scene, motion):
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    if motion == "keyed parent":                   # the ball's keys and a turning, moving parent's
        carrier = _moving_empty(scene, (0.0, 0.0, 0.0), (0.2, -0.1, -0.2))
        _key(carrier, "rotation_euler", 1, (0.0, 0.0, 0.0))
        _key(carrier, "rotation_euler", 60, (0.0, 0.0, 0.2))
        ball.parent = carrier
        scene.frame_set(1)
    frames = list(range(1, 61))
    fast, fast_values, fast_errors = _bake_values(scene, armature, frames)
    assert fast.use_model and fast.trajectory is not None and fast.frame_reason is None
    bpy.ops.eye_servo.clear(frame_start=1, frame_end=60)
    scene.frame_set(1)
    bpy.app.handlers.frame_change_post.append(_idle_handler)      # someone else's handler: frames must change
    try:
        assert "_idle_handler" in foreign_frame_handlers()
        slow, slow_values, slow_errors = _bake_values(scene, armature, frames)
    finally:
        bpy.app.handlers.frame_change_post.remove(_idle_handler)
    assert slow.use_model and slow.trajectory is None and "_idle_handler" in slow.frame_reason
    assert len(fast_values) == len(slow_values) == 60
    np.testing.assert_allclose(fast_values, slow_values, atol=1e-5)
    np.testing.assert_allclose(fast_errors, slow_errors, atol=1e-5)
    assert fast_errors[0] > 0.05 and fast_errors[-1] < 0.01     # it did servo


@pytest.mark.parametrize("case", ["target constraint", "animated armature", "animated camera", "time stretching"])
def test_the_bake_changes_frame_when_the_motion_needs_it_and_still_servoes(empty_scene, case):
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    if case == "target constraint":
        anchor = _moving_empty(scene, (0.0, 0.0, 0.0), (0.0, 0.0, 0.3))
        constraint = ball.constraints.new("CHILD_OF")
        constraint.target = anchor
        expected = "constraints"
    elif case == "animated armature":
        _key(armature, "location", 1, tuple(armature.location))
        _key(armature, "location", 60, tuple(armature.location + armature.location.__class__((0.1, 0.0, 0.0))))
        expected = "armature"
    elif case == "animated camera":
        camera = armature.eye_servo.camera
        _key(camera.data, "lens", 1, 35.0)
        _key(camera.data, "lens", 60, 35.0)
        expected = "lens"
    else:
        scene.render.frame_map_old, scene.render.frame_map_new = 100, 120
        expected = "remaps time"
    scene.frame_set(1)
    bake, values, errors = _bake_values(scene, armature, list(range(1, 61)))
    assert bake.trajectory is None and expected in bake.frame_reason, bake.frame_reason
    assert errors[0] > 0.05 and errors[-1] < 0.01


@pytest.mark.parametrize("how", ["action", "NLA strip"])
def test_an_eye_camera_keyed_on_its_bone_takes_the_depsgraph_path(empty_scene, how):
    # the own kinematics keep the camera's offset from the eye bone fixed: a keyed camera must not use them
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    camera = armature.eye_servo.camera
    _key(camera, "location", 1, (0.0, 0.0, 0.0))
    _key(camera, "location", 60, (0.0, 0.02, 0.0))
    if how == "NLA strip":
        action = camera.animation_data.action
        camera.animation_data.nla_tracks.new().strips.new("move", 1, action)
        camera.animation_data.action = None
    scene.frame_set(1)
    bake, values, errors = _bake_values(scene, armature, list(range(1, 61)))
    assert not bake.use_model and "camera" in bake.blocker, bake.blocker
    assert errors[0] > 0.05 and errors[-1] < 0.01


def _path_curve(scene, name="Path"):
    curve = bpy.data.curves.new(name, "CURVE")
    spline = curve.splines.new("POLY")
    spline.points.add(1)
    spline.points[0].co, spline.points[1].co = (0, 0, 0, 1), (0.6, 0, 0, 1)
    curve.use_path = True
    curve.path_duration = 60
    curve.eval_time = 0.0
    curve.keyframe_insert("eval_time", frame=1)
    curve.eval_time = 60.0
    curve.keyframe_insert("eval_time", frame=60)
    path = bpy.data.objects.new(name, curve)
    scene.collection.objects.link(path)
    return path


@pytest.mark.parametrize("case", ["bone parent", "vertex parent", "path parent", "keyed rotation mode"])
def test_parenting_and_keys_the_trajectory_cannot_follow_are_refused(empty_scene, case):
    scene = empty_scene
    ball = add_ball(scene, (0, -1, 1.5))
    if case == "bone parent":
        armature = bpy.data.objects.new("Arm", bpy.data.armatures.new("Arm"))
        scene.collection.objects.link(armature)
        bpy.context.view_layer.objects.active = armature
        bpy.ops.object.mode_set(mode="EDIT")
        bone = armature.data.edit_bones.new("b")
        bone.head, bone.tail = (0, 0, 0), (0, 0, 1)
        bpy.ops.object.mode_set(mode="OBJECT")
        ball.parent, ball.parent_type, ball.parent_bone = armature, "BONE", "b"
        expected = "bone"
    elif case == "vertex parent":
        plane = add_ball(scene, (0, 0, 0), name="Plane")
        ball.parent, ball.parent_type, ball.parent_vertices[0] = plane, "VERTEX", 3
        expected = "vertex"
    elif case == "path parent":
        ball.parent = _path_curve(scene)
        expected = "path"
    else:
        _key(ball, "rotation_mode", 1, "XYZ")
        _key(ball, "rotation_mode", 20, "ZYX")
        expected = "rotation mode"
    assert expected in (unsupported(ball) or ""), unsupported(ball)


def test_a_rig_that_follows_a_path_changes_frame(empty_scene):
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    armature.parent = _path_curve(scene)
    scene.frame_set(1)
    bake, values, errors = _bake_values(scene, armature, list(range(1, 61)))
    assert bake.trajectory is None and "path" in bake.frame_reason, bake.frame_reason
    assert errors[-1] < 0.01


def test_ik_that_moves_a_parent_of_the_chain_changes_frame(empty_scene):
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    anchor = _moving_empty(scene, (0.0, 0.0, 1.0), (0.3, 0.0, 1.0))
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    arm = armature.data.edit_bones.new("arm")          # a child of the hips, beside the chain
    arm.head, arm.tail, arm.parent = (0.2, 0, 1.05), (0.4, 0, 1.05), armature.data.edit_bones["hips"]
    bpy.ops.object.mode_set(mode="OBJECT")
    ik = armature.pose.bones["arm"].constraints.new("IK")
    ik.target, ik.chain_count = anchor, 2               # arm and hips: the hips carry the chain
    scene.frame_set(1)
    bake = Bake(scene, armature, 1, 60, bpy.context.evaluated_depsgraph_get)
    bake.cancel()
    assert bake.trajectory is None and "IK" in bake.frame_reason and "hips" in bake.frame_reason, bake.frame_reason


def test_a_motion_the_rules_miss_is_caught_by_the_depsgraph_check(empty_scene, monkeypatch):
    # the last guard: Blender's evaluation at the middle and last frames must agree with the trajectory
    import addon.rig.trajectory as trajectory_module
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    anchor = _moving_empty(scene, (0.0, 0.0, 0.0), (0.0, 0.0, 0.3))
    ball.constraints.new("CHILD_OF").target = anchor
    monkeypatch.setattr(trajectory_module, "unsupported", lambda obj: None)      # pretend the rules missed it
    scene.frame_set(1)
    bake = Bake(scene, armature, 1, 60, bpy.context.evaluated_depsgraph_get)
    bake.cancel()
    assert bake.trajectory is None and "otherwise than its F-Curves say" in bake.frame_reason, bake.frame_reason
    assert scene.frame_current == 1


def test_a_rig_whose_parent_moves_by_its_keys_changes_frame_and_sees_what_it_keys(empty_scene):
    """A target may ride a parent keyed on its own F-Curves without frame changes; the chain's root may
    not. The parent goes there and back between the guard's two frames, so only the rule sees it."""
    from addon.rig.session import RigSession
    scene = empty_scene
    armature, ball = _moving_ball_rig(scene)
    carrier = bpy.data.objects.new("RigCarrier", None)
    scene.collection.objects.link(carrier)
    for frame, x in ((1, 0.0), (15, 0.4), (30, 0.0), (60, 0.0)):
        _key(carrier, "location", frame, (x, 0.0, 0.0))
    armature.parent = carrier
    scene.frame_set(1)
    assert "parent of the armature" in (RigSession(armature, scene).root_motion() or "")
    frames = list(range(1, 61))
    bake, values, errors = _bake_values(scene, armature, frames)
    assert bake.trajectory is None and "parent of the armature" in bake.frame_reason, bake.frame_reason
    # the keyed error is what Blender shows at the frame where the parent is farthest away
    scene.frame_set(15)
    session = RigSession(armature, scene)
    seen = session.step(session.read_state(), bpy.context.evaluated_depsgraph_get(), 0.0).error
    assert abs(float(np.linalg.norm(seen)) - errors[14]) < 1e-4, (np.linalg.norm(seen), errors[14])
    assert errors[-1] < 0.01
