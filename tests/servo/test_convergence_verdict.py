"""The bake's verdict on its error norms (``servo.convergence``)."""

import numpy as np

from addon.servo import convergence
from addon.servo.convergence import NOT_REDUCED, OK, ON_ITS_WAY, REACHED, verdict


def test_an_error_that_decays_as_the_law_promises_is_reached():
    norms = 0.6 * (1 - 0.2) ** np.arange(60)          # exp(-lambda t): 0.6 -> 1e-6
    assert verdict(norms) == (OK, "")


def test_an_error_that_came_down_but_not_enough_is_on_its_way():
    kind, message = verdict(0.6 * (1 - 0.01) ** np.arange(60))   # a low gain: 0.6 -> 0.332
    assert kind == ON_ITS_WAY
    assert "0.332 at the last frame (0.6 at the first)" in message and "more frames" in message


def test_an_error_that_never_came_down_is_not_reduced():
    kind, message = verdict([0.58, 0.58, 0.579, 0.58])           # locked joints: nothing moves
    assert kind == NOT_REDUCED
    assert "did not come down (0.58 at the first frame, 0.58 at the last)" in message


def test_a_target_that_runs_ahead_of_the_servo_is_on_its_way_not_refused():
    # a centred target that starts moving: the error grows from 0, the law follows with a lag
    assert verdict([0.0, 0.02, 0.04, 0.05, 0.05])[0] == ON_ITS_WAY


def test_nothing_to_judge():
    assert verdict([]) == (OK, "")
    assert verdict([0.5]) == (OK, "")                  # one frame only measures
    assert verdict([0.5, REACHED]) == (OK, "")
    assert convergence.NOT_REDUCED_SHARE < 1.0
