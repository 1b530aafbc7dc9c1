"""Bad input: each case is refused with a clear message and changes nothing."""

import bpy
import numpy as np
import pytest

from addon.rig.keys import channel_key_state
from rigs import add_ball, rig_with_ball


def snapshot(armature):
    pose = {b.name: (tuple(b.rotation_quaternion), tuple(b.rotation_euler), tuple(b.rotation_axis_angle), tuple(b.location))
            for b in armature.pose.bones}
    return pose, channel_key_state(armature), len(bpy.data.objects)


def refused(operator, words, armature, **kwargs):
    before = snapshot(armature)
    with pytest.raises(RuntimeError, match=words):
        operator(**kwargs)
    assert snapshot(armature) == before or _same(snapshot(armature), before)


def _same(a, b):
    return a[0] == b[0] and a[2] == b[2] and a[1].keys() == b[1].keys() and all(a[1][k].tobytes() == b[1][k].tobytes() for k in a[1])


def test_no_armature(empty_scene):
    mesh = add_ball(empty_scene, (0, 0, 0))
    bpy.context.view_layer.objects.active = mesh
    assert not bpy.ops.eye_servo.bake.poll()
    assert not bpy.ops.eye_servo.setup.poll()


def test_no_camera(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    armature.eye_servo.camera = None
    refused(bpy.ops.eye_servo.bake, "no eye camera", armature)
    refused(bpy.ops.eye_servo.step, "no eye camera", armature)


def test_camera_not_on_a_chain_bone(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    camera.parent_bone = "hips"
    refused(bpy.ops.eye_servo.bake, "parented to bone 'hips'", armature)
    camera.parent = None
    refused(bpy.ops.eye_servo.bake, "must be parented to a bone", armature)


def test_root_not_an_ancestor(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    refused(bpy.ops.eye_servo.setup, "not an ancestor", armature, eye_bone="spine", root_bone="eye")
    armature.eye_servo.root_bone = "eye"
    armature.eye_servo.eye_bone = "eye"
    armature.eye_servo.root_bone = "neckless"
    refused(bpy.ops.eye_servo.bake, "no bone named 'neckless'", armature)


def test_target_deleted(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    bpy.data.objects.remove(ball)
    refused(bpy.ops.eye_servo.bake, "no object", armature)


def test_a_polygon_behind_the_eye_is_refused(empty_scene):
    """(A point or a sphere behind the eye turns it round: tests/blender/test_out_of_view.py.)"""
    import bmesh
    armature, camera, ball = rig_with_ball(empty_scene)
    mesh = bpy.data.meshes.new("Card")
    shape = bmesh.new()
    for corner in ((-0.2, 3.0, 1.4), (0.2, 3.0, 1.4), (0.2, 3.0, 1.8), (-0.2, 3.0, 1.8)):
        shape.verts.new(corner)
    shape.faces.new(shape.verts)
    shape.to_mesh(mesh)
    card = bpy.data.objects.new("Card", mesh)
    empty_scene.collection.objects.link(card)
    armature.eye_servo.targets.clear()
    target = armature.eye_servo.targets.add()
    target.kind, target.object = "POLYGON", card
    refused(bpy.ops.eye_servo.bake, "behind the eye", armature)


def test_target_on_the_camera_centre(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    bpy.context.view_layer.update()
    ball.location = camera.matrix_world.translation
    refused(bpy.ops.eye_servo.bake, "behind the eye or on the eye", armature)


@pytest.mark.parametrize("kind", ["IK", "COPY_ROTATION", "DAMPED_TRACK"])
def test_bone_driven_by_another_constraint(empty_scene, kind):
    armature, camera, ball = rig_with_ball(empty_scene)
    armature.pose.bones["neck"].constraints.new(kind)
    refused(bpy.ops.eye_servo.bake, "bone 'neck' has a", armature)


def test_limit_rotation_min_above_max(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    limit = armature.pose.bones["neck"].constraints[0]
    limit.min_x, limit.max_x = 0.5, -0.5
    refused(bpy.ops.eye_servo.bake, "min .* above max", armature)


def test_no_target_and_empty_range(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    refused(bpy.ops.eye_servo.bake, "range is empty", armature, frame_start=10, frame_end=5)
    armature.eye_servo.targets.clear()
    refused(bpy.ops.eye_servo.bake, "no enabled target", armature)
    bpy.context.view_layer.objects.active = armature
    for o in bpy.context.selected_objects:
        o.select_set(False)
    refused(bpy.ops.eye_servo.target_add, "Select the objects", armature)


@pytest.mark.parametrize("where", ["armature", "parent bone", "negative bone scale"])
def test_unevenly_scaled_chain(empty_scene, where):
    # the joints would not turn the eye rigidly: J (eq. 5) would not be what Blender shows
    armature, camera, ball = rig_with_ball(empty_scene)
    if where == "armature":
        armature.scale = (1.0, 1.0, 1.6)
        words = "armature 'Rig' is scaled unevenly"
    elif where == "parent bone":
        armature.pose.bones["neck"].scale = (1.0, 1.5, 0.8)
        words = "bone 'head' turns in a frame scaled unevenly .* by the scale of bone 'neck'"
    else:                        # Limit Rotation rebuilds such a bone without its mirror
        armature.pose.bones["neck"].scale = (1.0, 1.0, -1.0)
        words = "bone 'neck' has a negative scale"
    bpy.context.view_layer.update()
    refused(bpy.ops.eye_servo.bake, words, armature, frame_start=1, frame_end=10)
    refused(bpy.ops.eye_servo.step, words, armature)
    armature.scale = (-1.3, 1.3, 1.3) if where == "armature" else (1.0, 1.0, 1.0)     # mirrored, even: fine
    armature.pose.bones["neck"].scale = (1.2, 1.2, 1.2)
    bpy.context.view_layer.update()
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=10) == {"FINISHED"}


def test_a_bone_that_does_not_inherit_an_uneven_scale_is_fine(empty_scene):
    armature, camera, ball = rig_with_ball(empty_scene)
    armature.pose.bones["hips"].scale = (1.0, 1.4, 0.8)       # above the chain (root: spine)...
    armature.data.bones["spine"].inherit_scale = "NONE"       # ...but spine turns in a frame of its own
    bpy.context.view_layer.update()
    assert bpy.ops.eye_servo.step() == {"FINISHED"}
    assert armature.eye_servo.status == ""


def _long_chain(scene, count=55):
    """An armature of ``count`` bones standing one on the other (a tail, a tentacle), the eye at the top."""
    data = bpy.data.armatures.new("Long")
    armature = bpy.data.objects.new("Long", data)
    scene.collection.objects.link(armature)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    parent = None
    for index in range(count):
        bone = data.edit_bones.new(f"b{index:02d}")
        bone.head, bone.tail = (0.0, 0.0, 0.03 * index), (0.0, 0.0, 0.03 * (index + 1))
        bone.parent = parent
        bone.use_connect = parent is not None
        parent = bone
    bpy.ops.object.mode_set(mode="OBJECT")
    ball = add_ball(scene, (0.3, -1.5, 0.03 * count + 0.2))
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    assert bpy.ops.eye_servo.setup(eye_bone=f"b{count - 1:02d}", root_bone="b00") == {"FINISHED"}
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind="POINT") == {"FINISHED"}
    return armature


def test_float_noise_in_the_scales_of_a_long_chain_is_not_an_uneven_scale(empty_scene):
    # a native bake (visual keying) leaves float32 noise in the pose scales, e.g. 0.99996: over 55 bones the
    # frames compound it past a fixed per-frame tolerance; a real uneven scale is still refused
    armature = _long_chain(empty_scene)
    for index, bone in enumerate(armature.pose.bones):
        bone.scale = (1.0, 0.99996, 1.00004) if index % 2 else (1.00004, 1.0, 0.99996)
    bpy.context.view_layer.update()
    assert bpy.ops.eye_servo.step() == {"FINISHED"}
    assert armature.eye_servo.status == ""
    armature.pose.bones["b30"].scale = (1.0, 1.03, 1.0)
    bpy.context.view_layer.update()
    refused(bpy.ops.eye_servo.step, "bone 'b31' turns in a frame scaled unevenly .* by the scale of bone 'b30'", armature)


def test_the_new_kinds_refuse_what_they_cannot_see_in_plain_words(empty_scene):
    """Issue 14's targets: an empty as a line, a sphere as a circle or as a pole, a desired line of two
    equal points, an ellipse with no size: refused, naming the target and saying why; nothing changes."""
    from rigs import add_plate, rig_with_ball
    from addon.rig.errors import RigError
    from addon.rig.session import RigSession
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    target = armature.eye_servo.targets[0]
    empty = bpy.data.objects.new("Marker", None)
    scene.collection.objects.link(empty)
    cases = [(empty, "LINE", {}, "must be a mesh with an edge or a curve"),
             (ball, "CIRCLE", {}, "not flat enough to be a circle"),
             (ball, "CYLINDER", {}, "not a cylinder"),
             (empty, "CYLINDER", {}, "or have a Radius"),
             (ball, "POINT", {"relation": "ON_LINE", "desired_line": (0.3, 0.3, 0.3, 0.3)}, "the same point"),
             (ball, "SPHERE_CENTRE", {"relation": "ON_LINE", "desired_line": (0.5, 0.5, 0.5, 0.5)}, "the same point")]
    plate = add_plate(scene)
    cases.append((plate, "CIRCLE", {"desired_ellipse": (0.0, 0.05, 0.0)}, "two positive semi-axes"))
    cases.append((ball, "POINT", {"weight": float("nan")}, r"Weight \(weight\) is not a number"))
    pose = [tuple(b.rotation_quaternion) + tuple(b.rotation_euler) for b in armature.pose.bones]
    for obj, kind, values, message in cases:
        target.object, target.kind, target.relation = obj, kind, "AT"
        for name, value in values.items():
            setattr(target, name, value)
        with pytest.raises(RigError, match=message) as caught:
            session = RigSession(armature, scene)
            session.step(session.read_state(), bpy.context.evaluated_depsgraph_get(), 1 / 30)
        assert "target 1" in str(caught.value), caught.value
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.eye_servo.bake(frame_start=1, frame_end=5)
        assert [tuple(b.rotation_quaternion) + tuple(b.rotation_euler) for b in armature.pose.bones] == pose
        target.desired_line, target.desired_ellipse, target.weight = (0.2, 0.5, 0.8, 0.5), (0.1, 0.05, 0.0), 1.0


def test_a_line_is_a_mesh_s_selected_edge_or_the_line_between_two_selected_objects(empty_scene):
    """Issue 14's LINE: a mesh with some of its edges selected gives the first selected edge (else its
    first edge); Add Target with two objects that have no edge selected makes one line between them."""
    from rigs import rig_with_ball
    from addon.rig.session import RigSession
    from addon.rig.targets import SphereCache, TargetReader, evaluated_world
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    mesh = bpy.data.meshes.new("Ladder")
    mesh.from_pydata([(0, -2, 1.5), (0.3, -2, 1.5), (0, -2, 1.8), (0.3, -2, 1.9)], [(0, 1), (2, 3)], [])
    for edge, chosen in zip(mesh.edges, (False, True)):
        edge.select = chosen
    ladder = bpy.data.objects.new("Ladder", mesh)
    scene.collection.objects.link(ladder)
    target = armature.eye_servo.targets[0]
    target.kind, target.object = "LINE", ladder
    session = RigSession(armature, scene)
    points = TargetReader(armature.eye_servo, session.intrinsics, SphereCache()).at(
        evaluated_world(bpy.context.evaluated_depsgraph_get()))[0].points
    np.testing.assert_allclose(points, [(0, -2, 1.8), (0.3, -2, 1.9)], atol=1e-6)       # the selected edge
    for edge in mesh.edges:
        edge.select = True
    points = TargetReader(armature.eye_servo, session.intrinsics, SphereCache()).at(
        evaluated_world(bpy.context.evaluated_depsgraph_get()))[0].points
    np.testing.assert_allclose(points, [(0, -2, 1.5), (0.3, -2, 1.5)], atol=1e-6)       # all selected: the first
    a, b = bpy.data.objects.new("A", None), bpy.data.objects.new("B", None)
    for empty, where in ((a, (-0.2, -2, 1.6)), (b, (0.4, -2.2, 1.7))):
        scene.collection.objects.link(empty)
        empty.location = where
    for obj in scene.objects:
        obj.select_set(False)
    a.select_set(True)
    b.select_set(True)
    bpy.context.view_layer.objects.active = armature
    count = len(armature.eye_servo.targets)
    assert bpy.ops.eye_servo.target_add(kind="LINE") == {"FINISHED"}
    assert len(armature.eye_servo.targets) == count + 1
    line = armature.eye_servo.targets[count]
    assert {line.object.name, line.second_object.name} == {"A", "B"}
    a.select_set(False)
    with pytest.raises(RuntimeError, match="two objects selected"):
        bpy.ops.eye_servo.target_add(kind="LINE")                                    # one empty alone
