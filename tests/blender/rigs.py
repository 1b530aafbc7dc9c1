"""Small armatures built by script for the rig-layer tests (bpy only)."""

import math

import bmesh
import bpy
from mathutils import Matrix


def add_test_rig(scene, modes=("XYZ", "QUATERNION", "ZXY", "AXIS_ANGLE"), name="Rig"):
    """An armature hips -> spine -> neck -> head -> eye facing -Y, with an eye camera.

    Each chain bone has a Limit Rotation (local space, XYZ order) of +-60 degrees except
    the eye (+-35). Returns (armature object, camera object).
    """
    data = bpy.data.armatures.new(name)
    armature = bpy.data.objects.new(name, data)
    scene.collection.objects.link(armature)
    armature.location = (0.2, 0.1, 0.0)
    armature.rotation_euler = (0.0, 0.0, 0.3)
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    layout = [("hips", None, (0, 0, 1.0), (0, 0, 1.1)),
              ("spine", "hips", (0, 0, 1.1), (0, 0.02, 1.4)),
              ("neck", "spine", (0, 0.02, 1.4), (0, 0.0, 1.55)),
              ("head", "neck", (0, 0.0, 1.55), (0, 0.0, 1.7)),
              ("eye", "head", (0, -0.08, 1.62), (0, -0.12, 1.62))]
    for bone_name, parent, head, tail in layout:
        bone = data.edit_bones.new(bone_name)
        bone.head, bone.tail = head, tail
        if parent:
            bone.parent = data.edit_bones[parent]
    data.edit_bones["eye"].roll = 0.0
    bpy.ops.object.mode_set(mode="OBJECT")
    for bone_name, mode in zip(("spine", "neck", "head", "eye"), modes):
        pose_bone = armature.pose.bones[bone_name]
        pose_bone.rotation_mode = mode
        limit = pose_bone.constraints.new("LIMIT_ROTATION")
        limit.owner_space = "LOCAL"
        span = math.radians(35 if bone_name == "eye" else 60)
        for axis in "xyz":
            setattr(limit, f"use_limit_{axis}", True)
            setattr(limit, f"min_{axis}", -span)
            setattr(limit, f"max_{axis}", span)
    armature.pose.bones["eye"].lock_rotation = (False, True, False)
    camera = bpy.data.objects.new("EyeCamera", bpy.data.cameras.new("EyeCamera"))
    scene.collection.objects.link(camera)
    camera.parent = armature
    camera.parent_type = "BONE"
    camera.parent_bone = "eye"
    # bone-parented objects sit at the bone's tail in the bone's frame: look along the bone's +Y
    camera.matrix_parent_inverse = Matrix.Identity(4)
    camera.location = (0.0, 0.0, 0.0)
    camera.rotation_euler = (math.radians(-90), 0.0, math.radians(180))
    camera.data.lens = 35
    camera.data.clip_start = 0.01
    bpy.context.view_layer.update()
    return armature, camera


def mesh_object(scene, name, build, matrix=None):
    """A mesh object made by ``build(bm)`` on a new bmesh, linked to ``scene`` (at ``matrix``)."""
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    build(bm)
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    if matrix is not None:
        obj.matrix_world = matrix
    return obj


def add_ball(scene, location, name="Ball"):
    ball = mesh_object(scene, name, lambda bm: bmesh.ops.create_uvsphere(bm, u_segments=16, v_segments=8, radius=0.1))
    ball.location = location
    return ball


def rig_with_ball(scene, ball_location=(0.35, -1.5, 1.9), kind="POINT"):
    armature, camera = add_test_rig(scene)
    ball = add_ball(scene, ball_location)
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="spine")
    armature.eye_servo.camera = camera
    ball.select_set(True)
    bpy.ops.eye_servo.target_add(kind=kind)
    scene.frame_start, scene.frame_end = 1, 60
    scene.render.fps = 30
    return armature, camera, ball


def add_plate(scene, name="Plate", radius=0.2, segments=16):
    """A flat disc mesh (bmesh's circle with its cap), radius ``radius``, in its XY plane."""
    return mesh_object(scene, name, lambda bm: bmesh.ops.create_circle(bm, cap_ends=True, radius=radius, segments=segments))


def each_joint_moved(state, h, measure):
    """Per DoF i of ``state``'s chain: (measure with q_i - h, measure with q_i + h), each pose written
    and the view layer updated first (a central difference through Blender's own evaluation)."""
    pairs = []
    for i in range(state.chain.size):
        values = []
        for sign in (-1, 1):
            moved = state.copy()
            q = moved.q
            q[i] += sign * h
            moved.q = q
            moved.write()
            bpy.context.view_layer.update()
            values.append(measure(moved))
        pairs.append(values)
    return pairs
