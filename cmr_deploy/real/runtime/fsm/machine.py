"""The runtime's state machine as a pure function: `step(machine, inputs, timing)` -> `Step`, the next
machine and what to say. The loop (`runtime.loop`) feeds it each tick and acts on what it returns; every
rule is here or in its state's own file (as unitree_rl_lab's deploy keeps one FSM state per file):

- a way out first: the exit damping's end, select (the remote's way out, read in every state, latched
  damping included) and a signal, which damp and end the run after exit_damping_s;
- latched damping has no way out but the run's end;
- a fault (stale state, a stall, a health alarm, a fall, a non-finite value) latches damping at once,
  from any state; with --arm the run then ends after exit_damping_s;
- the active state's end (--duration, the excitation's end, a clip's last frame) latches damping as
  completed, or leads to the run's end state (a clip's: clip_end); B latches it;
- then the state's own rule (waiting, damping, ramp, hold, clip_end; policy and excite have none of their own).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from cmr_deploy.real.runtime.fsm import clip_end, damping, hold, ramp, waiting
from cmr_deploy.real.runtime.fsm.base import Change, Inputs, Machine, Mode, Timing

RULES = {Mode.WAITING: waiting.rule, Mode.DAMPING: damping.rule, Mode.RAMP: ramp.rule, Mode.HOLD: hold.rule,
         Mode.CLIP_END: clip_end.rule}


@dataclass(frozen=True)
class Step:
    machine: Machine
    why: str | None = None  # why the mode changed (None: it did not)
    notice: str | None = None  # a line to print
    exit: str | None = None  # the run ends now, for this reason


def _latch(m: Machine, why: str, now: float, t: Timing, completed: bool = False) -> Step:
    """Damping, latched; unattended (--arm), the run ends after exit_damping_s."""
    exit_at, exit_why = m.exit_at, m.exit_why
    if t.arm and exit_at is None:
        exit_at, exit_why = now + t.exit_damping_s, why
    m2 = replace(m.enter(Mode.DAMPING, now), latched=why, exit_at=exit_at, exit_why=exit_why,
                 completed=m.completed or completed)
    return Step(m2, why, f"damping latched: {why}")


def step(m: Machine, x: Inputs, t: Timing) -> Step:
    """The machine after one tick of inputs `x` at x.now (s)."""
    if m.exit_at is not None and x.now >= m.exit_at:
        return Step(m, exit=m.exit_why or "exit")
    stop = x.stop or ("select pressed" if "select" in x.pressed and not t.arm else None)
    if stop and m.exit_at is None:
        s = _latch(m, stop, x.now, t) if m.latched is None else Step(m)
        return replace(s, machine=replace(s.machine, exit_at=x.now + t.exit_damping_s, exit_why=stop))
    if m.latched is not None:
        return Step(m)
    if m.mode == Mode.WAITING and not x.have_state:
        return Step(m)
    if x.fault:
        return _latch(m, x.fault, x.now, t)
    if x.done and m.mode == t.active:
        if t.end is None:
            return _latch(m, x.done, x.now, t, completed=True)
        return Step(m.enter(t.end, x.now), x.done)
    if "B" in x.pressed and not t.arm:
        return _latch(m, "B pressed", x.now, t)
    rule = RULES.get(m.mode)
    c = rule(m, x, t) if rule else Change()
    if c.latch:
        return _latch(m, c.latch, x.now, t, completed=c.completed)
    m2 = replace(m, refused=c.refused) if c.refused is not None else m
    if c.to is not None and c.to != m.mode:
        return Step(m2.enter(c.to, x.now), c.why, c.notice)
    return Step(m2, notice=c.notice)
