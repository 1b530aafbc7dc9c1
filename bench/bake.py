"""Benchmark of Bake Gaze against Blender's own alternative (not a test): prints one line per case.

    bake frames=250 ours_s=0.031 native_s=0.042 ratio=0.745
    bake rig=rigify case=point frames=250 ours_s=... native_s=... ratio=...
    bake rig=rigify case=point_parent|point_child_of|sphere_point|polygon frames=250 ... (see ``CASES``)

* ours: the wall time of ``bpy.ops.eye_servo.bake(frame_start=1, frame_end=250)`` on the
  sample scene of ``sample_scenes/demo.py`` (9-DoF humanoid, eye camera, a POINT target on
  the ball), the ball keyed at 1, 40, 120 and 250 so it moves over the whole range.
* native: what an animator would do today without the add-on on the same scene: Damped
  Track constraints on the chain bones, then Bake Action (``nla.bake``, visual keying) of
  those bones over the same frames.
* rig=rigify: the same comparison on Blender's Rigify human metarig (159 bones, quaternion
  rotations, no limits; the issue's speed targets were measured on it): eye on the head bone
  ``spine.006``, chain from ``spine.001`` (6 bones, 18 DoF), the eye camera made by
  ``eye_servo.setup`` (middle of the head, looking where the character faces), a ball keyed as
  the sample's, at the same offsets from the eye (about 1.5 m in front of it), a POINT target;
  native: Damped Track on the same 6 bones (``RIGIFY_TRACK``). Rigify is enabled for each build
  (factory settings disable it) and disabled before exit, with the add-on unregistered.

Each side runs on its own fresh scene (factory settings, rebuilt), best of 5 runs, the two
sides taking turns (this machine runs faster and slower by spells of a few seconds). Extra
lines start with ``#``: Blender's version, whether our bake used its own kinematics (the
model path) or the depsgraph and whether it changed frame every frame (it does not when the
targets move by their own F-Curves, ``addon/rig/trajectory.py``), the operator's report, and
where our bake's time goes (``# parts``: its start, each frame after the first, and its finish,
each timed alone), with,
for reference, the general path's kinematics and law per frame. Target (the issue): ratio <= 0.35.
With ``--profile`` it also prints (as ``#`` lines) the time per frame of the add-on's main
functions (wrapped in place) and a cProfile of one of our bakes on the sample rig
(``--profile=rigify``: on the metarig; both options may be given). ``--cases=a,b`` runs those Rigify
cases only, besides the sample rig and the point case.

    .venv/bin/python bench/bake.py [--profile] [--profile=rigify] [--cases=point,polygon] [--style=PAPER]
"""

import contextlib
import math
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import bpy  # noqa: E402

FRAMES = (1, 250)
#: the gaze style of our rigs (``--style=PAPER``: the paper's plain law; default: the add-on's default)
STYLE = next((a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--style=")), None)
RUNS = 5
#: Per rig: why our bake changed frame every frame (None: it did not).
FRAME_REASONS = {}
#: The ball's keys: still 1-40, to BALL_END by 120 (as the demo), then to BALL_LAST by 250.
BALL_LAST = (-0.5, -1.6, 1.45)

#: Native rig: Damped Track (TRACK_Y, the bone's Y axis toward the ball) on the chain bones
#: that have free rotation axes: abdomen, spine, neck and eye (the head is locked, the servo
#: keys it but never moves it). The eye's Y axis points forward, so it aims at the ball; the
#: abdomen, spine and neck point up, so full influence would lay the torso down toward the
#: ball: an animator gives them a small influence (a lean toward the target), the usual
#: distributed look-at. Influences change the pose, not the cost of the evaluation.
NATIVE_TRACK = (("abdomen", 0.1), ("spine", 0.1), ("neck", 0.25), ("eye", 1.0))

#: Rigify's human metarig: eye (camera) on the head bone, chain from the lower spine.
RIGIFY_EYE, RIGIFY_ROOT = "spine.006", "spine.001"
#: Native rig on the metarig: Damped Track with TRACK_Z on the chain bones spine.001 (spine),
#: spine.002, spine.003 (chest), spine.004, spine.005 (neck) and spine.006 (head). These bones all
#: point up (local Y ~ world +Z) like the sample's spine, so TRACK_Y would swing them to point
#: at the ball (the body laid down toward it); their local +Z is the character's forward (world
#: -Y at rest, roll 0): TRACK_Z turns the face / chest toward the ball, the metarig's equivalent
#: of the sample eye's TRACK_Y. Influences as on the sample rig: full on the head (it carries
#: the eye: it aims at the ball), a quarter on the neck bones, a tenth on the spine bones (a lean,
#: the distributed look-at). The head pivots at its base, 10 cm below the eye camera (the head
#: bone's middle), so the native rig sees the ball about 0.1 of the image below the centre.
#: Influences change the pose, not the cost of the evaluation.
RIGIFY_TRACK_AXIS = "TRACK_Z"
RIGIFY_TRACK = (("spine.001", 0.1), ("spine.002", 0.1), ("spine.003", 0.1),
                ("spine.004", 0.25), ("spine.005", 0.25), ("spine.006", 1.0))


@contextlib.contextmanager
def captured_stdout():
    """Collect what is printed on file descriptor 1 (Python and Blender's C code) into a list of lines."""
    lines = []
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 1)
        try:
            yield lines
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            sink.seek(0)
            lines.extend(sink.read().decode("utf-8", "replace").splitlines())


class Rig:
    """One benchmark case: which rig, its chain and the native Damped Track set-up."""

    def __init__(self, name, root_bone, eye_bone, track, track_axis):
        self.name, self.root_bone, self.eye_bone = name, root_bone, eye_bone
        self.track, self.track_axis = track, track_axis

    def track_text(self):
        return f"Damped Track {self.track_axis} on " + ", ".join(f"{n} ({i:g})" for n, i in self.track)


SAMPLE = Rig("sample", "abdomen", "eye", NATIVE_TRACK, "TRACK_Y")
RIGIFY = Rig("rigify", RIGIFY_ROOT, RIGIFY_EYE, RIGIFY_TRACK, RIGIFY_TRACK_AXIS)


class Built:
    def __init__(self, scene, armature, ball, camera, rig=SAMPLE):
        self.scene, self.armature, self.ball, self.camera = scene, armature, ball, camera
        self.rig = rig


_rigify_enabled = False


def enable_rigify():
    """Blender's bundled Rigify on (``wm.read_factory_settings`` turns it off again)."""
    import addon_utils
    global _rigify_enabled
    _rigify_enabled = True
    if not addon_utils.check("rigify")[1]:
        addon_utils.enable("rigify", default_set=True)
    if not hasattr(bpy.types, "OBJECT_OT_armature_human_metarig_add"):
        raise SystemExit("Rigify did not register (no object.armature_human_metarig_add)")


def disable_rigify():
    """Rigify off, if on: the bpy 4.2 wheel crashes at exit when it is left registered."""
    import addon_utils
    if addon_utils.check("rigify")[1]:
        addon_utils.disable("rigify", default_set=True)


def run(main):
    """``main()``, then Rigify off and the add-on unregistered, whatever happened; exit with main's status.

    The bpy 4.2 wheel still crashes at exit (SIGSEGV) once Rigify was ever registered, even
    disabled (as in ``tests/blender/conftest.py``): there, leave at once with the status.
    """
    import traceback
    status = 0
    try:
        main()
    except SystemExit as exc:
        if isinstance(exc.code, int) or exc.code is None:
            status = exc.code or 0
        else:
            print(exc.code, file=sys.stderr)
            status = 1
    except BaseException:
        traceback.print_exc()
        status = 1
    finally:
        disable_rigify()
        unload_addon()
    sys.stdout.flush()
    sys.stderr.flush()
    if _rigify_enabled and not bpy.app.binary_path and bpy.app.version < (4, 3, 0):
        os._exit(status)
    sys.exit(status)


#: Rigify cases (``bake case=... ratio=...`` lines): what the eye must see, and how the target moves.
#: point: a POINT target on the ball, moved by its own F-Curves (no frame change needed);
#: point_parent: the same ball, moved by a keyed parent empty (its world composed from the parent's
#: F-Curves: no frame change); point_child_of: the ball held by a Child Of constraint to that keyed
#: empty instead (a constraint: the bake must change frame every frame);
#: sphere_point: a SPHERE target on the ball (its size at frame 1 kept) and a POINT on a marker 0.25 m
#: beside it, keyed along with it; polygon: a 0.4 x 0.3 m painting keyed along the ball's path, its
#: four corners wanted centred at their size at frame 1. Native: Damped Track on the same bones toward
#: the ball (the painting for polygon).
CASES = ("point", "point_parent", "point_child_of", "sphere_point", "polygon")


def _camera_view(scene, camera, points):
    from bpy_extras.object_utils import world_to_camera_view
    return [tuple(world_to_camera_view(scene, camera, p))[:2] for p in points]


def _add_case_targets(built, case):
    """The targets of ``case`` on the built metarig scene (see ``CASES``); their desired features from
    the eye's view at frame 1, centred."""
    from mathutils import Vector
    scene, armature, ball, camera = built.scene, built.armature, built.ball, built.camera
    settings = armature.eye_servo
    if case in ("point_parent", "point_child_of"):
        from sample_scenes.humanoid import _fcurves
        carrier = bpy.data.objects.new("Carrier", None)
        scene.collection.objects.link(carrier)
        for curve in _fcurves(ball):          # the ball's keys moved onto its parent (or its Child Of target)
            for point in curve.keyframe_points:
                carrier.location[curve.array_index] = point.co[1]
                carrier.keyframe_insert("location", index=curve.array_index, frame=point.co[0])
        ball.animation_data_clear()
        ball.location = (0.0, 0.0, 0.0)
        if case == "point_parent":
            ball.parent = carrier
        else:
            constraint = ball.constraints.new("CHILD_OF")
            constraint.target = carrier
            constraint.set_inverse_pending = False
            constraint.inverse_matrix.identity()
    if case == "polygon":
        from sample_scenes.humanoid import _fcurves
        bpy.ops.mesh.primitive_plane_add(size=1.0)
        painting = bpy.context.active_object
        painting.name = "Painting"
        painting.scale = (0.4, 0.3, 1.0)
        painting.rotation_euler = (math.pi / 2, 0.0, 0.0)      # facing the character (-Y)
        for curve in _fcurves(ball):
            for point in curve.keyframe_points:
                painting.location[curve.array_index] = point.co[1]
                painting.keyframe_insert("location", index=curve.array_index, frame=point.co[0])
        ball.hide_render = True
        built.ball = painting
        chosen = [(painting, "POLYGON")]
    elif case == "sphere_point":
        from sample_scenes.humanoid import add_ball, _fcurves
        marker = add_ball(scene, "Marker", ball.location + Vector((0.25, 0.0, 0.0)), 0.03)
        for curve in _fcurves(ball):
            for point in curve.keyframe_points:
                marker.location[curve.array_index] = point.co[1] + (0.25 if curve.array_index == 0 else 0.0)
                marker.keyframe_insert("location", index=curve.array_index, frame=point.co[0])
        chosen = [(ball, "SPHERE"), (marker, "POINT")]
    else:
        chosen = [(ball, "POINT")]
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    for obj, kind in chosen:
        obj.select_set(True)
        if bpy.ops.eye_servo.target_add(kind=kind) != {"FINISHED"}:
            raise SystemExit(f"eye_servo.target_add({kind}) failed on the metarig")
        obj.select_set(False)
    scene.frame_set(FRAMES[0])
    bpy.context.view_layer.update()
    if case == "polygon":                     # the corners as seen at frame 1, centred
        mesh = painting.data
        corners = _camera_view(scene, camera, [painting.matrix_world @ v.co for v in mesh.vertices][:4])
        cx = sum(c[0] for c in corners) / 4
        cy = sum(c[1] for c in corners) / 4
        settings.targets[0].desired_corners = [v for c in corners for v in (c[0] - cx + 0.5, c[1] - cy + 0.5)]
    elif case == "sphere_point":              # the ball centred at its size at frame 1, the marker beside
        (bx, by), (mx, my) = _camera_view(scene, camera, [ball.matrix_world.translation,
                                                          chosen[1][0].matrix_world.translation])
        settings.targets[0].desired = (0.5, 0.5)
        settings.targets[1].desired = (0.5 + mx - bx, 0.5 + my - by)
        distance = (ball.matrix_world.translation - camera.matrix_world.translation).length
        sensor = camera.data.sensor_width
        settings.targets[0].desired_radius = 0.1 / distance * camera.data.lens / sensor
    settings.feedforward = True


def build_rigify_scene(servo=True, case="point"):
    """A fresh scene with Rigify's human metarig over FRAMES, the eye set up on its head (both sides:
    the same objects), a ball moving as the sample's; ``servo``: the targets of ``case`` (``CASES``),
    else Damped Track constraints on the chain (``RIGIFY_TRACK``) toward the case's target and no
    servo target."""
    from mathutils import Vector
    from sample_scenes.addon_loader import load_addon
    from sample_scenes.humanoid import BALL_END, BALL_START, BONES, add_ball, animate_ball
    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_addon()
    enable_rigify()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 30, 1.0       # as the sample scene (live: dt = 1/30 s)
    if bpy.ops.object.armature_human_metarig_add() != {"FINISHED"}:
        raise SystemExit("object.armature_human_metarig_add failed")
    armature = bpy.context.active_object
    if len(armature.pose.bones) < 100 or armature.pose.bones[RIGIFY_EYE].rotation_mode != "QUATERNION":
        raise SystemExit(f"unexpected metarig: {len(armature.pose.bones)} bones")
    bpy.context.view_layer.objects.active = armature
    if bpy.ops.eye_servo.setup(eye_bone=RIGIFY_EYE, root_bone=RIGIFY_ROOT) != {"FINISHED"}:
        raise SystemExit("eye_servo.setup failed on the metarig")
    if STYLE:
        armature.eye_servo.gaze_style = STYLE
    camera = armature.eye_servo.camera
    # The ball at the sample's offsets from its eye (the camera: the head bone's middle here)
    bone = armature.data.bones[RIGIFY_EYE]
    eye = armature.matrix_world @ ((bone.head_local + bone.tail_local) / 2.0)
    sample_eye = Vector(BONES["eye"][0])
    ball = add_ball(scene, "Ball", eye + Vector(BALL_START) - sample_eye, 0.1)
    animate_ball(ball, [(frame, eye + Vector(xyz) - sample_eye)
                        for frame, xyz in ((1, BALL_START), (40, BALL_START), (120, BALL_END),
                                           (FRAMES[1], BALL_LAST))])
    scene.frame_start, scene.frame_end = FRAMES
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    built = Built(scene, armature, ball, camera, RIGIFY)
    _add_case_targets(built, case) if servo else _add_case_objects(built, case)
    if not servo:
        add_damped_tracks(armature, built.ball, RIGIFY)
    scene.frame_set(FRAMES[0])
    return built


def _add_case_objects(built, case):
    """The native side of ``case``: the same moving objects as ours (``_add_case_targets``), no targets."""
    settings = built.armature.eye_servo
    count = len(settings.targets)
    _add_case_targets(built, case)
    while len(settings.targets) > count:
        settings.targets.remove(len(settings.targets) - 1)


def add_damped_tracks(armature, ball, rig):
    for name, influence in rig.track:
        constraint = armature.pose.bones[name].constraints.new("DAMPED_TRACK")
        constraint.name = "Look at ball"
        constraint.target = ball
        constraint.track_axis = rig.track_axis
        constraint.influence = influence


def build_scene(servo=True, rig=SAMPLE, case="point"):
    """A fresh sample scene over FRAMES; ``servo``: the eye and a point target set up as the demo does,
    else Damped Track constraints on the chain (``NATIVE_TRACK``) and no servo. ``rig=RIGIFY``:
    ``build_rigify_scene``."""
    if rig is RIGIFY:
        return build_rigify_scene(servo, case)
    from sample_scenes.addon_loader import load_addon
    from sample_scenes.humanoid import BALL_END, BALL_START, add_eye_camera, animate_ball, build_tracking_scene
    bpy.ops.wm.read_factory_settings(use_empty=True)
    load_addon()
    built = build_tracking_scene()
    scene, armature, ball = built.scene, built.armature, built.ball
    animate_ball(ball, [(1, BALL_START), (40, BALL_START), (120, BALL_END), (FRAMES[1], BALL_LAST)])
    scene.frame_start, scene.frame_end = FRAMES
    camera = add_eye_camera(armature)
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    if servo:
        armature.eye_servo.camera = camera
        bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="abdomen")
        if STYLE:
            armature.eye_servo.gaze_style = STYLE
        ball.select_set(True)
        bpy.ops.eye_servo.target_add(kind="POINT")
        ball.select_set(False)
        armature.eye_servo.feedforward = True
    else:
        add_damped_tracks(armature, ball, SAMPLE)
    scene.frame_set(FRAMES[0])
    return Built(scene, armature, ball, camera, SAMPLE)


def unload_addon():
    """Unregister the add-on before the interpreter exits: the 4.2 and 4.5 bpy wheels crash at exit
    (SIGSEGV) when it is still registered."""
    module = sys.modules.get("eye_servo")
    if module is not None and hasattr(bpy.types.Object, "eye_servo"):
        module.unregister()


def select_bones(armature, names):
    """Select exactly ``names`` among the armature's pose bones (5.0: PoseBone.select, 4.2: Bone.select)."""
    for pose_bone in armature.pose.bones:
        chosen = pose_bone.name in names
        if hasattr(pose_bone, "select"):
            pose_bone.select = chosen
        else:
            pose_bone.bone.select = chosen


def pose_mode_override(built):
    scene, armature = built.scene, built.armature
    return bpy.context.temp_override(scene=scene, view_layer=scene.view_layers[0], active_object=armature,
                                     object=armature, selected_objects=[armature])


def enter_pose_mode(built):
    armature = built.armature
    armature.select_set(True)
    bpy.context.view_layer.objects.active = armature
    with pose_mode_override(built):
        bpy.ops.object.mode_set(mode="POSE")
    select_bones(armature, {name for name, _ in built.rig.track})


def native_bake(built):
    with pose_mode_override(built):
        return bpy.ops.nla.bake(frame_start=FRAMES[0], frame_end=FRAMES[1], only_selected=True, visual_keying=True,
                                clear_constraints=False, bake_types={"POSE"})


def ours_bake():
    return bpy.ops.eye_servo.bake(frame_start=FRAMES[0], frame_end=FRAMES[1])


def time_ours(rig=SAMPLE, case="point"):
    """(seconds, printed lines, Bake blocker, the built scene, each frame's seconds) of one bake on a
    fresh scene. Each frame's ``Bake.advance`` is timed by a wrapper (its cost, about 0.3 us a frame,
    is counted in ours)."""
    with captured_stdout() as lines:
        built = build_scene(servo=True, rig=rig, case=case)
        from eye_servo.addon.rig.bake import Bake    # the add-on's own modules, as the operator uses them
        probe = Bake(built.scene, built.armature, FRAMES[0], FRAMES[1], bpy.context.evaluated_depsgraph_get)
        blocker = probe.blocker
        FRAME_REASONS[rig.name, case] = probe.frame_reason if blocker is None and probe.trajectory is None else None
        probe.cancel()
        frame_times, advance, clock = [], Bake.advance, time.perf_counter

        def timed_advance(self):
            begun = clock()
            advance(self)
            frame_times.append(clock() - begun)
        Bake.advance = timed_advance
        try:
            started = time.perf_counter()
            result = ours_bake()
            elapsed = time.perf_counter() - started
        finally:
            Bake.advance = advance
    if result != {"FINISHED"}:
        raise SystemExit(f"eye_servo.bake returned {result}: {lines}")
    return elapsed, lines, blocker, built, frame_times


def time_native(rig=SAMPLE, case="point"):
    with captured_stdout() as lines:
        built = build_scene(servo=False, rig=rig, case=case)
        enter_pose_mode(built)
        started = time.perf_counter()
        result = native_bake(built)
        elapsed = time.perf_counter() - started
    if result != {"FINISHED"}:
        raise SystemExit(f"nla.bake returned {result}: {lines}")
    return elapsed, lines, built


def keyed_error(armature):
    """The image error the bake keyed: at frame 1, at 40 and the largest while the ball moves."""
    from eye_servo.addon.rig.keys import read_keys
    frames, norms = read_keys(armature, '["eye_servo_error"]', 0)
    moving = [abs(v) for f, v in zip(frames, norms) if f > 40]
    at = dict(zip(frames, norms))
    return f"frame 1 {at.get(1.0, float('nan')):.4f}, frame 40 {at.get(40.0, float('nan')):.2e}, max 41-250 {max(moving):.2e}"


def fcurve_count(obj):
    from sample_scenes.humanoid import _fcurves
    return len(_fcurves(obj))


class Breakdown:
    """Inclusive wall time and call count of chosen add-on functions, by wrapping them in place.

    ``targets`` are (module name, dotted attribute) pairs, e.g.
    ``("eye_servo.addon.rig.session", "RigSession.step")``; the operators use the add-on
    as the package ``eye_servo`` (``sample_scenes.addon_loader``), so that is what is wrapped.
    Times are inclusive (a caller's time contains its callees').
    """

    def __init__(self, targets):
        import importlib
        self.totals = {}
        self.missing = []
        self._undo = []
        for module_name, dotted in targets:
            owner = importlib.import_module(module_name)
            *path, name = dotted.split(".")
            for part in path:
                owner = getattr(owner, part, None)
            label = dotted if "." in dotted else f"{module_name.rsplit('.', 1)[-1]}.{dotted}"
            if owner is None or not hasattr(owner, name):     # the add-on changed: skip, say so
                self.missing.append(label)
                continue
            original = owner.__dict__[name] if isinstance(owner, type) else getattr(owner, name)
            self.totals[label] = [0.0, 0]
            if isinstance(original, (classmethod, staticmethod)):
                wrapped = type(original)(self._wrap(original.__func__, self.totals[label]))
            else:
                wrapped = self._wrap(original, self.totals[label])
            setattr(owner, name, wrapped)
            self._undo.append((owner, name, original))

    @staticmethod
    def _wrap(function, total):
        clock = time.perf_counter

        def timed(*args, **kwargs):
            started = clock()
            try:
                return function(*args, **kwargs)
            finally:
                total[0] += clock() - started
                total[1] += 1
        return timed

    def restore(self):
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()

    def lines(self, frames, title):
        out = [f"# --- {title}: inclusive time per frame ({frames} frames) ---"]
        for label, (seconds, calls) in sorted(self.totals.items(), key=lambda kv: -kv[1][0]):
            if calls:
                out.append(f"#   {label:<34} {1e6 * seconds / frames:9.1f} us/frame  "
                           f"{calls / frames:5.2f} calls/frame  {1e6 * seconds / calls:8.1f} us/call")
        if self.missing:
            out.append("#   (not in this version of the add-on: " + ", ".join(self.missing) + ")")
        return out


#: What a bake (and the live handler) spends its time in.
RIG = "eye_servo.addon.rig"
BREAKDOWN_TARGETS = [
    (f"{RIG}.bake", "Bake.advance"), (f"{RIG}.bake", "Bake._measure_after"), (f"{RIG}.bake", "Bake.finish"),
    (f"{RIG}.live", "on_frame_change"), (f"{RIG}.live", "servo_live_rig"), (f"{RIG}.live", "settings_signature"),
    (f"{RIG}.session", "RigSession.step"), (f"{RIG}.session", "RigSession.measure_with_model"),
    (f"{RIG}.session", "RigSession.model_blocker"), (f"{RIG}.session", "RigSession._camera_and_jacobian"),
    (f"{RIG}.session", "evaluated_chain"), (f"{RIG}.session", "evaluated_root"),
    (f"{RIG}.session", "read_tasks"), (f"{RIG}.session", "read_targets"), (f"{RIG}.session", "tasks_for_camera"),
    (f"{RIG}.session", "servo_step"), (f"{RIG}.session", "chain_jacobian"),
    (f"{RIG}.kinematics", "ChainModel.jacobian"), (f"{RIG}.kinematics", "ChainModel.pose_matrices"),
    (f"{RIG}.kinematics", "joint_axes"), (f"{RIG}.kinematics", "camera_jacobian"),
    (f"{RIG}.pose", "ChainState.write"), (f"{RIG}.pose", "ChainState.channels"), (f"{RIG}.pose", "ChainState.read"),
    (f"{RIG}.bake", "replace_keys"), (f"{RIG}.bake", "replace_channel_keys"), (f"{RIG}.bake", "write_error_properties"),
    (f"{RIG}.live", "replace_keys"), (f"{RIG}.live", "replace_channel_keys"),
    (f"{RIG}.session", "RigSession.ensure_model"),
]


def frame_set_alone(built, frames):
    """Seconds per scene.frame_set over ``frames`` with no live rig (what any frame change costs)."""
    scene = built.scene
    started = time.perf_counter()
    for frame in frames:
        scene.frame_set(frame)
    return (time.perf_counter() - started) / len(frames)


def breakdown_ours(rig=SAMPLE):
    """'#' lines: where one of our bakes spends its time, per frame."""
    frames = FRAMES[1] - FRAMES[0] + 1
    with captured_stdout():
        built = build_scene(servo=True, rig=rig)
        per_frame_set = frame_set_alone(built, range(FRAMES[0], FRAMES[1] + 1))
        built.scene.frame_set(FRAMES[0])
        breakdown = Breakdown(BREAKDOWN_TARGETS)
        try:
            started = time.perf_counter()
            ours_bake()
            total = time.perf_counter() - started
        finally:
            breakdown.restore()
    out = breakdown.lines(frames, f"ours, one bake on the {rig.name} rig (wrapped functions)")
    out.append(f"#   whole operator                     {1e6 * total / frames:9.1f} us/frame (with the wrappers)")
    out.append(f"#   scene.frame_set alone (no servo)   {1e6 * per_frame_set:9.1f} us/frame (same scene, servo idle)")
    return out


def profile_ours(limit=30, rig=SAMPLE):
    """cProfile of one of our bakes, as '#' lines (sorted by tottime, then cumtime)."""
    import cProfile
    import io
    import pstats
    with captured_stdout():
        build_scene(servo=True, rig=rig)
        profiler = cProfile.Profile()
        profiler.enable()
        ours_bake()
        profiler.disable()
    for key in ("tottime", "cumulative"):
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).strip_dirs().sort_stats(key).print_stats(limit)
        print(f"# --- profile of one bake on the {rig.name} rig, sorted by {key} ---")
        for line in text.getvalue().splitlines():
            if line.strip():
                print("# " + line)


class Result:
    """Best-of-RUNS timings of both sides on one rig, and what the runs left."""

    def __init__(self, rig, case="point", floor=True):
        self.rig, self.case = rig, case
        self.ours_times, self.native_times = [], []
        self.report = self.blocker = None
        self.ours_curves = self.native_curves = 0
        self.ours_errors = ""
        self.frame_times = []
        for _ in range(RUNS):          # interleaved: this machine runs faster and slower by spells
            elapsed, lines, self.blocker, built, frame_times = time_ours(rig, case)
            self.ours_times.append(elapsed)
            self.frame_times.append(frame_times)
            self.report = next((line for line in lines if "Baked" in line), self.report)
            self.ours_curves = fcurve_count(built.armature)
            self.ours_errors = keyed_error(built.armature)
            elapsed, lines, built = time_native(rig, case)
            self.native_times.append(elapsed)
            self.native_curves = fcurve_count(built.armature)
        self.ours, self.native = min(self.ours_times), min(self.native_times)
        self.bones = len(built.armature.pose.bones)
        self.floor = self._floor(rig) if floor else None

    @staticmethod
    def _floor(rig):
        """Where our bake's time goes, each part timed alone (best of RUNS): ``start`` (the bake's
        checks, the targets' trajectory, the first frame), ``loop`` (seconds per frame after the
        first), ``finish`` (keys of the whole range, the error
        properties, the frame set back); for reference the general path's kinematics (pose,
        camera and J for a new q) and one step of the core's law on this chain's H (2 x n, a
        point), and one frame change (which the bake skips when the targets move by their own
        F-Curves)."""
        import numpy as np
        with captured_stdout():
            built = build_scene(servo=True, rig=rig)
            frames = range(FRAMES[0], FRAMES[1] + 1)
            frame_set = min(frame_set_alone(built, frames) for _ in range(RUNS))
            built.scene.frame_set(FRAMES[0])
            from eye_servo.addon.rig.session import RigSession
            from eye_servo.addon.servo import servo_step
            session = RigSession(built.armature, built.scene)
            state = session.read_state()
            session.step(state, bpy.context.evaluated_depsgraph_get(), 0.0, use_model=True)    # builds the model
        n = session.chain.size
        states = []
        for k in range(len(frames)):
            moved = state.copy()
            moved.q = state.q + 1e-4 * k
            states.append(moved)
        H = np.random.default_rng(0).normal(size=(2, n)) * 0.1
        error, q = np.full(2, 0.01), np.zeros(n)
        kinematics = step = float("inf")
        for _ in range(RUNS):
            started = time.perf_counter()
            for moved in states:
                session.model.jacobian(moved)
            kinematics = min(kinematics, (time.perf_counter() - started) / len(frames))
            started = time.perf_counter()
            for _ in frames:
                servo_step(H, error, q, 1 / 24, session.limits, session.law, session.chain.weights)
            step = min(step, (time.perf_counter() - started) / len(frames))
        start = loop = finish = float("inf")
        from eye_servo.addon.rig.bake import Bake
        for _ in range(RUNS):
            with captured_stdout():
                built = build_scene(servo=True, rig=rig)
                started = time.perf_counter()
                bake = Bake(built.scene, built.armature, FRAMES[0], FRAMES[1], bpy.context.evaluated_depsgraph_get)
                bake.advance()
                looping = time.perf_counter()
                while not bake.done:
                    bake.advance()
                finishing = time.perf_counter()
                bake.finish()
                ended = time.perf_counter()
            start, finish = min(start, looping - started), min(finish, ended - finishing)
            loop = min(loop, (finishing - looping) / (len(frames) - 1))
        return dict(start=start, loop=loop, finish=finish, kinematics=kinematics, step=step,
                    frame_set=frame_set)

    def fastest_frame(self):
        """Seconds: each frame after the first at its fastest over the runs, averaged over the frames."""
        count = min(len(times) for times in self.frame_times)
        return sum(min(times[k] for times in self.frame_times) for k in range(1, count)) / max(1, count - 1)

    def line(self):
        frames = FRAMES[1] - FRAMES[0] + 1
        rig = "" if self.rig is SAMPLE else f" rig={self.rig.name} case={self.case}"
        return (f"bake{rig} frames={frames} ours_s={self.ours:.3f} native_s={self.native:.3f} "
                f"ratio={self.ours / self.native:.3f}")

    def details(self):
        frames = FRAMES[1] - FRAMES[0] + 1
        blocker = self.blocker
        floor = self.floor
        return [
            f"# ours: own kinematics (model path) = {blocker is None}"
            + ("" if blocker is None else f" (depsgraph: {blocker})")
            + ("" if blocker else "; frame changes: " + (f"every frame ({FRAME_REASONS[self.rig.name, self.case]})"
                                                         if FRAME_REASONS.get((self.rig.name, self.case)) else
                                                         "none (the targets move by their own F-Curves)")),
            f"# ours: operator report: {self.report.strip() if self.report else '(none printed)'}",
            "# ours runs (s): " + ", ".join(f"{t:.3f}" for t in self.ours_times)
            + f"; {1000 * self.ours / frames:.2f} ms/frame; {self.ours_curves} F-Curves on the armature",
            f"# ours: keyed image error {self.ours_errors} (the bake did servo)",
            f"# ours: each frame after the first at its fastest over the {RUNS} runs, averaged: "
            f"{1e6 * self.fastest_frame():.1f} us a frame (less moved by the machine's spells than the totals)",
            "# native runs (s): " + ", ".join(f"{t:.3f}" for t in self.native_times)
            + f"; {1000 * self.native / frames:.2f} ms/frame; {self.native_curves} F-Curves on the armature",
            f"# native: {self.rig.track_text()}; nla.bake visual keying, those bones selected, all channel types",
        ] + ([] if floor is None else [
            f"# parts, each timed alone: start {1000 * floor['start']:.2f} ms (checks, trajectory, first frame), "
            f"{1e6 * floor['loop']:.1f} us a frame after the first"
            + " (the general step)"
            + f", finish {1000 * floor['finish']:.2f} ms (keys, error properties, frame set back): ratio "
            f"{(floor['start'] + (frames - 1) * floor['loop'] + floor['finish']) / self.native:.2f}",
            f"# for reference, a frame: the general path's kinematics and J {1e6 * floor['kinematics']:.1f} us, its law "
            f"{1e6 * floor['step']:.1f} us; a frame change (skipped here) {1e6 * floor['frame_set']:.1f} us",
        ])


def main():
    chosen = [a.split("=", 1)[1].split(",") for a in sys.argv[1:] if a.startswith("--cases=")]
    cases = chosen[0] if chosen else list(CASES)
    sample = Result(SAMPLE)
    print(sample.line(), flush=True)
    rigify = Result(RIGIFY)
    print(rigify.line(), flush=True)
    others = []
    for case in cases:
        if case != "point":
            others.append(Result(RIGIFY, case, floor=False))
            print(others[-1].line(), flush=True)
    print(f"# gaze style: {STYLE or 'the default (HUMAN)'}")
    print(f"# blender {bpy.app.version_string}, python {sys.version.split()[0]}, "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    for line in sample.details():
        print(line)
    print(f"# rigify: human metarig, {rigify.bones} bones, chain {RIGIFY_ROOT} -> {RIGIFY_EYE} (quaternions), "
          "eye camera from eye_servo.setup, a POINT target on the ball")
    for line in rigify.details():
        print("# rigify:" + line[1:])
    for other in others:
        for line in other.details():
            print(f"# rigify {other.case}:" + line[1:])
    print("# target: ratio <= 0.35")
    profile = [a.split("=", 1)[1] if "=" in a else "sample" for a in sys.argv[1:] if a.startswith("--profile")]
    for name in profile:        # --profile (the sample rig) or --profile=rigify
        rig = RIGIFY if name == "rigify" else SAMPLE
        for line in breakdown_ours(rig):
            print(line)
        profile_ours(rig=rig)


if __name__ == "__main__":
    run(main)
