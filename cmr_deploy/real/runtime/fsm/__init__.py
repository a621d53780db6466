"""cmr-deploy's state machine: the states (`Mode`), one file each for the rules and frames of waiting,
damping, ramp, hold and clip_end (policy and excite: `policy.py`, `excite.py`; a clip's playing: `clip.py`),
and the pure transition `step`."""

from cmr_deploy.real.runtime.fsm.base import STIFF, Inputs, Machine, Mode, Timing
from cmr_deploy.real.runtime.fsm.machine import Step, step

__all__ = ["STIFF", "Inputs", "Machine", "Mode", "Step", "Timing", "step"]
