"""ramp: from the pose measured on entry to the default pose (a motion clip: its first frame), linearly in
time over ramp_s; then hold."""

from __future__ import annotations

import numpy as np

from cmr_deploy.real.runtime.fsm.base import Change, Inputs, Machine, Mode, Timing


def rule(m: Machine, x: Inputs, t: Timing) -> Change:
    if m.elapsed(x.now) < t.ramp_s:
        return Change()
    return Change(Mode.HOLD, f"--arm: at {t.pose}" if t.arm else f"at {t.pose}")


def target(start: np.ndarray, goal: np.ndarray, elapsed: float, ramp_s: float) -> np.ndarray:
    """rad per motor at `elapsed` s into the ramp: start + x (goal - start), x = elapsed / ramp_s in [0, 1]."""
    x = min(1.0, max(0.0, elapsed / max(ramp_s, 1e-9)))
    return start + x * (goal - start)
