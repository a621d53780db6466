"""Randomized velocity commands: (vx, vy, yaw rate) drawn uniformly, resampled on a fixed period."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class CommandRanges:
    """Uniform ranges: vx, vy in m/s (heading frame), yaw rate in rad/s."""

    vx: tuple[float, float] = (-0.5, 1.0)
    vy: tuple[float, float] = (-0.3, 0.3)
    yaw: tuple[float, float] = (-0.5, 0.5)

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.yaw], dtype=float)


def sample_schedule(
    rng: np.random.Generator, n_steps: int, steps_per_resample: int, ranges: CommandRanges
) -> np.ndarray:
    """A (n_steps, 3) command per policy step: a fresh uniform draw every `steps_per_resample` steps."""
    n_draws = -(-n_steps // max(steps_per_resample, 1))
    lo, hi = ranges.as_array().T
    draws = rng.uniform(lo, hi, size=(n_draws, 3))
    return np.repeat(draws, steps_per_resample, axis=0)[:n_steps]
