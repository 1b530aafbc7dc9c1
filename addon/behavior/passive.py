"""Passive perception (section 5.2): a small hierarchical state machine over the targets.

The rest motion plays while the machine is IDLE. "A ball entering the perception field
provokes the stacking of a new target": the eye servos on the top of the stack, so the
newest target draws the attention and an interrupted one waits below it, to be resumed
once the newer ones are released. ATTEND has three sub-states:

* GAZE: servo on the top until its image error falls below ``threshold``;
* DWELL: keep looking while the error stays below 1.5 x threshold (hysteresis); after
  ``dwell_time`` the target is released: popped and marked *seen*;
* RELEASE: the eye already turns to the next target (or back to rest) while the release
  (the paper's touch before it "swaps to another target") lasts ``release_time``; then
  GAZE on the new top, or IDLE when the stack is empty.

A released target is pushed again only after it has been out of view for ``rearm_time``
and then enters it again. A stacked target that leaves the view stays on the stack. The
state is plain data (str, int, float, bool and lists of them) so that a Blender add-on can
keep it in properties; ``step`` is a pure function and never mutates its input.
"""

import math
import numbers
from dataclasses import dataclass, field, fields
from typing import NamedTuple, Optional, Tuple

IDLE, ATTEND = "IDLE", "ATTEND"
GAZE, DWELL, RELEASE = "GAZE", "DWELL", "RELEASE"
SUBS = {IDLE: ("",), ATTEND: (GAZE, DWELL, RELEASE)}
HYSTERESIS = 1.5    # DWELL falls back to GAZE only at 1.5 x threshold: no flicker
_EPS = 1e-9         # 24 steps of 1/24 s make one second despite rounding


def _finite(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class PassiveParams:
    """Thresholds of the behaviour; times in seconds, the error in view fractions."""

    threshold: float = 0.01     # image error below which the target counts as looked at
    dwell_time: float = 1.0     # how long the error must stay low before the release
    release_time: float = 0.3   # time in RELEASE before the next gaze starts (may be 0)
    rearm_time: float = 0.5     # time out of view before a released target counts again

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not _finite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if value < 0:
                raise ValueError(f"{f.name} must not be negative, got {value!r}")
        if self.threshold <= 0:
            raise ValueError(f"threshold must be greater than 0, got {self.threshold!r}")


@dataclass
class PassiveState:
    """Where the machine is; one entry per target in ``seen``, ``away``, ``was_visible``."""

    mode: str = IDLE                                # IDLE or ATTEND
    sub: str = ""                                   # GAZE, DWELL, RELEASE; '' in IDLE
    stack: list[int] = field(default_factory=list)  # target indices, top last
    timer: float = 0.0                              # s in the current sub-state
    seen: list[bool] = field(default_factory=list)  # released and not yet re-armed
    away: list[float] = field(default_factory=list)  # s out of view
    was_visible: list[bool] = field(default_factory=list)  # in view at the previous step

    def __post_init__(self):
        if self.mode not in SUBS:
            raise ValueError(f"mode must be IDLE or ATTEND, got {self.mode!r}")
        if self.sub not in SUBS[self.mode]:
            raise ValueError(f"sub-state {self.sub!r} does not exist in mode {self.mode}")
        if not len(self.seen) == len(self.away) == len(self.was_visible):
            raise ValueError("seen, away and was_visible must have one entry per target")
        if len(set(self.stack)) != len(self.stack) or any(
                not 0 <= i < self.count for i in self.stack):
            raise ValueError(f"the stack {self.stack} must hold distinct target indices "
                             f"below {self.count}")
        if self.sub in (GAZE, DWELL) and not self.stack:
            raise ValueError(f"{self.sub} needs a target on the stack")

    @property
    def count(self):
        return len(self.seen)

    @classmethod
    def initial(cls, count):
        """IDLE, nothing stacked, nothing seen, nothing in view yet."""
        if not isinstance(count, numbers.Integral) or count < 0:
            raise ValueError(f"the number of targets must be an integer >= 0, got {count!r}")
        return cls(seen=[False] * count, away=[0.0] * count, was_visible=[False] * count)

    def to_dict(self):
        return {f.name: list(v) if isinstance(v, list) else v
                for f in fields(self) for v in [getattr(self, f.name)]}

    @classmethod
    def from_dict(cls, d):
        missing = [f.name for f in fields(cls) if f.name not in d]
        if missing:
            raise ValueError(f"a passive state needs {', '.join(missing)}")
        return cls(mode=str(d["mode"]), sub=str(d["sub"]), stack=[int(i) for i in d["stack"]],
                   timer=float(d["timer"]), seen=[bool(b) for b in d["seen"]],
                   away=[float(a) for a in d["away"]],
                   was_visible=[bool(b) for b in d["was_visible"]])


class Decision(NamedTuple):
    state: PassiveState
    active: Optional[int]       # target to servo on now; None: no gaze task, rest motion
    events: Tuple[str, ...]     # 'rearm i', 'push i', 'gaze i', 'dwell i', 'release i', 'idle'


def _error(value):
    """A target's image error; None or non-finite means "not below any threshold"."""
    if value is None:
        return math.inf
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"an image error must be a number or None, got {value!r}") from exc
    return value if math.isfinite(value) else math.inf


def step(state, params, visible, errors, dt):
    """One step of length ``dt`` (s): ``visible[i]`` (target i in view now) and
    ``errors[i]`` (its image error now, or None) in, the new state and the gaze out."""
    visible = [bool(v) for v in visible]
    errors = [_error(e) for e in errors]
    for name, values in (("visible", visible), ("errors", errors)):
        if len(values) != state.count:
            raise ValueError(f"{name} has {len(values)} entries but the state has "
                             f"{state.count} targets")
    if not (_finite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite time step greater than 0 s, got {dt!r}")

    events, stack, seen = [], list(state.stack), list(state.seen)
    mode, sub, timer = state.mode, state.sub, state.timer + dt
    away = [0.0 if v else a + dt for v, a in zip(visible, state.away)]
    for i in range(state.count):
        if seen[i] and not visible[i] and away[i] >= params.rearm_time - _EPS:
            seen[i] = False
            events.append(f"rearm {i}")
    # Increasing index order: the last pushed is on top and draws the attention.
    pushed = [i for i in range(state.count) if visible[i] and not state.was_visible[i]
              and i not in stack and not seen[i]]
    for i in pushed:
        stack.append(i)
        events.append(f"push {i}")
    # Leave the rest motion, or switch to the newcomer; a RELEASE runs to its end first.
    if stack and (mode == IDLE or (pushed and sub in (GAZE, DWELL))):
        mode, sub, timer = ATTEND, GAZE, 0.0
        events.append(f"gaze {stack[-1]}")

    if sub in (GAZE, DWELL):
        top = stack[-1]
        if sub == GAZE and errors[top] < params.threshold:
            sub, timer = DWELL, 0.0
            events.append(f"dwell {top}")
        elif sub == DWELL and not errors[top] < HYSTERESIS * params.threshold:
            sub, timer = GAZE, 0.0
            events.append(f"gaze {top}")
        elif sub == DWELL and timer >= params.dwell_time - _EPS:
            stack.pop()
            seen[top] = True
            sub, timer = RELEASE, 0.0
            events.append(f"release {top}")
    if sub == RELEASE and timer >= params.release_time - _EPS:
        if stack:
            sub, timer = GAZE, 0.0
            events.append(f"gaze {stack[-1]}")
        else:
            mode, sub, timer = IDLE, "", 0.0
            events.append("idle")

    new = PassiveState(mode, sub, stack, timer, seen, away, visible)
    active = stack[-1] if mode == ATTEND and stack else None
    return Decision(new, active, tuple(events))
