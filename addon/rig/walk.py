"""Step the feet under a root that walks: the procedural walk of locomotion (section 4.2).

When the servo moves the root (Walk on, e.g. to look closely at a distant ball), the legs
would glide along with it. ``step_feet`` reads the hips' path over the baked frames, plans
footholds that never slide (``gait.plan_feet``), bends each knee to reach its foothold
(``gait.two_bone_knee``), turns that into the thigh and shin rotations of each leg, and keys
them (generated keys, replaced only inside the range); a foot bone (the shin's child at its
ankle) keeps its rest orientation relative to the body (the bone the thighs hang from): level
on flat ground while the body stays upright. A foothold keeps the foot's offset from its hip
in world axes, so on a turning path the feet do not turn with the body; the legs' own rotation
locks and limits are not applied. Any two-bone leg works: the legs are
named by ``thigh_left``/``shin_left``/``thigh_right``/``shin_right`` on the rig's settings;
the shin's tail is the ankle. The knee bends the way it is bent in the rest pose (or, for a
straight leg, toward the armature's front, -Y).
"""

from typing import NamedTuple

import numpy as np
from mathutils import Matrix, Vector

from ..gait import plan_feet, two_bone_knee
from .errors import RigError
from .keys import replace_keys
from .kinematics import affine_inverse
from .paths import bone_path
from .pose import channel_values, rotation_data_path

LEG_PROPERTIES = ("thigh_left", "shin_left", "thigh_right", "shin_right")
#: How far ahead of the body a foot lands, in steps (``gait.plan_feet``'s lead).
LEAD = 0.6
#: Shortest reach (m) a leg needs to step at all: a leg straight at rest cannot move its foot.
MIN_REACH = 0.02


class WalkReport(NamedTuple):
    steps: int                 # footholds taken
    travel: float              # metres the hips travelled (horizontal)
    unreached: int             # frames where a foot could not reach its foothold (leg straight)
    plan: object               # the gait.FootPlan (ankle targets, planted flags, steps), world space
    step_length: float         # the step length used (the rig's, or shorter if its legs cannot reach that far)


def leg_bones(armature, settings):
    """(thigh, shin) names of the left and right legs, or None when none is set; RigError if half set."""
    names = [getattr(settings, prop) for prop in LEG_PROPERTIES]
    if not any(names):
        return None
    bones = armature.pose.bones
    for prop, name in zip(LEG_PROPERTIES, names):
        if name not in bones:
            raise RigError(f"the walk's {prop.replace('_', ' ')} bone '{name}' is not in '{armature.name}'")
    for thigh, shin in (names[:2], names[2:]):
        if bones[shin].parent is None or bones[shin].parent.name != thigh:
            raise RigError(f"the walk needs '{shin}' to be a child of '{thigh}' (a two-bone leg)")
    return (names[0], names[1]), (names[2], names[3])


def guess_legs(armature):
    """Leg bone names by the usual conventions (ours and Rigify's 'thigh.L', 'shin.L'; 'LeftUpLeg' ...)."""
    bones = armature.pose.bones
    for thigh, shin in (("thigh.{}", "shin.{}"), ("{}UpLeg", "{}Leg"), ("{}_thigh", "{}_shin")):
        for left, right in (("L", "R"), ("Left", "Right"), ("l", "r")):
            names = (thigh.format(left), shin.format(left), thigh.format(right), shin.format(right))
            if all(name in bones for name in names):
                return names
    return None


def _aim(base, direction):
    """``base`` (4x4, armature space) turned about its head so its Y axis points along ``direction``."""
    y = base.to_3x3() @ Vector((0.0, 1.0, 0.0))
    turn = y.rotation_difference(Vector(direction)).to_matrix().to_4x4()
    head = base.translation.copy()
    aimed = turn @ base.to_3x3().to_4x4()
    aimed.translation = head
    return aimed


def _rest_bend(armature, thigh, shin):
    """The way the knee points at rest (armature space), or the front (-Y) for a straight leg."""
    bones = armature.data.bones
    hip, knee, ankle = (np.array(bones[thigh].head_local), np.array(bones[shin].head_local),
                        np.array(bones[shin].tail_local))
    leg = (ankle - hip) / np.linalg.norm(ankle - hip)
    off = (knee - hip) - ((knee - hip) @ leg) * leg
    return off / np.linalg.norm(off) if np.linalg.norm(off) > 1e-4 else np.array([0.0, -1.0, 0.0])


def leg_reach(armature, legs):
    """How far (m) each foot can reach ahead of or behind its hip at the rest hip height: the
    smaller of sqrt((thigh + shin)^2 - d^2), d the rest hip-ankle distance."""
    bones = armature.data.bones
    reaches = []
    for thigh, shin in legs:
        length = bones[thigh].length + bones[shin].length
        rest = (bones[shin].tail_local - bones[thigh].head_local).length
        reaches.append(max(0.0, length * length - rest * rest) ** 0.5)
    return min(reaches)


def foot_of(armature, shin):
    """The shin's child that starts at its tail (the foot), if any."""
    bone = armature.data.bones[shin]
    for child in bone.children:
        if (child.head_local - bone.tail_local).length < 1e-4 * max(bone.length, 1e-3) + 1e-5:
            return child.name
    return None


def walk_bones(armature, legs):
    """Every bone the walk keys: the thighs, the shins and the feet they have."""
    names = [name for leg in legs for name in leg]
    return names + [foot for foot in (foot_of(armature, shin) for _, shin in legs) if foot]


def user_leg_keys(armature, settings, frame_start, frame_end):
    """'bone frame' of the first leg key in the range that is not a generated one (the walk would
    replace it), or None. Only for legs that are set."""
    from .keys import find_fcurve
    legs = leg_bones(armature, settings)
    if legs is None:
        return None
    for name in walk_bones(armature, legs):
        for path in ("rotation_quaternion", "rotation_euler", "rotation_axis_angle"):
            for index in range(4):
                fcurve = find_fcurve(armature, bone_path(name, path), index)
                for point in fcurve.keyframe_points if fcurve is not None else ():
                    if frame_start - 1e-3 <= point.co[0] <= frame_end + 1e-3 and point.type != "GENERATED":
                        return f"'{name}' at frame {point.co[0]:g}"
    return None


def step_feet(scene, armature, frames, step_length=None, lift=0.05):
    """Plan and key the legs' steps over ``frames`` (the baked range); returns a ``WalkReport``.

    Reads the hips (thigh heads) at each frame from the evaluated pose: the root's keys must
    already be written.
    """
    legs = leg_bones(armature, armature.eye_servo)
    if legs is None:
        return None
    step_length = armature.eye_servo.step_length if step_length is None else step_length
    # a planted foot goes from LEAD steps ahead of the body to LEAD steps behind: keep that within reach
    step_length = min(step_length, 0.95 * leg_reach(armature, legs) / LEAD)
    frames = [int(f) for f in frames]
    original = scene.frame_current
    world = np.array(armature.matrix_world)
    pose = armature.pose.bones
    hips = {thigh: [] for thigh, _ in legs}
    parents = {thigh: [] for thigh, _ in legs}
    try:
        for frame in frames:
            scene.frame_set(frame)
            for thigh, _ in legs:
                hips[thigh].append(np.array(pose[thigh].head))
                parent = pose[thigh].parent
                parents[thigh].append(parent.matrix.copy() if parent is not None else Matrix.Identity(4))
    finally:
        scene.frame_set(original)
    # where the feet stand at the start: the legs at rest, carried by the body at the first frame
    # (not their evaluated pose, which may be an earlier walk's keys caught mid-step)
    bones = armature.data.bones
    ankles0 = []
    for thigh, shin in legs:
        parent_rest = bones[thigh].parent.matrix_local if bones[thigh].parent else Matrix.Identity(4)
        carried = parents[thigh][0] @ parent_rest.inverted()
        ankles0.append(np.array(carried @ bones[shin].tail_local))

    def to_world(points):
        return np.asarray(points) @ world[:3, :3].T + world[:3, 3]

    plan = plan_feet(to_world(hips[legs[0][0]]), to_world(hips[legs[1][0]]), to_world(ankles0[0]),
                     to_world(ankles0[1]), step_length=step_length, lead=LEAD, lift=lift)
    inverse = affine_inverse(world)
    unreached = 0
    for (thigh, shin), ankles in zip(legs, (plan.left, plan.right)):
        ankles = ankles @ inverse[:3, :3].T + inverse[:3, 3]          # back to armature space
        bones = armature.data.bones
        thigh_length, shin_length = bones[thigh].length, bones[shin].length
        hip_path = np.array(hips[thigh])
        parent_rest_inverse = (bones[thigh].parent.matrix_local if bones[thigh].parent else Matrix.Identity(4)).inverted()
        rest_bend = Vector(_rest_bend(armature, thigh, shin))
        bend = np.array([(m @ parent_rest_inverse).to_3x3() @ rest_bend for m in parents[thigh]])   # turns with the body
        knees, reached = two_bone_knee(hip_path, ankles, thigh_length, shin_length, bend)
        unreached += int(np.count_nonzero(~reached))
        thigh_rest, shin_rest = bones[thigh].matrix_local, bones[shin].matrix_local
        parent_rest = bones[thigh].parent.matrix_local if bones[thigh].parent else Matrix.Identity(4)
        foot = foot_of(armature, shin)
        rows = {thigh: [], shin: []}
        previous = {thigh: None, shin: None}
        if foot is not None:
            rows[foot], previous[foot] = [], None
            foot_rest = bones[foot].matrix_local
        for i in range(len(frames)):
            thigh_base = parents[thigh][i] @ parent_rest.inverted() @ thigh_rest
            thigh_pose = _aim(thigh_base, knees[i] - hip_path[i])
            shin_base = thigh_pose @ thigh_rest.inverted() @ shin_rest
            shin_pose = _aim(shin_base, ankles[i] - knees[i])
            posed_bones = [(thigh, thigh_base, thigh_pose), (shin, shin_base, shin_pose)]
            if foot is not None:                          # the foot stays as the body carries it: flat
                foot_base = shin_pose @ shin_rest.inverted() @ foot_rest
                level = parents[thigh][i] @ parent_rest.inverted() @ foot_rest
                posed_bones.append((foot, foot_base, level))
            for name, base, posed in posed_bones:
                basis = (base.inverted() @ posed).to_3x3()
                previous[name] = channel_values(basis, pose[name].rotation_mode, previous[name])
                rows[name].append(previous[name])
        for name, values in rows.items():
            mode = pose[name].rotation_mode
            path = bone_path(name, rotation_data_path(mode))
            values = np.array(values)
            for index in range(values.shape[1]):
                replace_keys(armature, path, index, frames, values[:, index], group_name=name)
    mid = 0.5 * (to_world(hips[legs[0][0]]) + to_world(hips[legs[1][0]]))
    travel = float(np.sum(np.linalg.norm(np.diff(mid[:, :2], axis=0), axis=1)))
    scene.frame_set(original)
    return WalkReport(len(plan.steps), travel, unreached, plan, step_length)
