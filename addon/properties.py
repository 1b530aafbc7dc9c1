"""Per-rig settings, stored on the armature object as ``Object.eye_servo`` (the scripting contract).

``EyeServoRig`` holds the eye camera, the chain's root and eye bones, the law's
parameters and the targets; ``EyeServoTarget`` one thing the eye must see and where.
Desired positions are camera-view fractions as ``world_to_camera_view`` gives them:
(0.5, 0.5) is the image centre, (0, 0) its bottom-left corner.
"""

import bpy
from bpy.props import (
    BoolProperty, CollectionProperty, EnumProperty, FloatProperty, FloatVectorProperty,
    IntProperty, PointerProperty, StringProperty,
)

APPROACHES = (
    ("TWO_PHASE", "Walk, Then Look",
     "The paper's strategy: centre the sphere while walking toward it, then match its size (the body does not lean in)"),
    ("DIRECT", "All at Once", "Centre and size from the start: the chain may lean toward the sphere before the root walks"),
)
TARGET_KINDS = [
    ("POINT", "Point", "See the object's origin at the desired position"),
    ("SPHERE", "Sphere", "See the object's bounding sphere centred at the desired position with the desired apparent size"),
    ("SPHERE_CENTRE", "Sphere Centre", "See the object's bounding sphere centred at the desired position, any size"),
    ("POLYGON", "Polygon", "See the mesh's corners (e.g. a painting's four) at the desired corners"),
    ("LINE", "Line", "See a line (the mesh's selected edge or first edge, a curve's first two points, or the line "
     "between two objects) on the desired image line"),
    ("CIRCLE", "Circle", "See a circle or disc (a mesh: a clock face, a plate) as the desired ellipse"),
    ("CYLINDER", "Cylinder", "See a cylinder's two outlines (a pole, a trunk: a mesh, or the object's Z axis with a "
     "radius) on the two desired image lines"),
]
#: how a target is seen against its desired image feature
TARGET_RELATIONS = [
    ("AT", "At", "The target's feature at the desired one (a point at a point, a line on a line, a circle as an ellipse)"),
    ("ON_LINE", "On a Line", "Point or sphere centre: anywhere on the desired image line (keep a ball on the horizon)"),
]

LIMIT_METHODS = [
    ("NONE", "None", "Only the hard limits: no joint ever crosses its limit, but joints may run into them"),
    ("GRADIENT", "Gradient", "Push joints out of the zone near their limits with a cost gradient (paper eq. 7-8)"),
    ("REDUNDANCY", "Redundancy", "Brake joints that move toward a limit, using the chain's spare freedom (paper eq. 9-12)"),
]


class EyeServoTarget(bpy.types.PropertyGroup):
    """One visual target: what to see (an object, as a feature) and where (desired image position)."""

    kind: EnumProperty(name="Kind", items=TARGET_KINDS, default="POINT",
                       description="Which image feature of the object the eye servoes on")
    object: PointerProperty(name="Object", type=bpy.types.Object,
                            description="The scene object this target follows, read every frame")
    second_object: PointerProperty(name="To", type=bpy.types.Object,
                                   description="Line: the line from Object's origin to this object's origin "
                                   "(empty: Object's own edge or curve)")
    desired: FloatVectorProperty(name="Desired", size=2, default=(0.5, 0.5), soft_min=0.0, soft_max=1.0,
                                 description="Where the eye must see the target, as fractions of the camera view: (0.5, 0.5) is the centre, (0, 0) the bottom-left corner")
    desired_radius: FloatProperty(name="Desired Size", default=0.1, min=0.001, soft_max=0.5,
                                  description="Sphere: apparent radius to see, as a fraction of the image width")
    radius: FloatProperty(name="Radius", default=0.0, min=0.0, unit="LENGTH",
                          description="Sphere: radius of the object's sphere in metres (0: its bounding sphere)")
    desired_corners: FloatVectorProperty(name="Desired Corners", size=8,
                                         default=(0.35, 0.35, 0.65, 0.35, 0.65, 0.65, 0.35, 0.65),
                                         description="Polygon: desired positions (view fractions) of the first four corners, in the mesh's vertex order")
    relation: EnumProperty(name="Relation", items=TARGET_RELATIONS, default="AT",
                           description="How the target is seen against its desired image feature")
    desired_line: FloatVectorProperty(name="Desired Line", size=4, default=(0.2, 0.5, 0.8, 0.5), soft_min=0.0,
                                      soft_max=1.0, description="Line, or a point On a Line: the desired image line "
                                      "through two points (x1, y1, x2, y2), view fractions")
    desired_lines: FloatVectorProperty(name="Desired Outlines", size=8, default=(0.45, 0.2, 0.45, 0.8, 0.55, 0.2, 0.55, 0.8),
                                       soft_min=0.0, soft_max=1.0, description="Cylinder: the desired image lines of "
                                       "its two outlines, two points each (view fractions)")
    desired_ellipse: FloatVectorProperty(name="Desired Ellipse", size=3, default=(0.1, 0.05, 0.0),
                                         description="Circle: the desired ellipse's semi-axes (fractions of the image "
                                         "width) and the angle of its long axis from the image's x axis (radians, "
                                         "counter-clockwise); its centre is Desired")
    weight: FloatProperty(name="Weight", default=1.0, min=0.0, soft_max=10.0,
                          description="How much this target counts against the others")
    enabled: BoolProperty(name="Enabled", default=True, description="Servo on this target")


BEHAVIOR_MODES = (("IDLE", "Idle", "No target: the rest motion plays"),
                  ("ATTEND", "Attend", "Looking at the target on top of the stack"))
BEHAVIOR_SUBS = (("NONE", "-", "Idle: no sub-state"),
                 ("GAZE", "Gaze", "Turning toward the target until its error is below the threshold"),
                 ("DWELL", "Dwell", "Looking at the target for the dwell time"),
                 ("RELEASE", "Release", "Letting the target go before the next one"))


class EyeServoBehavior(bpy.types.PropertyGroup):
    """Passive perception (section 5.2): targets entering the view are stacked and looked at in turn."""

    enabled: BoolProperty(name="Passive Perception", default=False,
                          description="Look only at targets that enter the field of view, newest first, each until it has "
                                      "been seen for the dwell time; between them, go back to the rest motion (with Layer "
                                      "Over Motion; without it, to the pose the chain had at the start)")
    threshold: FloatProperty(name="Seen Below", default=0.01, min=1e-4, soft_max=0.2, precision=4,
                             description="Image error (fraction of the image) below which the target counts as looked at")
    dwell_time: FloatProperty(name="Dwell", default=1.0, min=0.0, soft_max=10.0, unit="TIME_ABSOLUTE",
                              description="How long a target is looked at, once seen, before it is released")
    release_time: FloatProperty(name="Release", default=0.3, min=0.0, soft_max=5.0, unit="TIME_ABSOLUTE",
                                description="Pause after a release before the next target is looked at")
    rearm_time: FloatProperty(name="Re-arm", default=0.5, min=0.0, soft_max=10.0, unit="TIME_ABSOLUTE",
                              description="How long a released target must leave the view before it can draw the eye again")
    mode: EnumProperty(name="State", items=BEHAVIOR_MODES, default="IDLE", description="Top-level state of the behaviour")
    sub: EnumProperty(name="Sub-state", items=BEHAVIOR_SUBS, default="NONE", description="Sub-state while attending")
    active: IntProperty(name="Looking At", default=-1, min=-1, description="Index of the target looked at (-1: none)")
    state: StringProperty(name="Machine State", default="",
                          description="The state machine's data (stack, timers, seen targets), as JSON; empty: start afresh")


GAZE_STYLES = [
    ("HUMAN", "Human", "The eye lands on the target first along a saccade's time course (its duration grows with "
                       "the shift), then comes back to the middle of its range while the head and trunk take over"),
    ("PAPER", "Paper", "The paper's plain law: the image error decreases as exp(-gain t), the chain shares the shift "
                       "by the weights alone"),
]


class EyeServoRig(bpy.types.PropertyGroup):
    """The Eye Servo settings of one armature."""

    # No ``poll`` callback here: the bpy 4.2 module crashes at exit with one (the rig layer
    # checks that the object is a camera instead).
    camera: PointerProperty(name="Eye Camera", type=bpy.types.Object,
                            description="The camera parented to the eye bone: what the character sees")
    right_camera: PointerProperty(name="Right Eye Camera", type=bpy.types.Object,
                                  description="Two eyes: the camera parented to the right eye bone (the Eye Camera "
                                  "then is the left eye's, and the Eye Bone the head both eyes hang from); empty: one eye")
    root_bone: StringProperty(name="Root Bone", description="First bone of the servoed chain (e.g. the abdomen)")
    eye_bone: StringProperty(name="Eye Bone", description="Bone that carries the eye camera; last bone of the chain")
    gain: FloatProperty(name="Gain", default=3.0, min=0.01, soft_max=20.0, unit="NONE",
                        description="How fast the image error decreases (lambda, per second): the error shrinks as exp(-gain * t). "
                                    "A frame can do at most the whole error: above the frame rate the servo uses the frame rate")
    gaze_style: EnumProperty(name="Gaze", items=GAZE_STYLES, default="HUMAN",
                             description="How a gaze shift moves: as a person's (the eye lands first along a saccade's "
                                         "time course, then recentres while the head takes over) or as the paper's plain law")
    recentre_rate: FloatProperty(name="Eye Recentring", default=3.0, min=0.0, soft_max=10.0, unit="NONE",
                                 description="Human gaze: how fast the eye comes back to the middle of its range while the "
                                             "gaze holds (per second; the head and trunk take over the gaze). 0: never")
    limit_method: EnumProperty(name="Joint Limits", items=LIMIT_METHODS, default="REDUNDANCY",
                               description="How joints are kept away from the limits of their Limit Rotation constraints")
    rho: FloatProperty(name="Zone", default=0.1, min=0.01, max=0.45, subtype="FACTOR",
                       description="Width of the zone near each limit where avoidance starts, as a fraction of the joint's range")
    rho1: FloatProperty(name="Stop Zone", default=0.03, min=0.0, max=0.44, subtype="FACTOR",
                        description="Redundancy: width of the zone where a joint moving toward its limit stops, as a fraction of its range")
    feedforward: BoolProperty(name="Feed-forward", default=True,
                              description="Anticipate the target's own motion, so a moving target is tracked without lag")
    use_root_translation: BoolProperty(name="Walk", default=False,
                                       description="Let the root bone translate (locomotion) as well as the chain rotate")
    approach: EnumProperty(name="Approach", default="TWO_PHASE", items=APPROACHES,
                           description="With Walk on and a sphere target: how the eye gets close enough to see it as big as wanted")
    thigh_left: StringProperty(name="Left Thigh", description="Walk: the left leg's upper bone (its child is the shin); empty: the feet are not stepped")
    shin_left: StringProperty(name="Left Shin", description="Walk: the left leg's lower bone; its tail is the ankle")
    thigh_right: StringProperty(name="Right Thigh", description="Walk: the right leg's upper bone")
    shin_right: StringProperty(name="Right Shin", description="Walk: the right leg's lower bone; its tail is the ankle")
    step_length: FloatProperty(name="Step Length", default=0.3, min=0.05, soft_max=1.0, unit="LENGTH",
                               description="Walk: distance between successive footholds (left to right)")
    body_weight: FloatProperty(name="Body Weight", default=0.3, min=0.001, soft_max=10.0,
                               description="How readily the root bone turns, against the eye (the weights vary geometrically along the chain)")
    eye_weight: FloatProperty(name="Eye Weight", default=3.0, min=0.001, soft_max=10.0,
                              description="How readily the eye bone turns, against the root")
    body_speed: FloatProperty(name="Body Speed", default=2.0, min=0.01, soft_max=20.0, unit="ROTATION",
                              description="Fastest turn of the root bone (per second); the speed limit varies linearly up the chain")
    eye_speed: FloatProperty(name="Eye Speed", default=12.0, min=0.01, soft_max=50.0, unit="ROTATION",
                             description="Fastest turn of the eye bone (per second): eye saccades are fast")
    walk_speed: FloatProperty(name="Walk Speed", default=1.4, min=0.01, soft_max=5.0, unit="VELOCITY",
                              description="Fastest root translation (metres per second) when Walk is on")
    live: BoolProperty(name="Live", default=False,
                       description="Servo this rig while the timeline plays (frame-change handler)")
    record: BoolProperty(name="Record", default=False,
                         description="While live, key the chain every frame")
    show_overlay: BoolProperty(name="Overlay", default=True,
                               description="Draw the desired (red) and current (green) features when looking through the eye camera")
    use_scene_range: BoolProperty(name="Scene Range", default=True,
                                  description="Bake and clear over the scene's frame range (its preview range when that is on)")
    use_layer: BoolProperty(name="Layer Over Motion", default=False,
                            description="Bake the gaze as an NLA layer over the motion the rig already has (a walk, motion capture): "
                                        "its keys stay untouched, and muting the 'Eye Servo Gaze' track gives them back")
    bake_start: IntProperty(name="Start", default=1, description="First frame to bake when not using the scene range")
    bake_end: IntProperty(name="End", default=250, description="Last frame to bake when not using the scene range")
    targets: CollectionProperty(type=EyeServoTarget)
    behavior: PointerProperty(type=EyeServoBehavior)
    active_target: IntProperty(name="Active Target", default=0, min=0)
    found: StringProperty(name="Found", description="What Set Up Eye found on this rig and how it placed "
                          "the eye camera (change the bones above and press Update Chain)")
    status: StringProperty(name="Status", description="The last problem found, in plain words (empty when all is well)")
    error_norm: FloatProperty(name="Image Error", default=0.0,
                              description="Norm of the image error at the last servo step (normalized image units)")
    last_frame: IntProperty(name="Last Frame", default=-1, description="Frame of the last live servo step (internal)")


CLASSES = (EyeServoTarget, EyeServoBehavior, EyeServoRig)


def register():
    bpy.types.Object.eye_servo = PointerProperty(type=EyeServoRig)


def unregister():
    del bpy.types.Object.eye_servo
