"""hold: the default pose at the contract's gains; to the active state (policy or excite) after hold_s with
--arm, or on the remote's A."""

from __future__ import annotations

from cmr_deploy.real.runtime.fsm.base import Change, Inputs, Machine, Timing


def rule(m: Machine, x: Inputs, t: Timing) -> Change:
    if t.arm:
        return Change(t.active, "--arm: hold done") if m.elapsed(x.now) >= t.hold_s else Change()
    return Change(t.active, "A pressed") if "A" in x.pressed else Change()
