"""damping: kp 0 and kd > 0 on every motor. The only way to a stiff state: to ramp, on an upright, still
robot (`health.arm_refusal` gives `Inputs.refusal`), after damping_s with --arm or on the remote's start.
With --arm a robot still moving (one just released by its motion control swings on the gantry) gets
settle_s more of damping; any other refusal latches damping. A refused start is printed once."""

from __future__ import annotations

from cmr_deploy.real.runtime import safety
from cmr_deploy.real.runtime.fsm.base import Change, Inputs, Machine, Mode, Timing


def rule(m: Machine, x: Inputs, t: Timing) -> Change:
    if t.arm:
        waited = m.elapsed(x.now) - t.damping_s
        if waited < 0:
            return Change()
        if x.refusal is None:
            return Change(Mode.RAMP, "--arm: damping done")
        if x.refusal.startswith("moving") and waited < t.settle_s:
            same = x.refusal.split(" at ")[0] == (m.refused or "").split(" at ")[0]
            return Change() if same else Change(notice=f"arming waits for the robot to settle: {x.refusal}",
                                                refused=x.refusal)
        return Change(latch=f"refusing to arm: {x.refusal}")
    if "start" not in x.pressed:
        return Change()
    if x.refusal is None:
        return Change(Mode.RAMP, "start pressed")
    return Change() if x.refusal == m.refused else Change(notice=f"start ignored: {x.refusal}", refused=x.refusal)


def frame() -> dict:
    return safety.damping()
