"""The paper's promise on real rigs (eq. 2 with eq. 9-12): every target kind and combination, on Rigify's
metarig, the sample humanoid, a CMU BVH skeleton and three third-party humanoids (BCN_Epileptic and the
Minetest player from glTF, SOMA from USD: ``third_party.py``, in their importers' quaternion bones), with a
static reachable target, baked as a user bakes it.

* the image error never rises by more than 5 % (+1e-4) from one frame to the next;
* where no limit binds (no Limit Rotation, speeds out of reach) it follows (1 - lambda dt)^k within
  5 % while it is above 1e-3, and converges;
* where the joint limits bind (tight Limit Rotation on the trunk's twist, the default speeds; each
  method and style), joints are braked or held, no step is bent and the error still converges (the
  schemes of eq. 9-12 brake in the null space: on these rigs no step had to scale the task);
* where the speed limits bind (a slow trunk and slow eyes), the task is scaled as a whole: every step
  that reports ``task_scale`` < 1 moves the image by ``task_scale`` times what the unlimited law's step
  moves it (its direction kept), none is bent, and the error still converges.

A target is reachable by construction: the targets are placed in front of the eye in a goal pose q*
of the chain (inside every limit) and their desired features are what the eye sees there; the bake
starts from the rest pose.
"""

import os

import addon_utils
import bpy
import numpy as np
import pytest
from mathutils import Euler, Matrix, Vector

import addon.rig.session as session_module
from addon.rig.bake import Bake
from addon.rig.session import RigSession
from addon.rig.targets import SphereCache, TargetReader
from addon.servo.image_shapes import ellipse_axes
from rigs import add_ball, mesh_object

CLIP = "/usr/share/assimp/models/BVH/01_01.bvh"
GAIN, FPS, FRAMES = 5.0, 24, 70
KINDS = {
    "point": ("POINT",),
    "sphere": ("SPHERE",),
    "sphere_centre": ("SPHERE_CENTRE",),
    "polygon": ("POLYGON",),
    "two_points": ("POINT", "POINT"),
    "sphere_and_point": ("SPHERE", "POINT"),
    "four_points": ("POINT", "POINT", "POINT", "POINT"),
    "centre_polygon_point": ("SPHERE_CENTRE", "POLYGON", "POINT"),
    # the paper's other features (issue 14)
    "line": ("LINE",),
    "circle": ("CIRCLE",),
    "cylinder": ("CYLINDER",),
    "point_on_line": ("POINT_ON_LINE",),
    "line_and_point": ("LINE", "POINT"),
    "line_between": ("LINE_BETWEEN",),
}


def _rigify():
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    armature = bpy.context.active_object
    return armature, "spine.006", "spine.003"


def _humanoid():
    from sample_scenes import humanoid
    armature = humanoid.build_humanoid(bpy.context.scene)
    for bone in armature.pose.bones:             # the sample's own limits: this test sets its own
        for constraint in list(bone.constraints):
            if constraint.type == "LIMIT_ROTATION":
                bone.constraints.remove(constraint)
    return armature, "eye", "abdomen"


def _bvh():
    if not os.path.exists(CLIP):
        pytest.skip(f"{CLIP} is missing: install Debian's assimp-testmodels (make mocap)")
    addon_utils.enable("io_anim_bvh", default_set=True)
    bpy.ops.import_anim.bvh(filepath=CLIP, global_scale=0.056, rotate_mode="NATIVE")
    armature = bpy.context.active_object
    armature.animation_data_clear()               # the skeleton standing still in its rest pose
    for bone in armature.pose.bones:
        bone.rotation_mode = "XYZ"
        bone.rotation_euler = (0.0, 0.0, 0.0)
        bone.location = (0.0, 0.0, 0.0)
    return armature, "Head", "LowerBack"


def _third_party(name):
    """A third-party humanoid (``third_party.RIGS``) imported, its own motion cleared and every bone at rest,
    in the rotation mode its importer gave it (glTF's: quaternions)."""
    def build():
        import third_party
        armature = third_party.import_rig(name)
        for obj in bpy.context.scene.objects:
            obj.animation_data_clear()
        for bone in armature.pose.bones:
            bone.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
            bone.rotation_euler = (0.0, 0.0, 0.0)
            bone.rotation_axis_angle = (0.0, 0.0, 1.0, 0.0)
            bone.location = (0.0, 0.0, 0.0)
        bpy.context.view_layer.update()
        eye, root = third_party.RIGS[name][3]
        return armature, eye, root
    return build


RIGS = {"rigify": _rigify, "humanoid": _humanoid, "bvh": _bvh, "gltf": _third_party("bcn_epileptic"),
        "minetest": _third_party("minetest"), "usd": _third_party("soma_usd")}


def _set_pose(armature, bones, angles):
    for name, (x, y, z) in zip(bones, angles):
        bone = armature.pose.bones[name]
        rotation = Euler((x, y, z), "XYZ")
        if bone.rotation_mode == "QUATERNION":
            bone.rotation_quaternion = rotation.to_quaternion()
        elif bone.rotation_mode == "AXIS_ANGLE":
            axis, angle = rotation.to_quaternion().to_axis_angle()
            bone.rotation_axis_angle = (angle, *axis)
        else:
            bone.rotation_euler = rotation.to_matrix().to_euler(bone.rotation_mode)
    bpy.context.view_layer.update()


def _in_front(camera, x, y, depth):
    """World point seen at normalized (x, y) (x right, y up in Blender's view) at ``depth`` metres."""
    world = camera.matrix_world
    return world.translation + world.to_3x3().normalized() @ Vector((x * depth, y * depth, -depth))


def _edge(bm):
    bm.edges.new((bm.verts.new((-0.35, -0.12, 0.1)), bm.verts.new((0.35, 0.18, -0.1))))


def _place_targets(scene, camera, kinds, size=1.0):
    """Objects in front of the eye as it is now, one per kind, spread over the view (distances and sizes
    times ``size``: ``_rig_size``)."""
    import bmesh
    spots = [(0.05, 0.02, 2.6), (-0.18, 0.10, 2.2), (0.16, -0.12, 3.0), (-0.10, -0.14, 2.4)]
    objects = []
    facing = camera.matrix_world.to_3x3().normalized().to_4x4() @ Matrix.Scale(size, 4)   # x right, y up, -z ahead
    for index, kind in enumerate(kinds):
        x, y, depth = spots[index]
        where = _in_front(camera, x, y, depth * size)
        here = Matrix.Translation(where) @ facing
        if kind == "LINE":                                   # a slanted edge across the view
            obj = mesh_object(scene, f"Edge{index}", _edge, here)
        elif kind == "LINE_BETWEEN":                         # the line from one empty to another
            obj = bpy.data.objects.new(f"From{index}", None)
            other = bpy.data.objects.new(f"To{index}", None)
            for empty, offset in ((obj, Vector((-0.3, -0.1, 0.05))), (other, Vector((0.35, 0.2, -0.1)))):
                scene.collection.objects.link(empty)
                empty.location = here @ offset
            obj["line_to"] = other.name
        elif kind == "CIRCLE":                               # a plate, turned a little away from the eye
            obj = mesh_object(scene, f"Plate{index}", lambda bm: bmesh.ops.create_circle(bm, cap_ends=True, radius=0.25, segments=24),
                           here @ Matrix.Rotation(0.5, 4, "Y") @ Matrix.Rotation(0.3, 4, "X"))
        elif kind == "CYLINDER":                             # a pole, leaning a little
            obj = mesh_object(scene, f"Pole{index}", lambda bm: bmesh.ops.create_cone(bm, cap_ends=True, radius1=0.08, radius2=0.08,
                                                                                   depth=1.2, segments=16),
                           here @ Matrix.Rotation(-1.45, 4, "X") @ Matrix.Rotation(0.2, 4, "Y"))
        elif kind in ("SPHERE", "SPHERE_CENTRE"):
            obj = add_ball(scene, tuple(where), name=f"Ball{index}")
            obj.scale = (1.5 * size,) * 3
        elif kind == "POLYGON":
            mesh = bpy.data.meshes.new(f"Painting{index}")
            mesh.from_pydata([(-0.4, -0.3, 0), (0.4, -0.3, 0), (0.4, 0.3, 0), (-0.4, 0.3, 0)], [], [(0, 1, 2, 3)])
            obj = bpy.data.objects.new(f"Painting{index}", mesh)
            scene.collection.objects.link(obj)
            # facing the eye, tilted a little so the four corners are not a trivial square
            obj.matrix_world = Matrix.Translation(where) @ facing @ Matrix.Rotation(0.3, 4, "Y")
        else:
            obj = bpy.data.objects.new(f"Point{index}", None)
            scene.collection.objects.link(obj)
            obj.location = where
        objects.append(obj)
    bpy.context.view_layer.update()
    return objects


def _desired_from_the_goal(armature, scene):
    """Set every target's desired features to what the eye sees now (the goal pose q*)."""
    settings = armature.eye_servo
    for target in settings.targets:
        target.desired = (0.5, 0.5)
        target.desired_radius = 0.05
        target.desired_corners = (0.4, 0.4, 0.6, 0.4, 0.6, 0.6, 0.4, 0.6)
    session = RigSession(armature, scene)
    outcome = session.step(session.read_state(), bpy.context.evaluated_depsgraph_get(), 0.0, with_readings=True)
    intrinsics = session.intrinsics
    reader = TargetReader(settings, intrinsics, SphereCache())
    for reading, target, (_, _, template) in zip(outcome.readings, settings.targets, reader.entries):
        rows = outcome.error[reading.rows]
        if target.kind == "POINT" and target.relation == "ON_LINE":     # a line through where it is seen
            seen = reading.current[0]
            target.desired_line = (*(seen - (0.25, 0.08)), *(seen + (0.25, 0.08)))
            target["goal_seen"] = tuple(seen)
            continue
        if target.kind in ("LINE", "CYLINDER"):
            lines = (template.feature + rows).reshape(-1, 2)
            points = [_points_on(intrinsics, line) for line in lines]
            if target.kind == "LINE":
                target.desired_line = tuple(points[0])
            else:
                target.desired_lines = tuple(np.concatenate(points))
            continue
        if target.kind == "CIRCLE":
            centre, major, minor, angle = ellipse_axes(template.feature + rows)
            unit = intrinsics.normalized_length_from_width_fraction(1.0)
            target.desired = tuple(intrinsics.view_fraction_from_normalized(centre))
            target.desired_ellipse = (major / unit, minor / unit, angle)
            continue
        if target.kind == "POLYGON":
            desired = intrinsics.normalized_from_view_fraction(np.array(target.desired_corners).reshape(4, 2))
            seen = desired + rows.reshape(4, 2)
            target.desired_corners = tuple(intrinsics.view_fraction_from_normalized(seen).reshape(-1))
            continue
        desired = intrinsics.normalized_from_view_fraction(np.array(target.desired))
        target.desired = tuple(intrinsics.view_fraction_from_normalized(desired + rows[:2]))
        if target.kind == "SPHERE":
            unit = intrinsics.normalized_length_from_width_fraction(1.0)
            target.desired_radius = (target.desired_radius * unit + rows[2]) / unit
    check = RigSession(armature, scene)
    error = check.step(check.read_state(), bpy.context.evaluated_depsgraph_get(), 0.0).error
    assert np.linalg.norm(error) < 1e-5, error      # the goal pose sees exactly the desired features


def build(rig, kinds, binding, method="REDUNDANCY", style="PAPER", shift=1.0):
    """(scene, armature): the rig set up, targets placed from a goal pose, back at rest; ``shift``: the
    goal's angles that many times the suite's (a larger gaze shift)."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = FPS
    armature, eye, root = RIGS[rig]()
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.setup(eye_bone=eye, root_bone=root) == {"FINISHED"}
    settings = armature.eye_servo
    settings.gaze_style = style            # PAPER: the paper's law: its exponential, its limit schemes (eq. 2, 7-12)
    chain = [b.name for b in reversed(list(_ancestry(armature, eye, root)))]
    twist = 0.22 / len(chain)
    # each bone turned about its three axes: a nod about X, the trunk's twist about Y (along a spine whose
    # bones point up, as Rigify's), a tilt about Z; on a rig whose spine's bones point ahead (BCN_Epileptic,
    # SOMA: the twist about Y would tilt the head), about each bone's axes nearest the eye's right and the
    # world's up instead
    axes = [_anatomical_axes(armature, name, settings.camera) for name in chain]
    if axes[0] == (0, 1, 2):        # a spine that points up keeps X, Y, Z on every bone (the sample humanoid's
        axes = [(0, 1, 2)] * len(chain)     # eye bone points ahead: it keeps the goal the suite was written with)
    goal = [_angles_about(bone_axes, *(shift * a for a in ((0.04, twist, -0.03) if i % 2 else (-0.03, twist, 0.04))))
            for i, bone_axes in enumerate(axes)]
    if binding:
        # the trunk's twist limited just past the goal's: the way there binds
        for name, bone_axes in zip(chain, axes):
            limit = armature.pose.bones[name].constraints.new("LIMIT_ROTATION")
            limit.owner_space = "LOCAL"
            for axis, span in zip("xyz", _angles_about(bone_axes, 0.5, twist + 0.01, 0.5)):
                setattr(limit, f"use_limit_{axis}", True)
                setattr(limit, f"min_{axis}", -span)
                setattr(limit, f"max_{axis}", span)
    else:
        settings.body_speed = settings.eye_speed = 100.0
    _set_pose(armature, chain, goal)
    objects = _place_targets(scene, settings.camera, kinds, _rig_size(armature))
    for obj, kind in zip(objects, kinds):
        target = settings.targets.add()
        target.object = obj
        if kind == "POINT_ON_LINE":
            target.kind, target.relation = "POINT", "ON_LINE"
        elif kind == "LINE_BETWEEN":
            target.kind, target.second_object = "LINE", bpy.data.objects[obj["line_to"]]
        else:
            target.kind = kind
    _desired_from_the_goal(armature, scene)
    _set_pose(armature, chain, [(0.0, 0.0, 0.0)] * len(chain))
    _lines_across_the_way(armature, scene)
    settings.gain, settings.feedforward, settings.limit_method = GAIN, False, method
    return scene, armature


def _anatomical_axes(armature, name, camera):
    """(nod, twist, tilt): the indices (0, 1, 2: X, Y, Z) of bone ``name``'s local axes nearest the eye
    camera's right, the world's up, and the third, in the rest pose."""
    rotation = (armature.matrix_world @ armature.data.bones[name].matrix_local).to_3x3().normalized()
    right = camera.matrix_world.to_3x3().normalized().col[0]
    twist = max(range(3), key=lambda k: abs(rotation.col[k].z))
    nod = max((k for k in range(3) if k != twist), key=lambda k: abs(rotation.col[k].dot(right)))
    return nod, twist, 3 - nod - twist


def _angles_about(axes, nod, twist, tilt):
    """Three Euler angles (X, Y, Z) for the bone whose ``_anatomical_axes`` are ``axes``: ``nod``, ``twist``
    and ``tilt`` about their axes."""
    angles = [0.0, 0.0, 0.0]
    for axis, angle in zip(axes, (nod, twist, tilt)):
        angles[axis] = angle
    return tuple(angles)


#: statures of the rigs whose targets go at the distances and sizes written here (the suite's first rigs,
#: 1.4-2 m, and the Minetest player, 8.4 m, are left as they were), and a person's, for the others
UNSCALED_STATURES_M, PERSON_STATURE_M = (0.3, 20.0), 1.75


def _rig_size(armature):
    """How much farther and larger the targets are: 1 for a rig ``UNSCALED_STATURES_M`` tall; else its
    stature over a person's (Blender 4.2's USD importer leaves SOMA in centimetres, 185 m tall), so that the
    targets are as far, for its size, as for a person."""
    world = armature.matrix_world
    heights = [(world @ point).z for bone in armature.data.bones for point in (bone.head_local, bone.tail_local)]
    stature = max(heights) - min(heights)
    low, high = UNSCALED_STATURES_M
    return 1.0 if low <= stature <= high else stature / PERSON_STATURE_M


def _lines_across_the_way(armature, scene):
    """A point to see on a line: the line through where the goal pose sees it, square to the way from
    where the rest pose sees it (so the way there is the whole distance, not a slide along the line)."""
    from bpy_extras.object_utils import world_to_camera_view
    camera = armature.eye_servo.camera
    for target in armature.eye_servo.targets:
        if "goal_seen" not in target:
            continue
        goal = np.array(target["goal_seen"])
        rest = np.array(world_to_camera_view(scene, camera, target.object.matrix_world.translation))[:2]
        way = (goal - rest) / np.linalg.norm(goal - rest)
        across = np.array([-way[1], way[0]]) * 0.25
        target.desired_line = (*(goal - across), *(goal + across))


def _points_on(intrinsics, line):
    """Two view-fraction points 0.4 apart (normalized) on the image line (rho, theta)."""
    rho, theta = line
    foot = np.array([rho * np.cos(theta), rho * np.sin(theta)])
    along = np.array([-np.sin(theta), np.cos(theta)])
    return intrinsics.view_fraction_from_normalized(np.array([foot - 0.2 * along, foot + 0.2 * along])).reshape(-1)


def _ancestry(armature, eye, root):
    bone = armature.data.bones[eye]
    while bone is not None:
        yield bone
        if bone.name == root:
            return
        bone = bone.parent


def _baked(scene, armature, monkeypatch, record):
    """The bake's error norm per frame (after each frame's step); ``record(H, error, q, dt, limits, law, rest,
    result)`` is told of every step of the law."""
    original = session_module.servo_step

    def recording(H, error, q, dt, limits, law, *rest):
        result = original(H, error, q, dt, limits, law, *rest)
        record(H, error, q, dt, limits, law, rest, result)
        return result

    monkeypatch.setattr(session_module, "servo_step", recording)
    job = Bake(scene, armature, 1, FRAMES, bpy.context.evaluated_depsgraph_get)
    while not job.done:
        job.advance()
    job.finish()
    return np.array([np.linalg.norm(e) for e in job.errors])


def bake(scene, armature, monkeypatch):
    """The bake's error norm per frame and every step's StepResult (``critical`` also set on a step that
    starts with an axis past its activation threshold)."""
    results = []

    def record(H, error, q, dt, limits, settings, rest, result):
        low, high = limits.thresholds(settings.rho)
        zone = bool(((np.asarray(q) < low) | (np.asarray(q) > high)).any())      # an axis in its critical zone
        results.append(result._replace(critical=result.critical | zone))

    return _baked(scene, armature, monkeypatch, record), results


def _never_rises(norms):
    rises = [(k + 1, norms[k], norms[k + 1]) for k in range(len(norms) - 1) if norms[k + 1] > 1.05 * norms[k] + 1e-4]
    assert not rises, rises


@pytest.mark.parametrize("kinds", list(KINDS))
@pytest.mark.parametrize("rig", list(RIGS))
def test_no_limit_binds_the_error_decays_as_the_paper_says(rig, kinds, monkeypatch):
    scene, armature = build(rig, KINDS[kinds], binding=False)
    norms, results = bake(scene, armature, monkeypatch)
    assert norms[0] > 0.05, norms[0]                     # a real gaze shift, not a target already seen
    _never_rises(norms)
    assert all(r.task_scale == 1.0 and not r.bent for r in results)     # nothing bound
    ideal = norms[0] * (1.0 - GAIN / FPS) ** np.arange(norms.size)
    considered = ideal > 1e-3
    deviation = np.abs(norms[considered] / ideal[considered] - 1.0)
    assert deviation.max() <= 0.05, (deviation.max(), int(np.argmax(deviation)))
    assert norms[-1] < 1e-4, norms[-1]


#: the larger gaze shift's goal (times the suite's angles), and the kinds it is baked with
LARGER_SHIFT, LARGER_SHIFT_KINDS = 1.5, ("point", "polygon", "four_points", "two_points", "sphere_and_point", "line",
                                         "circle")


@pytest.mark.parametrize("kinds", LARGER_SHIFT_KINDS)
@pytest.mark.parametrize("rig", list(RIGS))
def test_a_larger_gaze_shift_still_decays_as_the_paper_says(rig, kinds, monkeypatch):
    """The goal's angles half as large again, no limit binding: the eye's translations the task needs (its
    weak directions, ``split.py``) ask for steps past ``weak_reach`` for many frames. Held there, the error
    lagged (1 - lambda dt)^k by up to 21 % (the Minetest player's four points; 11 % its painting); the reach
    now grows while the steps it holds back move the image as H predicts (``corrector.next_reach_growth``)."""
    scene, armature = build(rig, KINDS[kinds], binding=False, shift=LARGER_SHIFT)
    norms, results = bake(scene, armature, monkeypatch)
    assert norms[0] > 0.05, norms[0]
    _never_rises(norms)
    assert all(r.task_scale == 1.0 and not r.bent for r in results)
    ideal = norms[0] * (1.0 - GAIN / FPS) ** np.arange(norms.size)
    considered = ideal > 1e-3
    deviation = np.abs(norms[considered] / ideal[considered] - 1.0)
    assert deviation.max() <= 0.05, (deviation.max(), int(np.argmax(deviation)))
    assert norms[-1] < 1e-4, norms[-1]


@pytest.mark.parametrize("kinds", list(KINDS))
@pytest.mark.parametrize("rig", list(RIGS))
def test_no_limit_binds_the_human_gaze_lands_within_its_shift_and_holds(rig, kinds, monkeypatch):
    """The human style (issue 13): the error follows the shift's minimum-jerk course, so it is below
    10 % of its start within the shift's duration plus two frames (2 % for one point: the weak
    directions of several points, their depth and size, come after at the gain), never rises, and
    converges."""
    from addon.servo.gaze_shift import amplitude, shift_duration
    scene, armature = build(rig, KINDS[kinds], binding=False, style="HUMAN")
    norms, results = bake(scene, armature, monkeypatch)
    assert norms[0] > 0.05, norms[0]
    _never_rises(norms)
    landed = int(np.ceil(shift_duration(amplitude(np.array([norms[0]]), 1)) * FPS)) + 2
    assert norms[landed] < (0.02 if kinds == "point" else 0.1) * norms[0], (landed, norms[:landed + 1])
    assert norms[-1] < 1e-4, norms[-1]


#: (style, method): the paper's law and the human gaze, each with every scheme
#: (with GRADIENT, the human gaze lands with joints deep in their zones; eq. 8's push out of them in the
#: null space drifted the image by its second order, 7e-4 -> 1.9e-3 over ten frames on Rigify's four
#: points, until the bake corrected each step by its measured drift: ``servo/corrector.py``)
STYLES = [("PAPER", "NONE"), ("PAPER", "GRADIENT"), ("PAPER", "REDUNDANCY"),
          ("HUMAN", "NONE"), ("HUMAN", "GRADIENT"), ("HUMAN", "REDUNDANCY")]


@pytest.mark.parametrize("style, method", STYLES)
@pytest.mark.parametrize("kinds", ["four_points", "sphere_and_point", "polygon", "line_and_point", "circle", "cylinder"])
@pytest.mark.parametrize("rig", list(RIGS))
def test_joint_limits_bind_no_step_is_bent_and_it_still_converges(rig, kinds, style, method, monkeypatch):
    scene, armature = build(rig, KINDS[kinds], binding=True, method=method, style=style)
    norms, results = bake(scene, armature, monkeypatch)
    assert norms[0] > 0.05, norms[0]
    _never_rises(norms)
    held = [r for r in results if r.saturated.any() or r.critical.any()]
    assert held, "no limit bound: the test would not test binding"
    assert all(0.0 <= r.task_scale <= 1.0 and not r.bent for r in results)
    assert norms[-1] < 2e-3, norms[-1]


#: rad/s: speed limits the steps toward the goal pose run into (the goal is 0.2-0.5 rad of joint motion away)
SLOW_BODY_SPEED, SLOW_EYE_SPEED = 0.04, 0.1


@pytest.mark.parametrize("style", ["PAPER", "HUMAN"])
@pytest.mark.parametrize("kinds", ["four_points", "sphere_and_point", "polygon"])
@pytest.mark.parametrize("rig", list(RIGS))
def test_speed_limits_bind_the_task_is_scaled_as_a_whole_never_bent(rig, kinds, style, monkeypatch):
    """The issue-10 rule where limits bind, on real rigs: the steps the speed limits cut report
    ``task_scale`` < 1 and move the image by that share of the unlimited law's step, H q' = s H q'_free
    (the task's direction kept, as ``tests/servo/test_split.py`` checks on the core alone); none is bent."""
    from addon.servo import JointLimits, servo_step
    scene, armature = build(rig, KINDS[kinds], binding=False, style=style)
    settings = armature.eye_servo
    settings.body_speed, settings.eye_speed = SLOW_BODY_SPEED, SLOW_EYE_SPEED
    steps = []

    def record(H, error, q, dt, limits, law, rest, result):
        free = servo_step(H, error, q, dt, JointLimits.unlimited(limits.size), law, *rest)
        steps.append((np.asarray(H), result, free))

    norms = _baked(scene, armature, monkeypatch, record)
    _never_rises(norms)
    scaled = [(H, result, free) for H, result, free in steps if result.task_scale < 1.0]
    assert len(scaled) >= 3, [round(result.task_scale, 3) for _, result, _ in steps]
    assert not any(result.bent for _, result, _ in steps)
    for H, result, free in scaled:
        wanted = H.dot(free.velocity)
        np.testing.assert_allclose(H.dot(result.velocity), result.task_scale * wanted,
                                   atol=1e-6 * (1.0 + float(np.abs(wanted).max())))
    assert norms[-1] < 2e-3, norms[-1]


def test_a_target_that_moves_with_the_head_is_refused_and_nothing_changes(empty_scene):
    """No law can reduce this error: the ball is parented to the eye camera, 20 cm to its side."""
    from addon.rig.keys import channel_key_state
    from rigs import rig_with_ball
    armature, camera, ball = rig_with_ball(empty_scene)
    ball.parent = camera
    ball.matrix_parent_inverse = Matrix.Identity(4)
    ball.location = (0.2, 0.0, -1.0)
    bpy.context.view_layer.update()
    keys = channel_key_state(armature)
    pose = [tuple(b.matrix_basis.col[c]) for b in armature.pose.bones for c in range(4)]
    with pytest.raises(RuntimeError, match="Nothing baked: the image error did not come down"):
        bpy.ops.eye_servo.bake(frame_start=1, frame_end=30)       # (an operator's ERROR, in background)
    status = armature.eye_servo.status
    assert status.startswith("Nothing baked: the image error did not come down"), status
    assert "the target moves with the head" in status
    assert channel_key_state(armature).keys() == keys.keys()
    assert [tuple(b.matrix_basis.col[c]) for b in armature.pose.bones for c in range(4)] == pose
    assert "eye_servo_error" not in armature.keys()


def test_a_bake_too_short_for_its_gain_finishes_and_says_the_error_left(empty_scene):
    from rigs import rig_with_ball
    armature, _, _ = rig_with_ball(empty_scene)
    armature.eye_servo.gaze_style = "PAPER"             # (a human gaze shift lands within 10 frames)
    armature.eye_servo.gain = 0.5                       # 10 frames at 30 fps: 15 % of the way
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=10) == {"FINISHED"}
    status = armature.eye_servo.status
    assert status.startswith("the image error is still "), status
    assert f"{armature.eye_servo.error_norm:.3g} at the last frame" in status
    armature.eye_servo.gain = 6.0                       # the same scene, converged: nothing to say
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    assert armature.eye_servo.status == "" and armature.eye_servo.error_norm < 0.01


@pytest.mark.parametrize("exact", [False, True])
def test_passive_perception_bakes_on_both_paths_with_the_drift_correction(empty_scene, exact):
    """The drift correction measures what the step servoed on: with passive perception that is the
    target it chose, on the own kinematics and through Blender's depsgraph alike (review: the
    depsgraph path measured every target and the correction's arrays did not match)."""
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(__file__))), "sample_scenes"))
    from sample_scenes import scenarios
    from addon.sample.humanoid import add_ball as sample_ball
    tracking = scenarios.build_tracking(False)
    armature, settings = tracking.armature, tracking.armature.eye_servo
    second = settings.targets.add()
    second.kind, second.object = "POINT", sample_ball(tracking.scene, "Ball2", (-0.3, -1.6, 1.5), 0.1)
    settings.behavior.enabled = True
    job = Bake(tracking.scene, armature, 41, 60, bpy.context.evaluated_depsgraph_get, exact=exact)
    assert job.use_model is not exact
    while not job.done:
        job.advance()
    job.finish()
    assert len(job.errors) == 20 and all(np.isfinite(e).all() for e in job.errors)


def test_a_point_kept_on_a_line_keeps_one_row_out_of_view_and_the_new_kinds_behind_are_refused(empty_scene):
    """An On a Line target behind the eye turns the chain round with one row, as in view (the bake's
    rows never change); a circle, a line or a pole behind the eye is refused, saying so (their image
    would be a mirror of one in front)."""
    scene, armature = build("humanoid", KINDS["point_on_line"], binding=False)
    camera = armature.eye_servo.camera
    target = armature.eye_servo.targets[0]
    target.object.location = camera.matrix_world @ Vector((0.3, 0.1, 2.5))          # behind the eye
    target.desired_line = (0.2, 0.5, 0.8, 0.55)
    original = session_module.servo_step
    try:
        norms, _ = bake(scene, armature, _NoPatch())
    finally:
        session_module.servo_step = original
    assert norms[0] > 1.0 and norms[-1] < 0.05 * norms[0], (norms[0], norms[-1])      # turned round to it
    import bmesh
    for kind, maker in (("CIRCLE", lambda bm: bmesh.ops.create_circle(bm, cap_ends=True, radius=0.2, segments=12)),
                        ("LINE", _edge)):
        obj = mesh_object(scene, f"Behind{kind}", maker, camera.matrix_world @ Matrix.Translation((0.0, 0.0, 2.0)))
        target.kind, target.object, target.relation = kind, obj, "AT"
        with pytest.raises(RuntimeError, match="is behind the eye"):
            bpy.ops.eye_servo.bake(frame_start=1, frame_end=5)


class _NoPatch:
    """``bake``'s monkeypatch, when the step need not be recorded."""

    def setattr(self, obj, name, value):
        setattr(obj, name, value)
