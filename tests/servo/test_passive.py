"""Passive perception (section 5.2): the stack of targets, the gaze order, dwell, release,
re-arming, hysteresis, the plain-data round trip and a closed loop on decaying errors."""

import json
import math

import pytest

from addon.behavior import Decision, PassiveParams, PassiveState, step

DT = 1 / 24
PARAMS = PassiveParams()


def simulate(count, visible_at, errors_at, steps, params=PARAMS, roundtrip=False):
    """Decisions of ``steps`` steps; ``visible_at(k)``, ``errors_at(k, active)`` per step k.

    With ``roundtrip`` the state goes through to_dict, JSON and from_dict between steps,
    as a Blender add-on storing it in properties would do."""
    state, active, decisions = PassiveState.initial(count), None, []
    for k in range(steps):
        decision = step(state, params, visible_at(k), errors_at(k, active), DT)
        decisions.append(decision)
        state, active = decision.state, decision.active
        if roundtrip:
            state = PassiveState.from_dict(json.loads(json.dumps(state.to_dict())))
    return decisions


def steps_with(decisions, event):
    return [k for k, d in enumerate(decisions) if event in d.events]


def events_of(decisions, kind):
    """Target indices of the events of one kind ('gaze', 'release' ...) in order."""
    return [int(e.split()[1]) for d in decisions for e in d.events if e.startswith(kind + " ")]


def closed_loop(initial, enter):
    """errors_at for a servo that makes the active target's error decay as exp(-3 t)."""
    errors = list(initial)

    def errors_at(k, active):
        if active is not None:
            errors[active] *= math.exp(-3 * DT)
        return list(errors)
    return errors_at, lambda k: [k >= e for e in enter]


def test_one_ball_idle_gaze_dwell_release_idle_with_the_right_timings():
    decisions = simulate(1, lambda k: [k >= 5], lambda k, a: [0.05 if k < 20 else 0.001], 120)
    assert all((d.state.mode, d.active, d.events) == ("IDLE", None, ()) for d in decisions[:5])
    assert decisions[5].events == ("push 0", "gaze 0")
    assert all(d.state.sub == "GAZE" and d.active == 0 for d in decisions[5:20])
    assert decisions[20].events == ("dwell 0",)
    [released] = steps_with(decisions, "release 0")
    assert abs((released - 20) * DT - PARAMS.dwell_time) <= DT + 1e-9
    assert all(d.state.sub == "DWELL" and d.active == 0 for d in decisions[20:released])
    [idle] = steps_with(decisions, "idle")
    assert abs((idle - released) * DT - PARAMS.release_time) <= DT + 1e-9
    for d in decisions[released:idle]:
        assert (d.state.sub, d.state.stack, d.active) == ("RELEASE", [], None)
    assert all((d.state.mode, d.state.sub, d.active) == ("IDLE", "", None)
               for d in decisions[idle:])
    assert steps_with(decisions, "push 0") == [5]     # still in view, never pushed again


def test_three_balls_newest_first_and_the_interrupted_ones_resumed():
    enter = [12, 24, 36]        # 0.5 s, 1 s, 1.5 s
    low_from = [18, 40, 40]     # ball 0 is in DWELL when ball 1 arrives

    def errors_at(k, active):
        return [0.001 if k >= low else 0.1 for low in low_from]
    decisions = simulate(3, lambda k: [k >= e for e in enter], errors_at, 200)
    assert decisions[18].events == ("dwell 0",)
    assert decisions[24].events == ("push 1", "gaze 1")     # DWELL on 0 interrupted
    assert (decisions[24].state.stack, decisions[24].state.sub) == ([0, 1], "GAZE")
    assert decisions[36].state.stack == [0, 1, 2] and decisions[36].active == 2
    assert events_of(decisions, "gaze") == [0, 1, 2, 1, 0]
    assert events_of(decisions, "release") == [2, 1, 0]
    [released] = steps_with(decisions, "release 2")
    assert decisions[released].state.stack == [0, 1]
    assert decisions[released].active == 1      # RELEASE already turns to the next one
    assert decisions[-1].state.mode == "IDLE" and decisions[-1].active is None


def test_a_seen_ball_in_view_is_not_pushed_again_until_rearmed():
    out = set(range(120, 126)) | set(range(180, 195))   # away 0.25 s, then 0.625 s
    decisions = simulate(1, lambda k: [k not in out], lambda k, a: [0.0], 260)
    assert steps_with(decisions, "push 0") == [0, 195]   # first step: already in view
    [rearmed] = steps_with(decisions, "rearm 0")
    assert 180 <= rearmed < 195
    assert abs((rearmed - 179) * DT - PARAMS.rearm_time) <= DT + 1e-9
    assert decisions[130].state.seen == [True]          # back too early: still seen
    assert events_of(decisions, "release") == [0, 0]


def test_hysteresis_keeps_dwell_while_the_error_hovers_around_the_threshold():
    decisions = simulate(1, lambda k: [True], lambda k, a: [(0.0095, 0.0105)[k % 2]], 60)
    assert steps_with(decisions, "dwell 0") == [0]
    assert steps_with(decisions, "gaze 0") == [0]
    [released] = steps_with(decisions, "release 0")
    assert all(d.state.sub == "DWELL" for d in decisions[:released])
    assert abs(released * DT - PARAMS.dwell_time) <= DT + 1e-9
    state = step(PassiveState.initial(1), PARAMS, [True], [0.005], DT).state
    assert step(state, PARAMS, [True], [0.014], DT).state.sub == "DWELL"
    assert step(state, PARAMS, [True], [0.015], DT).state.sub == "GAZE"


@pytest.mark.parametrize("error", [None, math.nan, math.inf])
def test_an_error_that_cannot_be_computed_is_not_below_the_threshold(error):
    gaze = step(PassiveState.initial(1), PARAMS, [True], [error], DT)
    assert (gaze.state.sub, gaze.active) == ("GAZE", 0)
    dwell = step(PassiveState.initial(1), PARAMS, [True], [0.0], DT).state
    assert step(dwell, PARAMS, [True], [error], DT).state.sub == "GAZE"


def test_zero_release_time_goes_on_in_the_same_step():
    params = PassiveParams(release_time=0.0)
    decisions = simulate(1, lambda k: [True], lambda k, a: [0.0], 40, params=params)
    [released] = steps_with(decisions, "release 0")
    assert decisions[released].events == ("release 0", "idle")


def test_round_trip_through_plain_data_gives_the_same_decisions():
    def run(roundtrip):
        errors_at, visible_at = closed_loop([0.4, 0.3, 0.5], [5, 15, 30])
        return simulate(3, visible_at, errors_at, 300, roundtrip=roundtrip)
    straight, rebuilt = run(False), run(True)
    assert rebuilt == straight
    assert len({d.events for d in straight}) > 5       # the run did go through the states
    for d in straight:
        for value in d.state.to_dict().values():
            assert type(value) in (str, int, float, bool, list)
            if isinstance(value, list):
                assert all(type(v) in (int, float, bool) for v in value)


def test_closed_loop_releases_every_ball_and_ends_idle():
    enter = [5, 15, 30, 12 * 24]        # the last one arrives long after the machine idled
    errors_at, visible_at = closed_loop([0.4, 0.3, 0.5, 0.2], enter)
    decisions = simulate(4, visible_at, errors_at, 20 * 24)
    assert events_of(decisions, "push") == [0, 1, 2, 3]
    assert events_of(decisions, "release") == [2, 1, 0, 3]
    assert len(steps_with(decisions, "idle")) == 2
    final = decisions[-1]
    assert (final.state.mode, final.state.stack, final.active) == ("IDLE", [], None)
    assert final.state.seen == [True] * 4
    released_errors = errors_at(0, None)
    assert all(e < PassiveParams.threshold * 1.5 for e in released_errors)


def test_step_does_not_mutate_its_input():
    state = PassiveState.initial(2)
    before = state.to_dict()
    decision = step(state, PARAMS, [True, False], [0.5, None], DT)
    assert isinstance(decision, Decision)
    assert state.to_dict() == before
    assert decision.state.stack == [0] and state.stack == []


@pytest.mark.parametrize("kwargs", [
    {"threshold": 0.0}, {"threshold": math.nan}, {"dwell_time": -1.0},
    {"release_time": math.inf}, {"rearm_time": -0.1}, {"threshold": "0.01"},
])
def test_bad_parameters_raise(kwargs):
    with pytest.raises(ValueError):
        PassiveParams(**kwargs)


@pytest.mark.parametrize("visible, errors, dt", [
    ([True], [0.1, 0.1], DT), ([True, True, True], [0.1, 0.1], DT),
    ([True, True], [0.1], DT), ([True, True], [0.1, "far"], DT),
    ([True, True], [0.1, 0.1], 0.0), ([True, True], [0.1, 0.1], -DT),
    ([True, True], [0.1, 0.1], math.nan), ([True, True], [0.1, 0.1], math.inf),
])
def test_bad_step_input_raises(visible, errors, dt):
    with pytest.raises(ValueError):
        step(PassiveState.initial(2), PARAMS, visible, errors, dt)


def test_bad_states_raise():
    good = PassiveState.initial(2).to_dict()
    for change in ({"mode": "SLEEP"}, {"sub": "DWELL"}, {"stack": [3]}, {"stack": [0, 0]},
                   {"away": [0.0]}, {"mode": "ATTEND", "sub": "GAZE"}):
        with pytest.raises(ValueError):
            PassiveState.from_dict({**good, **change})
    with pytest.raises(ValueError):
        PassiveState.from_dict({"mode": "IDLE"})
    with pytest.raises(ValueError):
        PassiveState.initial(-1)
