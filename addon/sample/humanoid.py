"""A scripted humanoid, an eye camera, a red ball and the ball-tracking demo scene (Add > Armature >
Eye Servo Humanoid builds the humanoid and its eye).

Everything is built with the bpy data API (bmesh for the meshes); the only operator is
``object.mode_set``, which edit bones cannot do without. Works headless on bpy 4.2 and 5.0.

The humanoid faces -Y (Blender's front view looks at its face), Z up, about 1.75 m tall.
Chain bones and their axes (rest pose):

- ``root`` at the pelvis, pointing +Y (backwards, horizontal) with roll 0, so its local
  frame is the world frame: location X/Y slide along the ground, Z is vertical. Rotation
  locked; location free only for ``chain="12DOF"``.
- ``abdomen``, ``spine``, ``neck``, ``head`` point up (local Y = world Z), roll 0: local
  X = world +X, local Z = world -Y (forward). Rotation about local X is flexion (positive
  bends forward / looks down), local Y is the twist (positive turns the face toward the
  character's left, world +X), local Z is the lateral bend (positive leans to the
  character's right, world -X).
- ``eye`` points forward (local Y = world -Y), rolled so local Z = world up, hence local
  X = world -X. Local X is the pitch (positive looks up), local Z the yaw (positive looks to
  the character's left, world +X); Y is locked.

The eye bone's head is just in front of the face (the eye camera sits there, outside the
head mesh) and is the pivot of the eye's rotations.

Body: one low-poly skin-coloured mesh per bone except ``eye``, named ``<armature>.<bone>``,
modelled in armature space and parented to its bone (parent_type 'BONE', the parent inverse
cancelling the rest pose); two dark eye discs (``<armature>.eye_discs``) on the head bone.
Chain bones lock location (except the 12DOF root) and scale; each bone with a free
rotation axis has a Limit Rotation (LOCAL, XYZ, locked axes pinned at 0); the 12DOF root a
Limit Location (LOCAL, +-5 m in X and Y, Z pinned at 0). ``armature["eye_servo_chain"]``
records the variant.
"""

import math
from dataclasses import dataclass

import bmesh
import bpy
from mathutils import Matrix, Vector

CHAINS = ("5DOF", "9DOF", "12DOF")
#: The servoed chain, root first, eye last.
CHAIN_BONES = ("root", "abdomen", "spine", "neck", "head", "eye")
BODY_BONES = ("thigh.L", "thigh.R", "shin.L", "shin.R", "foot.L", "foot.R",
              "upper_arm.L", "upper_arm.R", "forearm.L", "forearm.R")

SKIN = (0.87, 0.66, 0.52, 1.0)
DARK = (0.04, 0.04, 0.06, 1.0)
GREY = (0.45, 0.45, 0.47, 1.0)
RED = (1.0, 0.0, 0.0, 1.0)

# name: (head, tail, parent, connected)
BONES = {
    "root": ((0, 0, 0.95), (0, 0.15, 0.95), None, False),
    "abdomen": ((0, 0, 0.95), (0, 0, 1.18), "root", False),
    "spine": ((0, 0, 1.18), (0, 0, 1.45), "abdomen", True),
    "neck": ((0, 0, 1.45), (0, 0, 1.55), "spine", True),
    "head": ((0, 0, 1.55), (0, 0, 1.75), "neck", True),
    "eye": ((0, -0.115, 1.66), (0, -0.165, 1.66), "head", False),
    # soft knees (21 degrees): a leg that can step forward and back with the hips at this height
    "thigh.L": ((0.09, 0, 0.93), (0.1, -0.08, 0.5), "root", False),
    "shin.L": ((0.1, -0.08, 0.5), (0.1, 0.0, 0.08), "thigh.L", True),
    "foot.L": ((0.1, 0.0, 0.08), (0.1, -0.15, 0.03), "shin.L", True),
    "upper_arm.L": ((0.2, 0, 1.42), (0.22, 0.0, 1.13), "spine", False),
    "forearm.L": ((0.22, 0.0, 1.13), (0.23, -0.03, 0.88), "upper_arm.L", True),
}
for _side in ("thigh", "shin", "foot", "upper_arm", "forearm"):
    _h, _t, _p, _c = BONES[_side + ".L"]
    BONES[_side + ".R"] = ((-_h[0], _h[1], _h[2]), (-_t[0], _t[1], _t[2]),
                           _p.replace(".L", ".R") if _p.endswith(".L") else _p, _c)

# Human-range limits, degrees, per free rotation axis (local X, Y, Z of the bone).
LIMITS_DEG = {
    "abdomen": {"x": (-30, 45), "y": (-35, 35), "z": (-30, 30)},
    "spine": {"x": (-20, 30)},
    "neck": {"x": (-40, 50), "y": (-70, 70), "z": (-35, 35)},
    "eye": {"x": (-30, 30), "z": (-40, 40)},
}
ROOT_TRAVEL = 5.0  # metres, Limit Location on root in X and Y (12DOF)


def _free_rotation(chain):
    """Free rotation axes per chain bone for a chain variant."""
    free = {"root": "", "abdomen": "xyz", "spine": "x", "neck": "xyz", "head": "", "eye": "xz"}
    if chain == "5DOF":
        free["abdomen"] = free["spine"] = ""
    return free


def free_axes(armature):
    """The unlocked chain channels: ``[(bone, 'ROTATION'|'LOCATION', axis 0..2), ...]``."""
    out = []
    for name in CHAIN_BONES:
        pb = armature.pose.bones.get(name)
        if pb is None:
            continue
        out += [(name, "ROTATION", i) for i in range(3) if not pb.lock_rotation[i]]
        out += [(name, "LOCATION", i) for i in range(3) if not pb.lock_location[i]]
    return out


# ---------------------------------------------------------------- materials, meshes

def make_material(name, color):
    """A material of this colour for Workbench (viewport colour) and EEVEE/Cycles (nodes)."""
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.diffuse_color = color
    if mat.node_tree is None and hasattr(mat, "use_nodes"):   # 4.x: no tree until asked
        mat.use_nodes = True
    if mat.node_tree is not None:
        for node in mat.node_tree.nodes:
            if node.type == "BSDF_PRINCIPLED":
                node.inputs["Base Color"].default_value = color
                node.inputs["Roughness"].default_value = 0.6
    return mat


def _frame(a, b):
    """Matrix putting a primitive built along +Z, centred at the origin, between a and b."""
    a, b = Vector(a), Vector(b)
    d = b - a
    rot = d.to_track_quat("Z", "Y").to_matrix().to_4x4()
    return Matrix.Translation((a + b) / 2) @ rot, d.length


def _add_cylinder(bm, a, b, r1, r2, segments=10):
    m, depth = _frame(a, b)
    bmesh.ops.create_cone(bm, cap_ends=True, segments=segments, radius1=r1, radius2=r2,
                          depth=depth, matrix=m)


def _add_ellipsoid(bm, centre, radii, segments=16, rings=8):
    m = Matrix.Translation(centre) @ Matrix.Diagonal((*radii, 1.0))
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=1.0, matrix=m)


def _add_box(bm, centre, size):
    m = Matrix.Translation(centre) @ Matrix.Diagonal((*size, 1.0))
    bmesh.ops.create_cube(bm, size=1.0, matrix=m)


def _mesh_object(scene, name, build, material, smooth=False):
    bm = bmesh.new()
    build(bm)
    for f in bm.faces:
        f.smooth = smooth
    me = bpy.data.meshes.new(name)
    bm.to_mesh(me)
    bm.free()
    me.materials.append(material)
    obj = bpy.data.objects.new(name, me)
    scene.collection.objects.link(obj)
    return obj


def parent_to_bone(obj, armature, bone, keep_world=True):
    """Parent obj to armature's bone (parent_type 'BONE').

    A bone child sits in the frame of the bone's *tail*; with keep_world the parent
    inverse cancels the rest pose, so geometry modelled in armature space stays put at rest
    and follows the bone when posed.
    """
    obj.parent = armature
    obj.parent_type = "BONE"
    obj.parent_bone = bone
    if keep_world:
        b = armature.data.bones[bone]
        tail = b.matrix_local @ Matrix.Translation((0.0, b.length, 0.0))
        obj.matrix_parent_inverse = tail.inverted()
    else:
        obj.matrix_parent_inverse = Matrix.Identity(4)


def _body_parts():
    """bone -> bmesh builder in armature (rest) coordinates."""
    def limb(bone, r1, r2, extra=None):
        def build(bm):
            h, t = BONES[bone][0], BONES[bone][1]
            _add_cylinder(bm, h, t, r1, r2)
            if extra:
                extra(bm, h, t)
        return build

    def hand(bm, h, t):
        _add_ellipsoid(bm, (t[0], t[1], t[2] - 0.07), (0.03, 0.05, 0.08), 8, 6)

    parts = {
        "root": lambda bm: _add_ellipsoid(bm, (0, 0, 0.95), (0.17, 0.11, 0.11)),
        "abdomen": lambda bm: _add_cylinder(bm, (0, 0, 0.97), (0, 0, 1.2), 0.14, 0.15, 12),
        "spine": lambda bm: _add_ellipsoid(bm, (0, 0, 1.33), (0.19, 0.12, 0.16)),
        "neck": lambda bm: _add_cylinder(bm, (0, 0, 1.44), (0, 0, 1.58), 0.05, 0.045),
        "head": lambda bm: _add_ellipsoid(bm, (0, 0, 1.65), (0.085, 0.1, 0.1), 20, 12),
    }
    for s in ("L", "R"):
        parts[f"thigh.{s}"] = limb(f"thigh.{s}", 0.075, 0.055)
        parts[f"shin.{s}"] = limb(f"shin.{s}", 0.052, 0.04)
        ankle = BONES[f"shin.{s}"][1]
        parts[f"foot.{s}"] = lambda bm, a=ankle: _add_box(bm, (a[0], a[1] - 0.06, 0.04), (0.09, 0.24, 0.08))
        parts[f"upper_arm.{s}"] = limb(f"upper_arm.{s}", 0.045, 0.038)
        parts[f"forearm.{s}"] = limb(f"forearm.{s}", 0.037, 0.03, hand)
    return parts


def _eye_discs(bm):
    for x in (-0.033, 0.033):
        c = Vector((x, 0.0, 1.675))
        y = -0.1 * math.sqrt(max(0.0, 1 - (x / 0.085) ** 2 - ((c.z - 1.65) / 0.1) ** 2))
        _add_cylinder(bm, (x, y + 0.002, c.z), (x, y - 0.008, c.z), 0.014, 0.014, 12)


# ---------------------------------------------------------------- armature

def _temp_override(scene, obj):
    view_layer = scene.view_layers[0]
    return bpy.context.temp_override(scene=scene, view_layer=view_layer, active_object=obj,
                                     object=obj, selected_objects=[obj])


#: With two eyes: the eye bones at the eye discs, just in front of the face, 6.6 cm apart
TWO_EYES = {f"eye.{side}": ((x, -0.105, 1.675), (x, -0.155, 1.675), "head", False)
            for side, x in (("L", 0.033), ("R", -0.033))}


def build_humanoid(scene=None, name="Humanoid", chain="9DOF", location=(0, 0, 0), two_eyes=False):
    """Build the humanoid armature (chain '5DOF', '9DOF' or '12DOF'); returns the object. ``two_eyes``:
    ``eye.L`` and ``eye.R`` (``TWO_EYES``, each limited as ``eye``) instead of the one ``eye``."""
    if chain not in CHAINS:
        raise ValueError(f"chain must be one of {CHAINS}, not {chain!r}")
    bones = dict(BONES)
    chain_bones = CHAIN_BONES
    if two_eyes:
        del bones["eye"]
        bones.update(TWO_EYES)
        chain_bones = CHAIN_BONES[:-1] + tuple(TWO_EYES)
    scene = scene or bpy.context.scene
    arm_data = bpy.data.armatures.new(name)
    arm = bpy.data.objects.new(name, arm_data)
    scene.collection.objects.link(arm)
    arm.location = location
    arm.show_in_front = True

    view_layer = scene.view_layers[0]
    previous_active = view_layer.objects.active
    view_layer.objects.active = arm
    with _temp_override(scene, arm):
        bpy.ops.object.mode_set(mode="EDIT")
        for bone, (head, tail, parent, connected) in bones.items():
            eb = arm_data.edit_bones.new(bone)
            eb.head, eb.tail, eb.roll = head, tail, 0.0
        for bone, (head, tail, parent, connected) in bones.items():
            eb = arm_data.edit_bones[bone]
            if parent:
                eb.parent = arm_data.edit_bones[parent]
                eb.use_connect = connected
            if bone.startswith("eye"):
                eb.align_roll(Vector((0, 0, 1)))
            elif bone not in chain_bones:                     # limbs: local Z forward
                eb.align_roll(Vector((0, -1, 0)))
            eb.use_deform = False
        bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = previous_active
    view_layer.update()

    free = {bone: axes for bone, axes in _free_rotation(chain).items()}
    free.update({eye: free["eye"] for eye in TWO_EYES})
    for bone in chain_bones:
        pb = arm.pose.bones[bone]
        pb.rotation_mode = "QUATERNION" if bone == "neck" else "XYZ"
        pb.lock_rotation = tuple(ax not in free[bone] for ax in "xyz")
        pb.lock_rotation_w = not free[bone]
        pb.lock_location = (True, True, True) if not (bone == "root" and chain == "12DOF") \
            else (False, False, False)
        pb.lock_scale = (True, True, True)
        if free[bone]:
            c = pb.constraints.new("LIMIT_ROTATION")
            c.name = "Limit Rotation"
            c.owner_space = "LOCAL"
            c.euler_order = "XYZ"
            for ax in "xyz":
                lo, hi = LIMITS_DEG[bone.split(".")[0]].get(ax, (0.0, 0.0)) if ax in free[bone] else (0.0, 0.0)
                setattr(c, f"use_limit_{ax}", True)
                setattr(c, f"min_{ax}", math.radians(lo))
                setattr(c, f"max_{ax}", math.radians(hi))
    if chain == "12DOF":
        c = arm.pose.bones["root"].constraints.new("LIMIT_LOCATION")
        c.name = "Limit Location"
        c.owner_space = "LOCAL"
        for ax, (lo, hi) in zip("xyz", ((-ROOT_TRAVEL, ROOT_TRAVEL),) * 2 + ((0.0, 0.0),)):
            setattr(c, f"use_min_{ax}", True)
            setattr(c, f"use_max_{ax}", True)
            setattr(c, f"min_{ax}", lo)
            setattr(c, f"max_{ax}", hi)
    arm["eye_servo_chain"] = chain

    skin = make_material("HumanoidSkin", SKIN)
    for bone, build in _body_parts().items():
        obj = _mesh_object(scene, f"{arm.name}.{bone}", build, skin, smooth=bone == "head")
        parent_to_bone(obj, arm, bone)
    eyes = _mesh_object(scene, f"{arm.name}.eye_discs", _eye_discs, make_material("HumanoidEyes", DARK))
    parent_to_bone(eyes, arm, "head")
    view_layer.update()
    return arm


def add_eye_camera(armature, bone="eye", name="EyeCamera", scene=None):
    """Camera object parented to ``bone`` (parent_type 'BONE'), at the bone's HEAD.

    It looks along the bone's +Y with the bone's +Z as image up: camera local -Z = bone +Y,
    local +Y = bone +Z, local +X = bone +X. Since a bone child lives in the frame of the
    bone's tail, the camera's local location is (0, -bone length, 0) with an identity parent
    inverse, and its rotation is +90 degrees about X (Euler XYZ (pi/2, 0, 0)).
    """
    scene = scene or (armature.users_scene[0] if armature.users_scene else bpy.context.scene)
    data = bpy.data.cameras.new(name)
    data.lens = 35.0
    data.clip_start = 0.01
    data.clip_end = 100.0
    cam = bpy.data.objects.new(name, data)
    scene.collection.objects.link(cam)
    parent_to_bone(cam, armature, bone, keep_world=False)
    cam.rotation_mode = "XYZ"
    cam.location = (0.0, -armature.data.bones[bone].length, 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
    return cam


# ---------------------------------------------------------------- ball and scene

def add_ball(scene=None, name="Ball", location=(0, -1.5, 1.6), radius=0.1, color=RED):
    """A UV sphere of mesh radius ``radius`` (object scale 1) with a material of ``color``."""
    scene = scene or bpy.context.scene
    ball = _mesh_object(scene, name,
                        lambda bm: bmesh.ops.create_uvsphere(bm, u_segments=24, v_segments=12,
                                                              radius=radius),
                        make_material(name + "Material", tuple(color)), smooth=True)
    ball.location = location
    return ball


def _fcurves(id_block):
    ad = id_block.animation_data
    action = ad.action if ad else None
    if action is None:
        return []
    if getattr(action, "layers", None):          # layered actions (4.4+, the only kind in 5.0)
        out = []
        for layer in action.layers:
            for strip in layer.strips:
                bag = strip.channelbag(ad.action_slot)
                if bag is not None:
                    out += list(bag.fcurves)
        return out
    return list(action.fcurves)


def animate_ball(ball, keys, interpolation="LINEAR"):
    """Key ``ball.location`` at ``[(frame, (x, y, z)), ...]`` with this interpolation."""
    for frame, xyz in keys:
        ball.location = xyz
        ball.keyframe_insert("location", frame=frame)
    for fc in _fcurves(ball):
        if fc.data_path == "location":
            for kp in fc.keyframe_points:
                kp.interpolation = interpolation
            fc.update()
    return ball


def look_at(obj, target):
    """Orient obj (a camera or light: looks down its -Z, +Y up) toward a world point."""
    d = Vector(target) - obj.location
    obj.rotation_mode = "XYZ"
    obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler("XYZ")


@dataclass
class TrackingScene:
    scene: object
    armature: object
    ball: object
    outside_camera: object
    sun: object


BALL_START = (0.12, -1.6, 1.58)     # 1.5 m in front of the eye (head at y = -0.115), off-centre
BALL_END = (0.9, -1.6, 1.9)


def add_sun_and_sky(scene):
    """A sun above and to the front-right of the origin, and a light blue sky (the sample scenes' light)."""
    sun_data = bpy.data.lights.new("Sun", "SUN")
    sun_data.energy = 3.0
    sun = bpy.data.objects.new("Sun", sun_data)
    scene.collection.objects.link(sun)
    sun.location = (2.0, -3.0, 5.0)
    look_at(sun, (0, 0, 1))
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    sky = (0.55, 0.65, 0.8)
    world.color = sky
    if world.node_tree is None and hasattr(world, "use_nodes"):
        world.use_nodes = True
    if world.node_tree is not None:
        for node in world.node_tree.nodes:
            if node.type == "BACKGROUND":
                node.inputs["Color"].default_value = (*sky, 1.0)
    return sun


def build_tracking_scene(scene=None):
    """The demo: 9DOF humanoid, sun, world, OutsideCamera, the ball (still 1-40, moving 41-120)."""
    scene = scene or bpy.context.scene
    arm = build_humanoid(scene, chain="9DOF")
    ground = _mesh_object(scene, "Ground",
                          lambda bm: bmesh.ops.create_grid(bm, x_segments=1, y_segments=1, size=30.0),
                          make_material("Ground", GREY))
    ground.location = (0, 0, 0)

    sun = add_sun_and_sky(scene)

    cam_data = bpy.data.cameras.new("OutsideCamera")
    cam_data.lens = 32.0
    outside = bpy.data.objects.new("OutsideCamera", cam_data)
    scene.collection.objects.link(outside)
    outside.location = (-2.0, -2.7, 1.45)   # front right of the character, a bit below the eyes
    look_at(outside, (0.3, -0.75, 1.02))
    scene.camera = outside

    ball = add_ball(scene, "Ball", BALL_START, 0.1)
    animate_ball(ball, [(1, BALL_START), (40, BALL_START), (120, BALL_END)])

    set_sample_render(scene, (1, 120))
    scene.frame_set(1)
    return TrackingScene(scene, arm, ball, outside, sun)


def set_sample_render(scene, frames):
    """The sample scenes' frame range, 30 fps and small Workbench renders (the demo and the experiments)."""
    scene.frame_start, scene.frame_end = frames
    scene.render.fps, scene.render.fps_base = 30, 1.0
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    scene.render.resolution_percentage = 100
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "MATERIAL"
    scene.view_settings.view_transform = "Standard"
