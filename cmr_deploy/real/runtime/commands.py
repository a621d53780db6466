"""Velocity commands on the robot: from the remote's sticks or a command script, then a deadzone,
first-order smoothing and a rate limit, clamped to the contract's ranges. (vx, vy) m/s in the heading
frame, yaw rate rad/s; sticks as unitree_rl_gym reads them: vx = ly, vy = -lx, yaw = -rx, times the
range's larger bound."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_deploy.policy.commands import CommandRanges
from cmr_deploy.real.runtime.script import load_timed

DEADZONE = 0.05  # of full stick
TAU = 0.2  # s: smoothing time constant
RATE = (1.0, 1.0, 2.0)  # m/s^2, m/s^2, rad/s^2: the largest change of each command per second


def load_script(path: str | Path) -> list[dict]:
    """[{"t": s from the policy's start, "vx": m/s, "vy": m/s, "yaw": rad/s}, ...]; each holds until the next."""
    return load_timed(path, "--commands", {"vx", "vy", "yaw"})


class CommandInput:
    """The command the policy sees, updated once per policy step of `dt` s."""

    def __init__(self, ranges: CommandRanges, dt: float, script: list[dict] | None = None):
        self.lo, self.hi = ranges.as_array().T
        self.full = np.maximum(np.abs(self.lo), np.abs(self.hi))
        self.dt, self.script = dt, script
        self.cmd = np.zeros(3)
        self.alpha = dt / (TAU + dt)
        self.step_max = np.asarray(RATE) * dt

    def raw(self, t: float, remote: dict | None) -> np.ndarray:
        """The wanted command at t s after the policy started: the script's, else the sticks'."""
        if self.script is not None:
            cur = next((e for e in reversed(self.script) if e["t"] <= t), None) or {}
            return np.array([cur.get("vx", 0.0), cur.get("vy", 0.0), cur.get("yaw", 0.0)], float)
        if remote is None:
            return np.zeros(3)
        sticks = np.array([remote["ly"], -remote["lx"], -remote["rx"]], float)
        sticks = np.where(np.abs(sticks) < DEADZONE, 0.0, sticks)
        return np.clip(sticks, -1.0, 1.0) * self.full

    def update(self, t: float, remote: dict | None) -> np.ndarray:
        want = np.clip(self.raw(t, remote), self.lo, self.hi)
        smooth = self.cmd + self.alpha * (want - self.cmd)  # first order: tau dc/dt = want - c
        if self.script is not None:
            smooth = want  # a script is what the user asked for, step by step
        self.cmd = np.clip(self.cmd + np.clip(smooth - self.cmd, -self.step_max, self.step_max), self.lo, self.hi)
        return self.cmd
