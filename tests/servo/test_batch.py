"""Many rigs' steps at once (``servo.batch.servo_steps``): each the step ``servo_step`` takes for it, on
every path (the free step done stacked, every other handed to the law alone), and the free steps really
done stacked."""

import numpy as np
import pytest

from addon.servo import JointLimits, ServoError, ServoSettings, servo_step
from addon.servo import batch

DT = 1 / 30


def _request(rng, l=3, n=9, method="REDUNDANCY", near_limit=False, weak=False, rank_deficient=False, weights=True,
             feature=True, boosted=True, limits_kind="box", gain=3.0):
    """One rig's step: H (l x n), its error, q inside its limits, and the optional inputs."""
    H = rng.normal(0.0, 1.0, (l, n))
    if not weak and not rank_deficient:        # singular values 0.5 to 1: no weak direction (conditioning 0.1)
        u, s, vt = np.linalg.svd(H, full_matrices=False)
        H = (u * rng.uniform(0.5, 1.0, s.size)) @ vt
    if weak:                                   # one direction 1/1000 of the others: weak (and damped when asked far)
        u, s, vt = np.linalg.svd(H, full_matrices=False)
        s[-1] = s[0] * 1e-3
        H = (u * s) @ vt
    if rank_deficient:
        H[-1] = H[0]
    error = rng.normal(0.0, 0.05, l)
    if limits_kind == "speeds":
        limits = JointLimits.make(np.full(n, -np.inf), np.full(n, np.inf), np.full(n, 20.0))
    elif limits_kind == "slow":                # the speed limits bind (about 0.1 rad/s asked)
        limits = JointLimits.make(np.full(n, -1.0), np.full(n, 1.0), np.full(n, 0.02))
    else:
        limits = JointLimits.make(np.full(n, -1.0), np.full(n, 1.0), np.full(n, 20.0))
    q = rng.uniform(-0.5, 0.5, n)
    if near_limit:                             # a joint in its upper zone, or at its lower bound
        q[rng.integers(n)] = 0.97 if near_limit != "lower" else -1.0
    settings = ServoSettings(gain=gain, method=method)
    w = rng.uniform(0.2, 2.0, n) if weights else None
    if weights == "zero":
        w[0] = 0.0
    velocity = rng.normal(0.0, 0.02, l) if feature else None
    z = rng.normal(0.0, 0.3, n) if boosted else None
    joints = (np.arange(n) >= n - 2).astype(float) if boosted else None
    return (H, error, q, DT, limits, settings, w, velocity, None, None, z, joints)


def _same(ours, theirs):
    if isinstance(theirs, Exception):              # (the law's own exception, as a value)
        assert type(ours) is type(theirs) and str(ours) == str(theirs)
        return
    assert not isinstance(ours, Exception), ours
    scale = 1.0 + float(np.abs(theirs.velocity).max())
    np.testing.assert_allclose(ours.velocity, theirs.velocity, rtol=0.0, atol=1e-12 * scale)
    assert (ours.task_scale, ours.rank, ours.bent, ours.weak, ours.gain) == \
        (theirs.task_scale, theirs.rank, theirs.bent, theirs.weak, theirs.gain)
    assert ours.held_back == pytest.approx(theirs.held_back, abs=1e-12)
    assert np.array_equal(ours.critical, theirs.critical) and np.array_equal(ours.saturated, theirs.saturated)


def _alone(request):
    try:
        return servo_step(*request)
    except Exception as exc:
        return exc


def _counted(monkeypatch):
    """The requests the batch hands to the law alone."""
    alone = []
    law = batch.servo_step

    def counted(*request):
        alone.append(request)
        return law(*request)
    monkeypatch.setattr(batch, "servo_step", counted)
    return alone


@pytest.mark.parametrize("method", ["NONE", "GRADIENT", "REDUNDANCY"])
@pytest.mark.parametrize("l, n", [(2, 6), (3, 9), (8, 12), (6, 6), (9, 7)])
def test_free_steps_are_the_laws_and_taken_stacked(monkeypatch, method, l, n):
    rng = np.random.default_rng(l * 100 + n)
    requests = [_request(rng, l, n, method, weights=bool(k % 3), feature=bool(k % 2), boosted=bool(k % 4))
                for k in range(40)]
    expected = [_alone(r) for r in requests]
    alone = _counted(monkeypatch)
    results = batch.servo_steps(requests)
    for ours, theirs in zip(results, expected):
        _same(ours, theirs)
    free = sum(1 for r in expected if r.task_scale == 1.0 and not r.critical.any() and r.weak == 0)
    assert free >= 30                                          # (the case: most steps are free)
    assert len(alone) == len(requests) - free                  # every free step stacked, only the others alone


def test_every_other_step_is_the_laws(monkeypatch):
    """Weak and missing directions, joints near their limits, speed-only limits, weight 0, mixed with free
    steps, several sizes and methods in one call: each rig's result is the law's."""
    rng = np.random.default_rng(7)
    requests = []
    for k in range(120):
        requests.append(_request(rng, *((3, 9), (8, 12), (2, 6))[k % 3], method=("NONE", "GRADIENT", "REDUNDANCY")[k % 3 - 1],
                                 near_limit={0: True, 1: "lower"}.get(k % 5, False), weak=k % 7 == 0, rank_deficient=k % 11 == 0,
                                 weights="zero" if k % 13 == 0 else bool(k % 2), limits_kind={0: "speeds", 1: "slow"}.get(k % 4, "box"),
                                 gain=(3.0, 50.0)[k % 2]))
    expected = [_alone(r) for r in requests]
    alone = _counted(monkeypatch)
    results = batch.servo_steps(requests)
    for ours, theirs in zip(results, expected):
        _same(ours, theirs)
    kinds = {"critical": any(r.critical.any() for r in expected), "weak": any(r.weak for r in expected),
             "saturated": any(r.saturated.any() for r in expected),
             "rank": any(r.rank < min(r.velocity.size, 8) and r.rank < 3 for r in expected)}
    assert all(kinds.values()), kinds                          # (the cases are there)
    assert 0 < len(alone) < len(requests)


def test_refused_steps_say_what_the_law_says(monkeypatch):
    """NaN in H, in the error, in q, a zero H, all weights 0, weights of the wrong size, a time step of 0,
    reach weights negative: the same ServoError as the law's, and the other rigs' steps as they were."""
    rng = np.random.default_rng(3)
    good = [_request(rng) for _ in range(8)]
    bad = []
    for change in range(9):
        H, error, q, dt, limits, settings, w, velocity, secondary, reach, z, joints = _request(rng)
        if change == 0:
            H = H.copy(); H[1, 2] = np.nan
        elif change == 1:
            error = error.copy(); error[0] = np.inf
        elif change == 2:
            q = q.copy(); q[3] = np.nan
        elif change == 3:
            H = np.zeros_like(H)
        elif change == 4:
            w = np.zeros_like(w)
        elif change == 5:
            w = w[:-1]
        elif change == 6:
            dt = 0.0
        elif change == 7:
            H, error, velocity = H * 1e-14, error * 1e-14, None     # (H is zero to the law; the step would be small)
        else:
            reach = -np.ones(q.size)
        bad.append((H, error, q, dt, limits, settings, w, velocity, secondary, reach, z, joints))
    requests = good[:4] + bad + good[4:]
    expected = [_alone(r) for r in requests]
    assert sum(isinstance(r, ServoError) for r in expected) == len(bad)
    alone = _counted(monkeypatch)
    results = batch.servo_steps(requests)
    for ours, theirs in zip(results, expected):
        _same(ours, theirs)
    assert len(alone) == len(bad)                              # the good ones still stacked


def test_short_and_odd_requests_are_the_laws():
    """Fewer requests of a size than ``SMALLEST_BATCH``, a secondary task (always alone), requests without
    their optional trailing arguments."""
    rng = np.random.default_rng(11)
    requests = [_request(rng)[:7] for _ in range(batch.SMALLEST_BATCH)]          # no optional arguments
    requests += [_request(rng, 2, 6) for _ in range(batch.SMALLEST_BATCH - 1)]   # too few of that size
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng)
    requests.append((H, error, q, dt, limits, settings, w, velocity, rng.normal(0.0, 0.1, q.size)))
    for ours, theirs in zip(batch.servo_steps(requests), [_alone(r) for r in requests]):
        _same(ours, theirs)


def test_what_the_law_refuses_by_its_sums_and_shapes_is_refused_here_too(monkeypatch):
    """Inputs every entry of which is a number but that the law still refuses or fails on: q infinite on a
    chain without position limits, q and weights whose sums overflow, an infinite time step, an H whose squared
    singular values overflow when summed, an empty H, a
    boosted task of NaN where the task leaves no kernel (l >= n), boosted joints of the wrong size, ragged
    reach weights: each gives what the law gives (its exception), the good rigs' steps stay stacked, and
    nothing is raised."""
    rng = np.random.default_rng(5)
    cases = []
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng, limits_kind="speeds")
    cases.append((H, error, np.where(np.arange(q.size) == 2, np.inf, q), dt, limits, settings, w, velocity, None,
                  reach, z, joints))
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng, limits_kind="speeds")
    cases.append((H, error, np.full(q.size, 1e308), dt, limits, settings, w, velocity, None, reach, z, joints))
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng)
    cases.append((H, error, q, dt, limits, settings, np.full(q.size, 1e308), velocity, None, reach, z, joints))
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng)
    cases.append((H, error, q, np.inf, limits, settings, w, velocity, None, reach, z, joints))
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng)
    rows = np.linalg.svd(H, full_matrices=False)[2] * 1.2e154          # each sigma^2 finite, their sum not
    cases.append((rows, error, q, dt, limits, settings, None, velocity, None, reach, z, joints))
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng)
    cases.append((H, error, q, dt, limits, settings, w, velocity, None, reach, z, joints[:-1]))
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng)
    cases.append((H, error, q, dt, limits, settings, w, velocity, None, [[1.0, 2.0], [3.0]], z, joints))
    requests = [_request(rng) for _ in range(6)] + cases
    # the same for tasks without a kernel (9 x 7), a boosted task of NaN among them, and empty tasks
    tall = [_request(rng, 9, 7) for _ in range(5)]
    H, error, q, dt, limits, settings, w, velocity, _, reach, z, joints = _request(rng, 9, 7)
    tall.append((H, error, q, dt, limits, settings, w, velocity, None, reach, np.full(q.size, np.nan), joints))
    empty = [(np.zeros((0, 9)), np.zeros(0)) + _request(rng)[2:] for _ in range(batch.SMALLEST_BATCH)]
    requests += tall + empty
    expected = [_alone(r) for r in requests]
    refused = [isinstance(r, Exception) for r in expected]
    assert sum(refused) == len(cases) + 1 + len(empty), [type(r).__name__ for r in expected]
    alone = _counted(monkeypatch)
    results = batch.servo_steps(requests)
    for ours, theirs in zip(results, expected):
        if isinstance(theirs, Exception):
            assert type(ours) is type(theirs) and str(ours) == str(theirs)
        else:
            _same(ours, theirs)
    assert len(alone) == sum(refused)                          # (the good ones stacked)


def test_groups_of_other_sizes_never_share_their_stacked_weights():
    """Groups of several sizes whose weights have the same bytes (none given; all 1, count x n equal), one
    call after another: each rig's step is the law's (a cache of the stacked weights keyed on the bytes
    alone handed a group another's, and broadcasting failed)."""
    rng = np.random.default_rng(9)
    calls = [[_request(rng, 3, 6, weights=False) for _ in range(5)] + [_request(rng, 3, 7, weights=False) for _ in range(5)],
             [_request(rng, 2, 6)[:6] + (np.ones(6),) for _ in range(4)],
             [_request(rng, 2, 4)[:6] + (np.ones(4),) for _ in range(6)],
             [_request(rng, 2, 6)[:6] + (np.ones((1, 6)),) for _ in range(4)]]     # (the law refuses that shape)
    for requests in calls:
        for ours, theirs in zip(batch.servo_steps(requests), [_alone(r) for r in requests]):
            _same(ours, theirs)


def test_weights_known_by_identity_only_while_read_only():
    """A crowd's sessions pass the same read-only weights every frame, which the batch knows by identity; a
    writable array, or a read-only view of one, is known by its values, so weights changed in place between
    two calls are the new ones. Either way each rig's step is the law's."""
    rng = np.random.default_rng(11)
    requests = [_request(rng, 3, 9) for _ in range(6)]
    fixed = []
    for request in requests:
        w = request[6].copy()
        w.flags.writeable = False
        fixed.append(w)
    read_only = [r[:6] + (w,) + r[7:] for r, w in zip(requests, fixed)]
    for _ in range(2):                                          # (the second call: the weights known by identity)
        for ours, theirs in zip(batch.servo_steps(read_only), [_alone(r) for r in read_only]):
            _same(ours, theirs)
    assert (9, tuple(map(id, fixed))) in batch._known_scales   # (kept with the arrays themselves)
    writable = [r[:6] + (r[6].copy(),) + r[7:] for r in requests]
    before = batch.servo_steps(writable)
    for r in writable:
        r[6][:] = rng.uniform(0.2, 2.0, 9)                      # (the same arrays, other weights)
    after = batch.servo_steps(writable)
    for ours, theirs in zip(after, [_alone(r) for r in writable]):
        _same(ours, theirs)
    assert not np.allclose(before[0].velocity, after[0].velocity)
    bases = [r[6].copy() for r in requests]                     # read-only views of weights that change
    views = []
    for base in bases:
        view = base.view()
        view.flags.writeable = False
        views.append(view)
    viewed = [r[:6] + (v,) + r[7:] for r, v in zip(requests, views)]
    batch.servo_steps(viewed)
    for base in bases:
        base[:] = rng.uniform(0.2, 2.0, 9)
    for ours, theirs in zip(batch.servo_steps(viewed), [_alone(r) for r in viewed]):
        _same(ours, theirs)
