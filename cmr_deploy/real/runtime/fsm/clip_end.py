"""clip_end: a motion clip has played its last frame (or --duration's). For end_s the policy tracks that
frame (--clip-end hold, as holosoma_inference keeps its policy on the clip's final pose) or the targets
ramp from the policy's last ones to the contract's default pose at its gains (--clip-end stand); then
damping, latched, the run completed."""

from __future__ import annotations

from cmr_deploy.real.runtime.fsm.base import Change, Inputs, Machine, Timing


def rule(m: Machine, x: Inputs, t: Timing) -> Change:
    if m.elapsed(x.now) < t.end_s:
        return Change()
    return Change(latch=f"the clip played, its end held {t.end_s:g} s", completed=True)
