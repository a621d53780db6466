"""waiting: no frame leaves until a signed LowState has come; then damping."""

from __future__ import annotations

from cmr_deploy.real.runtime.fsm.base import Change, Inputs, Machine, Mode, Timing


def rule(m: Machine, x: Inputs, t: Timing) -> Change:
    return Change(Mode.DAMPING, "first LowState received") if x.have_state else Change()
