"""The frame-change handler: playback servoes, jumps re-read without integrating, errors go
to the rig's status and never raise; registering twice leaves nothing behind."""

import importlib

import bpy
import numpy as np
import pytest

from addon.rig.keys import read_keys
from rigs import rig_with_ball
from test_bake import view_fraction


def pose_of(armature):
    return np.array([v for b in armature.pose.bones for v in (*b.rotation_quaternion, *b.rotation_euler, *b.rotation_axis_angle)])


def test_playback_servoes_and_jumps_only_reread(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.live = True
    scene.frame_set(1)
    rest = pose_of(armature)
    start_error = np.linalg.norm(view_fraction(scene, camera, ball) - 0.5)
    for frame in range(2, 61):              # 59 steps of (1 - gain dt) = 0.9: 0.2 % of the error left
        scene.frame_set(frame)
    assert not np.allclose(pose_of(armature), rest)
    assert np.linalg.norm(view_fraction(scene, camera, ball) - 0.5) < 0.01 * start_error
    assert armature.eye_servo.status == ""
    assert armature.eye_servo.error_norm < 1e-2
    held = pose_of(armature)
    scene.frame_set(90)                       # a jump: read the pose there, do not integrate
    np.testing.assert_array_equal(pose_of(armature), held)
    scene.frame_set(10)                       # scrubbing back: the same
    np.testing.assert_array_equal(pose_of(armature), held)
    scene.frame_set(11)                       # playing on from there integrates again
    assert not np.array_equal(pose_of(armature), held) or armature.eye_servo.error_norm < 1e-9


def test_record_keys_each_played_frame(empty_scene):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    settings = armature.eye_servo
    settings.live = settings.record = True
    for frame in range(1, 21):
        scene.frame_set(frame)
    frames, _ = read_keys(armature, 'pose.bones["eye"].rotation_axis_angle', 0)
    assert list(frames) == list(range(2, 21))
    frames, errors = read_keys(armature, '["eye_servo_error"]', 0)
    assert list(frames) == list(range(2, 21)) and errors[-1] < errors[0]


def test_handler_errors_go_to_the_status_once_and_never_raise(empty_scene, capsys):
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.live = True
    bpy.context.view_layer.update()
    ball.location = camera.matrix_world.translation     # on the eye itself: nothing to look at
    for frame in range(1, 6):
        scene.frame_set(frame)                # must not raise
    assert "on the eye" in armature.eye_servo.status
    printed = capsys.readouterr().out
    assert printed.count("on the eye") == 1
    ball.location = (0.3, -1.5, 1.9)
    scene.frame_set(6)
    assert armature.eye_servo.status == ""


def test_register_twice_leaves_nothing_behind(addon):
    frame_handlers = len(bpy.app.handlers.frame_change_post)
    load_handlers = len(bpy.app.handlers.load_post)
    for _ in range(2):
        addon.unregister()
        assert not hasattr(bpy.types.Object, "eye_servo")
        assert not hasattr(bpy.types, "EYE_SERVO_OT_bake") and not hasattr(bpy.types, "EYE_SERVO_PT_rig")
        assert len(bpy.app.handlers.frame_change_post) == frame_handlers - 1
        assert "eye_servo_frame_change_pre" not in [h.__name__ for h in bpy.app.handlers.frame_change_pre]
        assert len(bpy.app.handlers.load_post) == load_handlers - 1
        addon.register()
        assert hasattr(bpy.types.Object, "eye_servo") and hasattr(bpy.ops.eye_servo, "bake")
        assert len(bpy.app.handlers.frame_change_post) == frame_handlers
        assert len(bpy.app.handlers.load_post) == load_handlers


def _played(case):
    """Euler-angle state and keyed error of a live, recording rig played over frames 1-40 with the
    ball keyed moving (one general step a frame)."""
    import importlib
    live = importlib.import_module("eye_servo.addon.rig.live")       # the registered add-on's handler
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    armature, camera, ball = rig_with_ball(scene)
    settings = armature.eye_servo
    settings.live = settings.record = True
    settings.feedforward = True
    for frame, location in ((1, (0.35, -1.5, 1.9)), (40, (-0.3, -1.4, 1.5))):
        ball.location = location
        ball.keyframe_insert("location", frame=frame)
    if case == "weights, gradient":
        settings.limit_method, settings.body_weight, settings.eye_weight = "GRADIENT", 0.2, 5.0
        settings.targets[0].weight = 2.0
    states, errors = [], []
    for frame in range(1, 41):
        if case == "jump" and frame == 20:
            scene.frame_set(30)              # a jump in the middle: re-read, then play on
        scene.frame_set(frame)
        states.append(live._rigs[armature.as_pointer()].state.euler.copy())
        errors.append(settings.error_norm)
    return np.array(states), np.array(errors), read_keys(armature, '["eye_servo_error"]', 0)


def test_live_play_servoes_a_moving_point_and_keys_each_frame():
    for case in ("default", "weights, gradient", "jump"):
        states, errors, keyed = _played(case)
        assert np.ptp(states, axis=0).max() > 0.05, case              # the chain moved
        assert errors[-1] < 0.5 * errors[1], (case, errors)            # it servoed
        assert 40.0 in keyed[0] and 2.0 in keyed[0], case              # recorded as it played
        played = dict(zip(keyed[0], keyed[1]))
        assert played[40.0] == pytest.approx(errors[-1], abs=1e-6), case


def test_a_bake_s_checks_do_not_servo_a_live_recording_rig(empty_scene):
    # the bake's last guard changes frame before it starts: the live handler must already keep off
    import importlib
    bake_module = importlib.import_module("eye_servo.addon.rig.bake")      # the registered add-on's
    from addon.rig.keys import channel_key_state
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    for frame, location in ((1, (0.35, -1.5, 1.9)), (40, (-0.3, -1.4, 1.5))):
        ball.location = location
        ball.keyframe_insert("location", frame=frame)
    scene.frame_set(1)
    armature.eye_servo.live = armature.eye_servo.record = True
    rest = pose_of(armature)
    bake = bake_module.Bake(scene, armature, 1, 3, bpy.context.evaluated_depsgraph_get)
    assert bake.trajectory is not None            # the guard did change frame (to 2 and 3: playing, then back)
    assert channel_key_state(armature) == {}      # nothing recorded meanwhile
    np.testing.assert_array_equal(pose_of(armature), rest)
    bake.cancel()


def _second_rig_on(scene, ball):
    """(armature, camera): a second test rig 0.8 m beside the first, set up with a POINT target on ``ball``."""
    from rigs import add_test_rig
    armature, camera = add_test_rig(scene, name="Other")
    armature.location = (0.8, 0.0, 0.0)
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    armature.select_set(True)
    assert bpy.ops.eye_servo.setup(eye_bone="eye", root_bone="spine") == {"FINISHED"}
    armature.eye_servo.camera = camera
    ball.select_set(True)
    assert bpy.ops.eye_servo.target_add(kind="POINT") == {"FINISHED"}
    return armature, camera


def _rigs_on_one_ball(scene, count):
    """(rigs, ball): ``count`` test rigs 0.8 m apart in a row, each with a POINT target on the one ball."""
    first, _, ball = rig_with_ball(scene)
    rigs = [first] + [_second_rig_on(scene, ball)[0] for _ in range(count - 1)]
    for index, armature in enumerate(rigs[1:], start=1):
        armature.location = (0.8 * index, 0.0, 0.0)
    return rigs, ball


@pytest.mark.parametrize("other_live", [False, True])
def test_a_bake_changing_frame_skips_the_live_handler_unless_another_rig_is_live(empty_scene, monkeypatch, other_live):
    """A bake whose target needs frame changes (held by a Child Of) changes frame without the add-on's own
    live handler when no other rig is live (each handler call costs a frame change); with another rig
    live, that rig is served on the bake's frame changes as before. Either way the handler is back, once,
    where it was."""
    live = _registered("rig.live")
    handlers = _registered("handlers")
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    holder = bpy.data.objects.new("Holder", None)
    scene.collection.objects.link(holder)
    for frame, place in ((1, (0.0, 0.0, 0.0)), (20, (-0.3, -0.1, -0.2))):
        holder.location = place
        holder.keyframe_insert("location", frame=frame)
    child_of = ball.constraints.new("CHILD_OF")
    child_of.target = holder
    child_of.inverse_matrix.identity()
    if other_live:
        other, _ = _second_rig_on(scene, ball)
        other.eye_servo.live = True
    scene.frame_set(1)
    before = list(bpy.app.handlers.frame_change_post)
    operator_module = importlib.import_module("eye_servo.operators.bake")
    unserved = []
    made = operator_module.frame_set_unserved

    def recorded(scene_):
        frame = made(scene_)
        return lambda number: (unserved.append(number), frame(number))
    monkeypatch.setattr(operator_module, "frame_set_unserved", recorded)
    served = []
    serve = live.on_frame_change
    monkeypatch.setattr(live, "on_frame_change", lambda scene_, depsgraph: (served.append(scene_.frame_current),
                                                                            serve(scene_, depsgraph)))
    for obj in scene.objects:
        obj.select_set(False)
    bpy.context.view_layer.objects.active = armature
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=20) == {"FINISHED"}
    assert "frames" not in armature.eye_servo.status
    guard = [11, 20, 1]                                       # the bake's two-frame guard, then back to the start
    if other_live:
        assert served == guard + list(range(2, 21)) + [1]      # the other rig served on every bake frame too
        assert unserved == []
    else:
        assert unserved == list(range(2, 21))                 # each frame of the range changed to unserved
        assert served == guard + [1]                           # the guard's and the last frame changes only
    assert list(bpy.app.handlers.frame_change_post) == before
    assert before.count(handlers.eye_servo_frame_change) == 1
    first_error = armature["eye_servo_error"]                 # (the bake went back to frame 1)
    scene.frame_set(20)
    assert armature["eye_servo_error"] < 0.2 * first_error    # and the bake did servo


def test_a_frame_change_without_the_live_handler_puts_it_back_even_when_it_fails(empty_scene):
    """The handler goes back before the handler that followed it, once, also when the frame change raises;
    the other handlers run meanwhile."""
    handlers = _registered("handlers")
    post = bpy.app.handlers.frame_change_post
    ran = []

    def other(scene, depsgraph=None):
        ran.append(scene.frame_current)
    post.append(other)
    try:
        before = list(post)
        frame = handlers.frame_set_unserved(empty_scene)
        frame(5)
        assert ran == [5] and list(post) == before
        with pytest.raises(TypeError):
            frame("not a frame")
        assert list(post) == before
        assert post.count(handlers.eye_servo_frame_change) == 1
    finally:
        post.remove(other)


def test_a_bake_dropped_unfinished_gives_the_rig_back_to_the_live_handler(empty_scene):
    import gc
    import importlib
    bake_module = importlib.import_module("eye_servo.addon.rig.bake")
    live = importlib.import_module("eye_servo.addon.rig.live")
    armature, camera, ball = rig_with_ball(empty_scene)
    bake = bake_module.Bake(empty_scene, armature, 1, 10, bpy.context.evaluated_depsgraph_get)
    bake.advance()
    assert armature.as_pointer() in live.baking
    del bake                                       # a script's bake, neither finished nor cancelled
    gc.collect()
    assert armature.as_pointer() not in live.baking
    live.baking.add(12345)                         # a modal bake cut short by loading a file
    live.reset()                                   # (what the load_post handler calls)
    assert not live.baking


def test_a_target_edited_during_playback_is_servoed_from_the_next_frame(empty_scene):
    """Live reads the targets' settings once a session; an edit (a new desired position, as a drag in
    the panel) makes a new session, so it takes effect at once."""
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    armature.eye_servo.gain = 8.0
    armature.eye_servo.live = True
    for frame in range(1, 40):
        scene.frame_set(frame)
    assert np.max(np.abs(view_fraction(scene, camera, ball) - 0.5)) < 1e-3
    armature.eye_servo.targets[0].desired = (0.6, 0.45)
    for frame in range(40, 80):
        scene.frame_set(frame)
    assert np.max(np.abs(view_fraction(scene, camera, ball) - (0.6, 0.45))) < 1e-3


def _registered(name):
    """A module of the registered add-on (the one whose handlers run), e.g. ``rig.live``."""
    import importlib
    return importlib.import_module(f"eye_servo.addon.{name}")


def _keyed_ball(ball, start=(0.35, -1.5, 1.9), end=(-0.25, -1.6, 1.7), frames=(1, 40)):
    for frame, place in zip(frames, (start, end)):
        ball.location = place
        ball.keyframe_insert("location", frame=frame)
    ball.users_scene[0].frame_set(frames[0])


def _live_on_keyed_ball(scene):
    """(armature, camera, ball): the test rig live on a keyed ball, the live handler's memory empty."""
    armature, camera, ball = rig_with_ball(scene)
    _keyed_ball(ball)
    armature.eye_servo.live = True
    _registered("rig.live").reset()
    return armature, camera, ball


def _played_through(scene, armature, camera, ball, frames, predict):
    """(poses, error norms, Blender's view of the ball) at each frame of ``frames`` played from the first,
    the rig served before the evaluation when it can (``predict``) or always after it."""
    live = _registered("rig.live")
    live.reset()
    live.PREDICT = predict
    try:
        poses, errors, views = [], [], []
        for frame in frames:
            scene.frame_set(frame)
            poses.append(pose_of(armature))
            errors.append(armature.eye_servo.error_norm)
            views.append(view_fraction(scene, camera, ball) if ball is not None else None)
        return np.array(poses), np.array(errors), np.array(views)
    finally:
        live.PREDICT = True


def _count_holds(monkeypatch, armature=None):
    """The frames whose step before the evaluation was confirmed after it (``Prediction.holds``; ``armature``:
    that rig's alone)."""
    prediction = _registered("rig.prediction")
    confirmed = []
    original = prediction.Prediction.holds

    def counted(self, depsgraph, frame, session, state, seen=None):
        held = original(self, depsgraph, frame, session, state, seen)
        if held and (armature is None or session.armature == armature):
            confirmed.append(frame)
        return held
    monkeypatch.setattr(prediction.Prediction, "holds", counted)
    return confirmed


def test_a_rig_served_before_the_evaluation_moves_as_one_served_after_it(empty_scene, monkeypatch):
    """Targets keyed on their own F-Curves, a fixed root: the live step runs in frame_change_pre from the
    predicted places (one evaluation a frame); the poses, the errors and what Blender shows are those of the
    step taken after the evaluation."""
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    _keyed_ball(ball)
    start = pose_of(armature)
    armature.eye_servo.live = True
    frames = range(1, 51)
    confirmed = _count_holds(monkeypatch)
    after = _played_through(scene, armature, camera, ball, frames, predict=False)
    assert confirmed == []                                    # (that play was served after the evaluation only)
    for bone in armature.pose.bones:                          # the pose it started from, for the second play
        bone.rotation_quaternion, bone.rotation_euler = (1, 0, 0, 0), (0, 0, 0)
        bone.rotation_axis_angle = (0, 0, 1, 0)
    np.testing.assert_allclose(pose_of(armature), start)
    before = _played_through(scene, armature, camera, ball, frames, predict=True)
    assert confirmed == list(frames[2:])                      # every frame played on was stepped before its evaluation
    for ours, theirs in zip(before, after):
        np.testing.assert_allclose(ours, theirs, atol=2e-5)
    poses, errors, views = before
    assert errors[-1] < 0.05 * errors[1]
    pre_handlers = lambda: [h.__name__ for h in bpy.app.handlers.frame_change_pre]    # noqa: E731
    assert "eye_servo_frame_change_pre" in pre_handlers()    # there while a rig is served before the evaluation
    armature.eye_servo.live = False
    scene.frame_set(51)
    assert "eye_servo_frame_change_pre" not in pre_handlers()    # and gone with it: frame changes pay nothing
    # the error it keyed is what Blender shows after its one evaluation of the frame
    np.testing.assert_allclose(errors[-1], np.linalg.norm(views[-1] - 0.5), atol=1e-4)


def test_a_target_keyed_anew_while_playing_is_caught_after_the_evaluation(empty_scene, monkeypatch):
    """The prediction is checked against Blender's evaluation every frame: a key moved during playback makes
    the rig go back to its pose before that step and be served after the evaluation from then on."""
    live = _registered("rig.live")
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    _keyed_ball(ball)
    armature.eye_servo.live = True
    confirmed = _count_holds(monkeypatch)
    live.reset()
    for frame in range(1, 21):
        scene.frame_set(frame)
    assert confirmed == list(range(3, 21))
    held = pose_of(armature)
    ball.location = (0.6, -1.4, 2.0)
    ball.keyframe_insert("location", frame=21)                # a new key: the predicted place is wrong now
    scene.frame_set(21)
    assert confirmed == list(range(3, 21))                    # frame 21 not confirmed
    np.testing.assert_allclose(pose_of(armature), held, atol=1e-6)    # back as before the step (then measured only)
    assert armature.as_pointer() in live._unpredictable
    for frame in range(22, 60):
        scene.frame_set(frame)
    assert confirmed == list(range(3, 21))                    # served after the evaluation from then on
    assert armature.eye_servo.status == ""
    view = view_fraction(scene, camera, ball)
    np.testing.assert_allclose(armature.eye_servo.error_norm, np.linalg.norm(view - 0.5), atol=1e-4)
    assert np.linalg.norm(view - 0.5) < 1e-2


def test_a_target_keyed_anew_while_a_crowd_plays_is_caught_for_every_rig(empty_scene, monkeypatch):
    """Five rigs on one keyed ball share its trajectory and its check: a key moved during playback sends every
    one of them back to its pose before that step, to be served after the evaluation from then on; a rig that
    went live later has a trajectory of its own, checked on its own."""
    live = _registered("rig.live")
    scene = empty_scene
    rigs, ball = _rigs_on_one_ball(scene, 5)
    _keyed_ball(ball)
    late = rigs[-1]
    for armature in rigs[:-1]:
        armature.eye_servo.live = True
    confirmed = _count_holds(monkeypatch)
    live.reset()
    for frame in range(1, 21):
        if frame == 6:
            late.eye_servo.live = True
        scene.frame_set(frame)
    entries = {entry.session.armature.name: entry for entry in live._rigs.values()}
    shared = {id(entries[a.name].prediction.trajectory) for a in rigs[:-1]}
    assert len(shared) == 1 and id(entries[late.name].prediction.trajectory) not in shared
    assert len(confirmed) == 4 * 18 + 13                            # every rig's frames played on (the late one's from 8)
    held = [pose_of(a) for a in rigs]
    ball.location = (0.6, -1.4, 2.0)
    ball.keyframe_insert("location", frame=21)                    # a new key: every predicted place is wrong now
    scene.frame_set(21)
    assert len(confirmed) == 4 * 18 + 13                            # frame 21 confirmed for none
    for armature, pose in zip(rigs, held):
        np.testing.assert_allclose(pose_of(armature), pose, atol=1e-6)      # each back as before its step
        assert armature.as_pointer() in live._unpredictable
    for frame in range(22, 40):
        scene.frame_set(frame)
    assert len(confirmed) == 4 * 18 + 13                            # all served after the evaluation from then on
    assert all(a.eye_servo.status == "" for a in rigs), [a.eye_servo.status for a in rigs]


@pytest.mark.parametrize("crowd", [False, True])
@pytest.mark.parametrize("moved", ["chain_bone", "chain_bone_scaled_rig", "armature"])
def test_a_chain_or_root_keyed_while_playing_is_caught_after_the_evaluation(empty_scene, monkeypatch, moved, crowd):
    """A chain bone keyed while playing replaces the pose written before the evaluation (the eye camera is
    not where the model put it: caught even half a degree off on a rig scaled to 1 %, as an FBX import
    is); an armature keyed to move takes the chain's root along (the root is not where the model has
    it): either way the step is not confirmed, and the rig is served after the evaluation from then on.
    In a ``crowd`` (four more rigs), the eye camera is checked against the one the crowd's stacked
    kinematics computed for the new pose (``Prediction.holds``, ``ChainModel.views_at``)."""
    from mathutils import Quaternion
    live = _registered("rig.live")
    session_module = _registered("rig.session")
    kinematics = _registered("rig.kinematics")
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    scale = 0.01 if moved == "chain_bone_scaled_rig" else 1.0
    _keyed_ball(ball, *(tuple(scale * v for v in place) for place in ((0.35, -1.5, 1.9), (-0.25, -1.6, 1.7))))
    others = [_second_rig_on(scene, ball)[0] for _ in range(4)] if crowd else []
    for index, other in enumerate(others, start=1):
        other.location = (0.8 * index * scale, 0.0, 0.0)
    for rig in [armature] + others:
        rig.scale = (scale,) * 3
        rig.eye_servo.live = True
    confirmed = _count_holds(monkeypatch, armature)
    modelled = []
    camera_matrix = kinematics.ChainModel.camera_matrix
    monkeypatch.setattr(kinematics.ChainModel, "camera_matrix",
                        lambda self, *a: modelled.append(self) or camera_matrix(self, *a))
    roots = []
    root_seen = session_module.RigSession.root_seen

    def recorded_root(self, depsgraph):
        roots.append((self.scene.frame_current, root_seen(self, depsgraph)))
        return roots[-1][1]
    monkeypatch.setattr(session_module.RigSession, "root_seen", recorded_root)
    live.reset()
    for frame in range(1, 21):
        scene.frame_set(frame)
    assert confirmed == list(range(3, 21))
    assert bool(modelled) != crowd                            # (a crowd's cameras: from its stacked kinematics)
    if moved.startswith("chain_bone"):
        bone = armature.pose.bones["neck"]
        assert bone.rotation_mode == "QUATERNION"            # (the key, not a change of mode, moves it)
        bone.rotation_quaternion = Quaternion(bone.rotation_quaternion) @ Quaternion((1.0, 0.0, 0.0), 0.009)
        bone.keyframe_insert("rotation_quaternion", frame=21)
    else:
        armature.location = (0.1, 0.05, 0.0)
        armature.keyframe_insert("location", frame=21)
    scene.frame_set(21)
    assert confirmed == list(range(3, 21))                    # frame 21 not confirmed
    assert armature.as_pointer() in live._unpredictable
    if moved == "armature":                                   # (caught by the root's own check)
        assert any(frame == 21 and seen is not None for frame, seen in roots)
    for frame in range(22, 30):
        scene.frame_set(frame)
    assert confirmed == list(range(3, 21))                    # served after the evaluation from then on
    assert armature.eye_servo.status == ""
    assert all(other.eye_servo.status == "" and other.as_pointer() not in live._unpredictable for other in others)


@pytest.mark.parametrize("failing", ["step", "write"])
def test_one_rig_failing_before_the_evaluation_leaves_the_others_served_before_it(empty_scene, monkeypatch, failing):
    """Two rigs on one ball: the one whose step (or pose write) fails before the evaluation is served after
    it from then on; the other is still served before it every frame, and both reach the ball."""
    live = _registered("rig.live")
    session_module = _registered("rig.session")
    pose_module = _registered("rig.pose")
    prediction_module = _registered("rig.prediction")
    scene = empty_scene
    first, first_camera, ball = rig_with_ball(scene)
    second, second_camera = _second_rig_on(scene, ball)
    _keyed_ball(ball)
    first.eye_servo.live = second.eye_servo.live = True
    held = []
    holds = prediction_module.Prediction.holds

    def counted(self, depsgraph, frame, session, state, seen=None):
        result = holds(self, depsgraph, frame, session, state, seen)
        if result:
            held.append((session.armature.name, frame))
        return result
    monkeypatch.setattr(prediction_module.Prediction, "holds", counted)
    failures = []
    if failing == "step":
        stepping = session_module.RigSession.stepping

        def failing_stepping(self, state, depsgraph, dt, *arguments, **options):
            if depsgraph is None and self.armature == second:   # (only the step before the evaluation has none)
                failures.append(scene.frame_current)
                raise RuntimeError("a failure before the evaluation")
            return (yield from stepping(self, state, depsgraph, dt, *arguments, **options))
        monkeypatch.setattr(session_module.RigSession, "stepping", failing_stepping)
    else:
        write = pose_module.ChainState.write
        before_evaluation = []
        pre = live.on_frame_change_pre

        def marked_pre(scene_):
            before_evaluation.append(True)
            try:
                pre(scene_)
            finally:
                before_evaluation.pop()
        monkeypatch.setattr(live, "on_frame_change_pre", marked_pre)

        def failing_write(self):
            if before_evaluation and self.chain.armature == second and not failures:
                failures.append(scene.frame_current)
                raise RuntimeError("a write failing before the evaluation")
            return write(self)
        monkeypatch.setattr(pose_module.ChainState, "write", failing_write)
    live.reset()
    for frame in range(1, 61):
        scene.frame_set(frame)
    assert len(failures) == 1
    assert second.as_pointer() in live._unpredictable and first.as_pointer() not in live._unpredictable
    assert [f for name, f in held if name == first.name] == list(range(3, 61))    # the other rig, every frame
    assert [f for name, f in held if name == second.name] == list(range(3, failures[0]))
    for armature, camera in ((first, first_camera), (second, second_camera)):
        assert armature.eye_servo.status == ""
        assert np.linalg.norm(view_fraction(scene, camera, ball) - 0.5) < 1e-2


def test_rigs_whose_coming_frame_is_not_known_are_served_after_the_evaluation(empty_scene):
    """A target held by a constraint, a rig that records, a chain bone keyed: no prediction (each says why)."""
    Prediction = _registered("rig.prediction").Prediction
    RigSession = _registered("rig.session").RigSession
    scene = empty_scene
    armature, camera, ball = rig_with_ball(scene)
    _keyed_ball(ball)
    depsgraph = bpy.context.evaluated_depsgraph_get()

    def why():
        session = RigSession(armature, scene)
        session.freeze_targets()
        session.step(session.read_state(), depsgraph, 0.0)
        return Prediction.build(session, scene, depsgraph)

    prediction, reason = why()
    assert prediction is not None and reason is None, reason
    armature.eye_servo.record = True
    assert why() == (None, "it records keys")
    armature.eye_servo.record = False
    armature.pose.bones["neck"].keyframe_insert("rotation_quaternion", frame=1)
    assert why() == (None, "bone 'neck' of the chain is animated")
    armature.animation_data_clear()
    holder = bpy.data.objects.new("Holder", None)
    scene.collection.objects.link(holder)
    constraint = ball.constraints.new("COPY_LOCATION")
    constraint.target = holder
    bpy.context.view_layer.update()
    prediction, reason = why()
    assert prediction is None and "'Ball' has constraints" in reason


def test_a_rig_whose_step_before_the_evaluation_fails_is_served_after_it(empty_scene, monkeypatch):
    """Anything raised in frame_change_pre: the rig starts again and is served after the evaluation from
    then on (not stepped twice, not stopped), and plays on to the ball."""
    live = _registered("rig.live")
    session_module = _registered("rig.session")
    original = session_module.RigSession.stepping
    failed = []

    def failing_before_evaluation(self, state, depsgraph, dt, *arguments, **options):
        if depsgraph is None:                                  # (only the step before the evaluation has none)
            failed.append(dt)
            raise RuntimeError("a failure before the evaluation")
        return (yield from original(self, state, depsgraph, dt, *arguments, **options))
    monkeypatch.setattr(session_module.RigSession, "stepping", failing_before_evaluation)
    scene = empty_scene
    armature, camera, ball = _live_on_keyed_ball(scene)
    for frame in range(1, 61):
        scene.frame_set(frame)
    assert len(failed) == 1                                    # tried once, then served after the evaluation
    assert armature.as_pointer() in live._unpredictable
    assert armature.eye_servo.status == ""
    view = view_fraction(scene, camera, ball)
    assert np.linalg.norm(view - 0.5) < 1e-2


def test_a_chain_bone_removed_while_playing_leaves_the_rig_serving_on_the_chain_left(empty_scene):
    """The neck removed in Edit Mode while the rig is served before the evaluation: its pose write says in
    plain words which bone is gone (``pose._pose_indices``, not an index error), nothing else of the pose is
    written, and the rig starts again on the chain that is left (the head now on the spine) and reaches the
    ball, its Status clear."""
    live = _registered("rig.live")
    pose_module = _registered("rig.pose")
    scene = empty_scene
    armature, camera, ball = _live_on_keyed_ball(scene)
    for frame in range(1, 11):
        scene.frame_set(frame)
    entry = live._rigs[armature.as_pointer()]
    assert entry.prediction is not None and "neck" in entry.session.chain.bones
    bpy.context.view_layer.objects.active = armature
    bpy.ops.object.mode_set(mode="EDIT")
    armature.data.edit_bones.remove(armature.data.edit_bones["neck"])
    bpy.ops.object.mode_set(mode="OBJECT")
    hips = tuple(armature.pose.bones["hips"].rotation_quaternion) + tuple(armature.pose.bones["hips"].rotation_euler)
    with pytest.raises(pose_module.RigError, match="no bone named 'neck' any more"):
        entry.state.write()                                   # (the old chain's pose: refused, nothing written)
    assert tuple(armature.pose.bones["hips"].rotation_quaternion) + tuple(armature.pose.bones["hips"].rotation_euler) == hips
    for frame in range(11, 61):
        scene.frame_set(frame)
    assert armature.eye_servo.status == ""
    chain = live._rigs[armature.as_pointer()].session.chain
    assert "neck" not in chain.bones and chain.bones[-1] == "eye"
    assert tuple(armature.pose.bones["hips"].rotation_quaternion) + tuple(armature.pose.bones["hips"].rotation_euler) == hips
    view = view_fraction(scene, camera, ball)
    assert np.linalg.norm(view - 0.5) < 1e-2


@pytest.mark.parametrize("kinds", ["sphere_and_point", "four_points", "centre_polygon_point", "line_and_point", "circle",
                                   "cylinder", "line_between", "four_points_binding"])
@pytest.mark.parametrize("rig", ["humanoid", "rigify", "bvh"])
def test_every_kind_on_every_rig_moves_the_same_served_before_or_after_the_evaluation(rig, kinds, monkeypatch):
    """The sample humanoid, Rigify's metarig and the CMU BVH skeleton, each with several target kinds together
    (a line between two objects among them, and four points with Limit Rotation binding the trunk's twist),
    the targets keyed to move: the rig served before the evaluation (every frame that plays on) moves as the
    rig served after it."""
    from mathutils import Vector
    from test_convergence import KINDS, build
    binding = kinds.endswith("_binding")
    scene, armature = build(rig, KINDS[kinds.removesuffix("_binding")], binding=binding)
    settings = armature.eye_servo
    settings.live = True
    objects = {o for t in settings.targets for o in (t.object, t.second_object) if o is not None}
    for obj in objects:                                        # each target drifts sideways and down over the play
        obj.keyframe_insert("location", frame=1)
        obj.location = obj.location + Vector((0.06, 0.0, -0.04))
        obj.keyframe_insert("location", frame=30)
    scene.frame_start, scene.frame_end = 1, 40
    scene.frame_set(1)
    bpy.context.view_layer.update()
    start = {b.name: (tuple(b.rotation_quaternion), tuple(b.rotation_euler), tuple(b.location)) for b in armature.pose.bones}
    camera = settings.camera
    frames = range(1, 25)
    confirmed = _count_holds(monkeypatch)
    after = _played_through(scene, armature, camera, None, frames, predict=False)
    assert confirmed == []
    for bone in armature.pose.bones:
        bone.rotation_quaternion, bone.rotation_euler, bone.location = start[bone.name]
    session_module = _registered("rig.session")
    results = []
    law, laws = session_module.servo_step, session_module.servo_steps

    def recorded(*arguments):
        results.append(law(*arguments))
        return results[-1]

    def recorded_together(requests):                         # (the steps before the evaluation: ``run_steps``)
        done = laws(requests)
        results.extend(done)
        return done
    monkeypatch.setattr(session_module, "servo_step", recorded)
    monkeypatch.setattr(session_module, "servo_steps", recorded_together)
    before = _played_through(scene, armature, camera, None, frames, predict=True)
    assert confirmed == list(frames[2:]), armature.eye_servo.status
    for ours, theirs in zip(before[:2], after[:2]):         # poses and error norms
        np.testing.assert_allclose(ours, theirs, atol=1e-4)
    assert before[1][-1] < before[1][1]                       # and it does servo
    if binding:                                               # (the limits did bind on the way)
        assert any(r.critical.any() or r.saturated.any() for r in results)


def test_rigs_added_removed_or_linked_while_playing_are_served_or_forgotten(empty_scene):
    """The live rigs come from a scan of the scene kept while the objects in its collections and the file's
    armatures keep their numbers (``scene_armatures``): a rig made live, one added, one removed (an empty
    added with it: the numbers unchanged), one unlinked from the scene and one linked in from another scene
    while the timeline plays are served, or forgotten, without an error."""
    live = _registered("rig.live")
    scene = empty_scene
    first, _, ball = rig_with_ball(scene)
    second, _ = _second_rig_on(scene, ball)
    _keyed_ball(ball, frames=(1, 80))
    first.eye_servo.live = True
    live.reset()

    def moved(armature, frames):
        before = pose_of(armature)
        for frame in frames:
            scene.frame_set(frame)
        return float(np.abs(pose_of(armature) - before).max()) > 1e-4

    assert moved(first, range(1, 4)) and not moved(second, range(4, 6))
    second.eye_servo.live = True                                  # made live while playing
    assert moved(second, range(6, 9))
    third, _ = _second_rig_on(scene, ball)                        # added while playing
    third.location = (-0.8, 0.0, 0.0)
    third.eye_servo.live = True
    assert moved(third, range(9, 12))
    bpy.data.objects.remove(second)                               # removed while playing, an empty added:
    bpy.data.objects.new("Added", None)                            # (the counts as they were)
    scene.collection.objects.link(bpy.data.objects["Added"])
    assert moved(first, range(12, 15))
    assert first.eye_servo.status == "" and third.eye_servo.status == ""
    scene.collection.objects.unlink(third)                        # unlinked while playing: no longer served
    before = pose_of(third)
    scene.frame_set(15)
    assert float(np.abs(pose_of(third) - before).max()) == 0.0
    scene.collection.objects.link(third)
    other = bpy.data.scenes.new("Other scene")                    # linked in: the file's numbers unchanged
    fourth, _ = _second_rig_on(scene, ball)
    fourth.location = (0.0, 0.8, 0.0)
    fourth.eye_servo.live = True
    for collection in list(fourth.users_collection):
        collection.objects.unlink(fourth)
    other.collection.objects.link(fourth)
    assert not moved(fourth, range(16, 18))                       # (in the other scene: not this one's)
    scene.collection.objects.link(fourth)
    other.collection.objects.unlink(fourth)
    assert moved(fourth, range(18, 19 + live.RESCAN_EVERY))
    assert all(a.eye_servo.status == "" for a in (first, third, fourth))


def test_the_scene_is_counted_once_a_frame_change(empty_scene, monkeypatch):
    """The scene's objects are counted (``scene_armatures``) once a frame change: by the frame_change_pre
    handler when it serves rigs before the evaluation, its scan then used by the frame_change_post handler;
    by the post handler alone when the pre handler did not count (a sub-frame, nothing predicted)."""
    live = _registered("rig.live")
    scene = empty_scene
    first, _, ball = rig_with_ball(scene)
    _keyed_ball(ball, frames=(1, 40))
    first.eye_servo.live = True
    live.reset()
    counts, count = [], live._scene_counts

    def counted(scene_):
        counts.append(scene_.frame_current)
        return count(scene_)
    monkeypatch.setattr(live, "_scene_counts", counted)
    for frame in range(1, 5):                                   # (the prediction is built on the way)
        scene.frame_set(frame)
    assert live.predicting()
    del counts[:]
    for frame in range(5, 10):
        scene.frame_set(frame)
    assert counts == list(range(5, 10))                         # once each, by the pre handler
    assert live._counted_for is None                            # (forgotten by the post handler)
    scene.frame_set(10, subframe=0.5)                           # the pre handler serves no sub-frame
    assert counts[-1:] == [10] and len(counts) == 6
    live.reset()                                                # nothing predicted: the post handler counts
    scene.frame_set(11)
    assert counts[-1:] == [11] and len(counts) == 7
    second, _ = _second_rig_on(scene, ball)                     # a rig added between two frames is served
    second.eye_servo.live = True
    before = pose_of(second)
    for frame in range(12, 15):
        scene.frame_set(frame)
    assert float(np.abs(pose_of(second) - before).max()) > 1e-4
    assert first.eye_servo.status == "" and second.eye_servo.status == ""


def test_a_crowd_served_together_moves_as_each_rig_served_alone(empty_scene, monkeypatch):
    """Six rigs on one moving ball, one of them with its eye's Limit Rotation at +-0.03 rad (REDUNDANCY
    brakes it): served before the evaluation, their J and their law's steps taken together (``run_steps``:
    ``kinematics.stacked_jacobians``; ``servo.batch``, the free steps stacked, the braked ones alone), every
    rig moves as when each J and each step is taken alone."""
    live = _registered("rig.live")
    batch = _registered("servo.batch")
    scene = empty_scene
    rigs, ball = _rigs_on_one_ball(scene, 6)
    tight = rigs[3]
    for constraint in tight.pose.bones["eye"].constraints:
        if constraint.type == "LIMIT_ROTATION":
            constraint.min_x = constraint.min_z = -0.03
            constraint.max_x = constraint.max_z = 0.03
    _keyed_ball(ball, start=(0.35, -1.5, 1.9), end=(-0.45, -1.6, 1.6), frames=(1, 30))
    for armature in rigs:
        armature.eye_servo.live = True
    start = {a.name: [(tuple(b.rotation_quaternion), tuple(b.rotation_euler), tuple(b.rotation_axis_angle))
                      for b in a.pose.bones] for a in rigs}
    stacked, alone = [], []
    free, law = batch._free, batch.servo_step

    def counted_free(*arguments):
        done = free(*arguments)
        stacked.append(sum(result is not None for result in done))
        return done

    def counted_law(*request):
        alone.append(request)
        return law(*request)
    monkeypatch.setattr(batch, "_free", counted_free)
    monkeypatch.setattr(batch, "servo_step", counted_law)
    kinematics = _registered("rig.kinematics")
    stacks, stack = [], kinematics._stacked

    def counted_stack(requests):
        stacks.append(len(requests))
        return stack(requests)
    monkeypatch.setattr(kinematics, "_stacked", counted_stack)
    prediction = _registered("rig.prediction")
    checks, tolerance = [], prediction.Prediction._tolerance

    def counted_check(self, obj, frame):
        checks.append(frame)
        return tolerance(self, obj, frame)
    monkeypatch.setattr(prediction.Prediction, "_tolerance", counted_check)

    def played():
        for armature in rigs:
            for bone, (quaternion, euler, axis_angle) in zip(armature.pose.bones, start[armature.name]):
                bone.rotation_quaternion, bone.rotation_euler, bone.rotation_axis_angle = quaternion, euler, axis_angle
        live.reset()
        poses = []
        for frame in range(1, 36):
            scene.frame_set(frame)
            poses.append([pose_of(a) for a in rigs])
        assert all(a.eye_servo.status == "" for a in rigs), [a.eye_servo.status for a in rigs]
        return np.array(poses)

    together = played()
    assert sum(stacked) > 20 * 5 and alone                        # (the steps were stacked; the braked rig's alone)
    assert sum(stacks) > 30 * 6                                   # (and J: every rig's, nearly every frame,
    assert len(stacks) <= 36                                      # once: after the step, kept for the check and the next)
    # the rigs started together share one trajectory of the ball, checked once a frame against Blender's evaluation
    assert len({id(entry.prediction.trajectory) for entry in live._rigs.values()}) == 1
    assert len(checks) > 30 and len(checks) == len(set(checks))
    monkeypatch.setattr(batch, "SMALLEST_BATCH", 10 ** 9)          # each step of the law alone
    stacked.clear()
    law_alone = played()
    assert sum(stacked) == 0 and sum(stacks) > 30 * 6
    np.testing.assert_allclose(together, law_alone, atol=1e-6)
    monkeypatch.setattr(kinematics, "SMALLEST_STACK", 10 ** 9)     # and each J alone (single precision there)
    stacks.clear()
    each = played()
    assert sum(stacked) == 0 and sum(stacks) == 0
    np.testing.assert_allclose(together, each, atol=1e-5)
    assert float(np.abs(together[-1] - together[0]).max()) > 0.05  # (they do move)
    braked = np.abs(together[:, 3] - together[0, 3]).max()
    assert braked > 1e-3                                          # (the tight rig moves too)
