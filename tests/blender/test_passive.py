"""Experiment 4 (section 5.2, Figure 7): passive perception as a behaviour over a rest motion.

Three balls; the rest motion turns the body; each ball entering the view is stacked and
looked at until seen for the dwell time; the rest motion's keys stay byte-identical."""

import json

import bpy
import numpy as np
import pytest

from sample_scenes import passive as P
from sample_scenes import scenarios as S


@pytest.fixture
def baked(empty_scene):
    setup = P.build_passive()
    before = S.addon_module("rig.keys").channel_key_state(setup.armature)
    curves = P.bake_passive(setup)
    return setup, curves, before


def test_each_ball_entering_the_view_is_looked_at_then_released(baked):
    setup, curves, _ = baked
    figures = P.figures_of(curves, setup.scene.render.fps)
    names = [name for name, *_ in P.BALLS]
    # the two balls in view at the start are stacked at once, the newest (highest index) on top
    assert curves["events"][1][:2] == ("push 1", "push 2")
    assert figures["push_order"][:3] == [1, 2, 0]
    assert figures["release_order"][:3] == [2, 1, 0]          # every ball seen, newest first
    assert set(figures["release_order"]) == {0, 1, 2}, figures
    assert figures["dwell_error_max"] < 1.5 * P.THRESHOLD     # the hysteresis band: looked at, really
    assert figures["gaze_order"].startswith("-".join(names[i] for i in (2, 1, 0)))


def test_between_balls_the_rest_motion_plays(baked):
    setup, curves, _ = baked
    arm = setup.armature
    resting = np.nonzero(curves["active"] < 0)[0]
    assert resting.size > 60                                   # idle for a while between gazes
    # long enough after a release the gaze layer has decayed: the pose is the rest motion's
    layer = S.addon_module("rig.layer")
    frame = int(curves["frames"][resting[resting.size // 2]])
    track = arm.animation_data.nla_tracks[layer.TRACK_NAME]
    setup.scene.frame_set(frame)
    with_layer = np.array(arm.pose.bones["abdomen"].matrix)
    track.mute = True
    setup.scene.frame_set(frame + 1)
    setup.scene.frame_set(frame)
    rest = np.array(arm.pose.bones["abdomen"].matrix)
    track.mute = False
    assert np.abs(with_layer - rest).max() < 2e-3


def test_rest_motion_keys_untouched_and_state_saved(baked):
    setup, curves, before = baked
    after = S.addon_module("rig.keys").channel_key_state(setup.armature)
    assert before.keys() == after.keys()
    assert all(before[c].tobytes() == after[c].tobytes() for c in before)
    behavior = setup.armature.eye_servo.behavior
    state = json.loads(behavior.state)                          # the machine's state is on the rig
    assert state["mode"] == behavior.mode and len(state["seen"]) == 3
    assert behavior.active == int(curves["active"][-1])


def test_operator_bake_and_reset(empty_scene):
    setup = P.build_passive()
    arm = setup.armature
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=60) == {"FINISHED"}
    behavior = arm.eye_servo.behavior
    assert behavior.state and behavior.mode == "ATTEND"
    assert bpy.ops.eye_servo.behavior_reset() == {"FINISHED"}
    assert behavior.state == "" and behavior.mode == "IDLE" and behavior.active == -1
    assert bpy.ops.eye_servo.clear(frame_start=1, frame_end=60) == {"FINISHED"}
    assert arm.animation_data.nla_tracks.get(S.addon_module("rig.layer").TRACK_NAME) is None


def test_bad_thresholds_are_refused_in_plain_words():
    from types import SimpleNamespace
    from addon.rig.behavior import params_of
    from addon.rig.errors import RigError
    with pytest.raises(RigError, match="passive perception: threshold must be greater than 0"):
        params_of(SimpleNamespace(threshold=0.0, dwell_time=1.0, release_time=0.3, rearm_time=0.5))
    with pytest.raises(RigError, match="dwell_time must not be negative"):
        params_of(SimpleNamespace(threshold=0.01, dwell_time=-1.0, release_time=0.3, rearm_time=0.5))


def test_live_playback_runs_the_behaviour(empty_scene):
    """Live on, no rest motion: playing looks at the balls in view one after the other."""
    setup = P.build_passive()
    arm = setup.armature
    arm.animation_data_clear()                                  # live writes the pose itself
    settings = arm.eye_servo
    settings.use_layer = False
    settings.live = True
    scene = setup.scene
    looked_at = []
    scene.frame_set(1)
    for frame in range(2, 160):
        scene.frame_set(frame)
        assert settings.status == ""
        looked_at.append(settings.behavior.active)
    order = [a for i, a in enumerate(looked_at) if a >= 0 and (i == 0 or looked_at[i - 1] != a)]
    assert order[:2] == [2, 1]                                   # newest first, then the one below it
    state = json.loads(settings.behavior.state)
    assert state["seen"][2]                                      # released, saved on the rig
    scene.frame_set(1)                                           # back to the start: afresh
    assert settings.behavior.state == "" and settings.behavior.mode == "IDLE" and settings.behavior.active == -1
    settings.live = False


def test_a_new_target_starts_a_new_motion_estimate(empty_scene):
    """Feed-forward must not read the switch from one ball to another as the ball's own motion."""
    setup = P.build_passive()
    session = S.addon_module("rig.session").RigSession(setup.armature, setup.scene)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    state = session.read_state()
    chosen = iter([0, 1, 0, 1, 2, 2, 2])

    def alternate(primitives, R_wc, origin):
        index = next(chosen)
        return [p for p in primitives if p.index == index]

    estimates = []
    for _ in range(7):
        state = session.step(state, depsgraph, 1 / 30, select=alternate).state
        estimates.append(session.motion.estimate is not None)
    assert estimates == [False, False, False, False, False, True, True]


def test_an_unforeseen_error_in_a_layered_bake_leaves_nothing_muted(empty_scene, monkeypatch):
    setup = P.build_passive()
    arm = setup.armature
    bpy.context.view_layer.objects.active = arm
    assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=30) == {"FINISHED"}
    layer = S.addon_module("rig.layer")
    track = arm.animation_data.nla_tracks[layer.TRACK_NAME]
    before = S.addon_module("rig.keys").channel_key_state(arm)
    session = S.addon_module("rig.session")
    calls = {"n": 0}
    original = session.RigSession.step

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:
            raise ValueError("boom")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(session.RigSession, "step", failing)
    with pytest.raises(RuntimeError, match="internal error: ValueError: boom"):
        bpy.ops.eye_servo.bake(frame_start=1, frame_end=30)
    assert not track.mute                                         # the gaze track plays again
    assert arm.as_pointer() not in S.addon_module("rig.live").baking
    after = S.addon_module("rig.keys").channel_key_state(arm)
    assert all(before[c].tobytes() == after[c].tobytes() for c in before)


def test_a_bake_is_not_servoed_live_at_the_same_time(empty_scene):
    """Live on while baking: the bake's frame changes must not run the live servo on the same rig."""
    results = []
    for live in (False, True):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        setup = P.build_passive()
        setup.armature.eye_servo.live = live
        bpy.context.view_layer.objects.active = setup.armature
        assert bpy.ops.eye_servo.bake(frame_start=1, frame_end=90) == {"FINISHED"}
        setup.armature.eye_servo.live = False
        results.append(S.addon_module("rig.keys").channel_key_state(setup.armature))
        layer = S.addon_module("rig.layer")
        gaze = layer.layer_key_state(setup.armature)
        results.append(gaze)
    assert results[0].keys() == results[2].keys()
    assert all(results[0][c].tobytes() == results[2][c].tobytes() for c in results[0])
    assert results[1].keys() == results[3].keys()
    assert all(np.array_equal(results[1][c], results[3][c]) for c in results[1])
