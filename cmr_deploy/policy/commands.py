"""Velocity commands: (vx, vy, yaw rate), in the pelvis heading frame.

Modes: `random` draws each command uniformly from its range and redraws it on a fixed period (a share
of the draws may be the zero command); `forward` walks straight at a fixed speed along the episode's
traverse direction, the yaw rate coming from a proportional heading hold. The first and last seconds of
a robot run: `stand` is the zero command throughout (standing from the spawn pose, as the gantry lets
go); `stop` the fastest forward command of the range for the first half, then zero; `turn` yaw only, the
range's highest rate for the first half, its lowest (the other sign) for the second; `steps` alternates
the zero command and a uniform draw every resample period. `driven`: a person's, at the viewer or
replayed from what they did (`evaluate.drive` gives each step's command; the schedule is zero).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError

COMMAND_MODES = ("random", "forward", "stand", "stop", "turn", "steps", "driven")
MAX_SPEED = 5.0  # m/s: no G1 command range goes beyond this
MAX_YAW_RATE = 5.0  # rad/s
HEADING_GAIN = 1.0  # 1/s: yaw-rate command per rad of heading error in forward mode


@dataclass
class CommandRanges:
    """Uniform ranges: vx, vy in m/s (heading frame), yaw rate in rad/s (also the heading hold's clip)."""

    vx: tuple[float, float] = (-0.5, 1.0)
    vy: tuple[float, float] = (-0.3, 0.3)
    yaw: tuple[float, float] = (-0.5, 0.5)

    def check(self) -> None:
        """Each range finite and ordered, within +-MAX_SPEED (m/s) or +-MAX_YAW_RATE (rad/s)."""
        self.vx = checks.ordered_range("--vx", self.vx, MAX_SPEED)
        self.vy = checks.ordered_range("--vy", self.vy, MAX_SPEED)
        self.yaw = checks.ordered_range("--yaw", self.yaw, MAX_YAW_RATE)

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.yaw], dtype=float)


def sample_schedule(
    rng: np.random.Generator, n_steps: int, steps_per_resample: int, ranges: CommandRanges, stand_share: float = 0.0
) -> np.ndarray:
    """A (n_steps, 3) command per policy step: a fresh uniform draw every `steps_per_resample` steps, each
    draw the zero command with probability `stand_share` (legged_gym's and Isaac Lab's standing
    environments; 0 draws nothing more from `rng`, so schedules without it are unchanged)."""
    n_draws = -(-n_steps // max(steps_per_resample, 1))
    lo, hi = ranges.as_array().T
    draws = rng.uniform(lo, hi, size=(n_draws, 3))
    if stand_share > 0.0:
        draws[rng.random(n_draws) < stand_share] = 0.0
    return np.repeat(draws, steps_per_resample, axis=0)[:n_steps]


def mode_schedule(
    mode: str, rng: np.random.Generator, n_steps: int, steps_per_resample: int, ranges: CommandRanges,
    stand_share: float = 0.0,
) -> np.ndarray:
    """A (n_steps, 3) command per policy step for every mode but `forward` (whose yaw rate follows the
    heading; the module's docstring says what each mode commands)."""
    if mode == "random":
        return sample_schedule(rng, n_steps, steps_per_resample, ranges, stand_share)
    out = np.zeros((n_steps, 3))
    half = n_steps // 2
    if mode == "stop":
        out[:half, 0] = ranges.vx[1]
    elif mode == "turn":
        out[:half, 2], out[half:, 2] = ranges.yaw[1], ranges.yaw[0]
    elif mode == "steps":
        out = sample_schedule(rng, n_steps, steps_per_resample, ranges)
        out[(np.arange(n_steps) // max(steps_per_resample, 1)) % 2 == 0] = 0.0  # even periods: zero
    elif mode not in ("stand", "driven"):
        raise CmrError(f"--commands must be one of {', '.join(COMMAND_MODES)}, found '{mode}'")
    return out


def wrap_angle(a):
    """Angles (rad; a float or an array) wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def heading_hold(heading, target, yaw_range: tuple[float, float], gain: float = HEADING_GAIN):
    """Yaw-rate commands (rad/s; floats or (n,) arrays): yaw_rate = clip(gain * wrap(target - heading), yaw_range)."""
    return np.clip(gain * wrap_angle(target - heading), yaw_range[0], yaw_range[1])


def ranges_for(given: dict[str, tuple[float, float] | None], contracts: list) -> CommandRanges:
    """The command ranges of a run: per axis (vx, vy, yaw) the option when given, else the ranges in the
    policies' contracts (`commands`, which must agree), else CommandRanges' default."""
    out = {}
    for axis in ("vx", "vy", "yaw"):
        if given.get(axis) is not None:
            out[axis] = tuple(given[axis])
            continue
        found = {tuple(c.commands[axis]) for c in contracts if c.commands and axis in c.commands}
        if len(found) > 1:
            raise CmrError(f"the policies' contracts give different {axis} ranges ({sorted(found)}): give --{axis}")
        if found:
            out[axis] = found.pop()
    return CommandRanges(**out)
