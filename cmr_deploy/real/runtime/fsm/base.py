"""The state machine's vocabulary: its states (`Mode`), the run's fixed times (`Timing`), what one tick
brings (`Inputs`), the machine itself (`Machine`, immutable) and a state's answer (`Change`)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum


class Mode(str, Enum):  # noqa: UP042 - StrEnum is 3.11's; the runtime runs on 3.10
    """cmr-deploy's states, in the order a run passes them; the value is the name printed and logged."""

    WAITING = "waiting"  # for the first LowState: no frame is sent
    DAMPING = "damping"  # kp 0, kd > 0 on every motor: the robot sinks slowly, nothing is stiff
    RAMP = "ramp"  # from the measured pose to the default pose over ramp_s
    HOLD = "hold"  # the default pose held at the contract's gains
    POLICY = "policy"  # the policy's targets
    EXCITE = "excite"  # the excitation run's targets (cmr-identify), instead of a policy
    CLIP_END = "clip_end"  # a motion clip played: its last frame held by the policy, or a ramp to the stand


# the states whose frames hold a pose (kp > 0)
STIFF = frozenset({Mode.RAMP, Mode.HOLD, Mode.POLICY, Mode.EXCITE, Mode.CLIP_END})
SETTLE_S = 3.0  # s more of damping --arm gives a robot still moving before it refuses to arm


@dataclass(frozen=True)
class Timing:
    """The run's fixed times (s) and how it is driven: unattended (`arm`) or by the remote's buttons."""

    arm: bool
    damping_s: float = 1.0
    ramp_s: float = 2.0
    hold_s: float = 1.0
    exit_damping_s: float = 1.0
    settle_s: float = SETTLE_S
    active: Mode = Mode.POLICY  # the state hold leads to
    end: Mode | None = None  # the state the active state's end leads to (None: damping, latched as completed)
    end_s: float = 0.0  # s in `end`, then damping latched as completed
    pose: str = "the default pose"  # where ramp and hold bring the robot (a motion clip: its first frame)


@dataclass(frozen=True)
class Inputs:
    """What one tick brings: the clock (s), and the reasons the loop found (None: none)."""

    now: float
    have_state: bool = True  # a signed LowState has come
    fault: str | None = None  # a reason to damp now: stale state, a stall, health, a fall, a non-finite frame
    stop: str | None = None  # a signal: damp, then exit after exit_damping_s
    pressed: frozenset[str] = frozenset()  # the remote's buttons and the terminal's keys (start, A, B, select)
    refusal: str | None = None  # why the robot cannot be armed now (None: upright and still)
    done: str | None = None  # the active state ran its course (--duration, the excitation's end)


@dataclass(frozen=True)
class Machine:
    """The machine at one instant; `step` returns the next one and never changes it."""

    mode: Mode = Mode.WAITING
    since: float = 0.0  # s on the clock when `mode` was entered
    latched: str | None = None  # why damping is latched (it never unlatches)
    exit_at: float | None = None  # s on the clock: the run ends then (after its exit damping)
    exit_why: str | None = None
    completed: bool = False  # the active state ran its course
    refused: str | None = None  # the last arming refusal printed (each is printed once)

    def elapsed(self, now: float) -> float:
        """s in the current mode."""
        return now - self.since

    def enter(self, mode: Mode, now: float) -> Machine:
        return replace(self, mode=mode, since=now) if mode != self.mode else self


@dataclass(frozen=True)
class Change:
    """A state's answer to a tick: the mode to go to (None: stay) and why, a line to print, a reason to latch."""

    to: Mode | None = None
    why: str | None = None
    notice: str | None = None
    latch: str | None = None
    refused: str | None = None  # the refusal now printed (`Machine.refused`)
    completed: bool = False  # the latch ends a run that ran its course
