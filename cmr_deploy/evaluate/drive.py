"""A person's commands for one episode (the viewer's keys, `evaluate.viewer`), and their replay: each gives
`run_episodes` the step's velocity command (`command(env)`: vx, vy m/s in the heading frame, yaw rate
rad/s, clamped to the run's command ranges) and may end the episode early (`ended()`).

What the person did is kept as events, each at the policy step it took effect (`step`, `t` s): the
command as it changed, and the pushes (a key: the base's planar velocity + PUSH_MPS to the robot's left,
world frame, at that step). `Replay` gives the same commands and pushes at the same steps, so a driven
episode reruns bit for bit without a window (`cmr-sim2sim --replay`). The mouse's perturbations (MuJoCo's
viewer: Ctrl + right drag) act on the window's episode only and are not replayed.

Keys (GLFW codes, as MuJoCo's viewer passes them): Up / Down vx +- VX_STEP, Left / Right yaw rate +-
YAW_STEP (Left turns left), comma / period vy +- VY_STEP (comma to the left), Space the zero command, K a
push, P pause and resume, N one policy step while paused, Backspace ends the episode (the next begins)."""

from __future__ import annotations

import math
import queue
import threading

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.policy.commands import CommandRanges

VX_STEP, VY_STEP, YAW_STEP = 0.1, 0.1, 0.2  # m/s, m/s, rad/s per key press
PUSH_MPS = 0.5  # m/s added to the base's planar velocity by the push key, to the robot's left
UP, DOWN, LEFT, RIGHT, SPACE, BACKSPACE = 265, 264, 263, 262, 32, 259
COMMA, PERIOD, KEY_K, KEY_N, KEY_P = 44, 46, 75, 78, 80
STEPS = {UP: (0, VX_STEP), DOWN: (0, -VX_STEP), COMMA: (1, VY_STEP), PERIOD: (1, -VY_STEP),
         LEFT: (2, YAW_STEP), RIGHT: (2, -YAW_STEP)}
HELP = ("Up/Down vx, Left/Right turn, ,/. sideways, Space stop, K push, P pause, N step, Backspace next "
        "episode; mouse: Ctrl + right drag pushes")


def push(env, velocity: np.ndarray) -> None:
    """The base's planar velocity (world frame, m/s) + `velocity`, at once (the single instance's)."""
    d = env.data
    d.qvel[env.vadr : env.vadr + 2] += velocity
    env._gather(0)  # the observation reads the pushed state


def left_of(env, speed: float) -> np.ndarray:
    """A planar world-frame velocity of `speed` m/s towards the robot's left (its heading + 90 deg)."""
    a = float(env.heading()[0]) + math.pi / 2
    return speed * np.array([math.cos(a), math.sin(a)])


class Driver:
    """The keys' commands: keys arrive on the viewer's thread (`key`), take effect at the next step; a
    gamepad's sticks (`evaluate.gamepad`), when one moves, set the command as the G1 remote's do on the
    robot: vx = ly, vy = -lx, yaw = -rx, times the range's larger bound."""

    def __init__(self, ranges: CommandRanges, dt: float, pad=None):
        self.lo, self.hi = ranges.as_array().T
        self.full, self.pad = np.maximum(np.abs(self.lo), np.abs(self.hi)), pad
        self.dt = dt
        self.cmd = np.zeros(3)
        self.keys: queue.SimpleQueue[int] = queue.SimpleQueue()
        self.paused, self.step_once = False, threading.Event()
        self.reset = False
        self.k = 0  # the policy step the next command is for
        self.events: list[dict] = []

    def key(self, code: int) -> None:
        """MuJoCo's key callback (the viewer's thread): pause and one step act at once, the rest at the step."""
        if code == KEY_P:
            self.paused = not self.paused
        elif code == KEY_N:
            self.step_once.set()
        else:
            self.keys.put(code)

    def begin(self) -> None:
        """A new episode: the zero command, step 0, no events."""
        self.cmd[:] = 0.0
        self.k, self.reset, self.events = 0, False, []

    def command(self, env) -> np.ndarray:
        while not self.keys.empty():
            self._apply(env, self.keys.get())
        if self.pad is not None and self.pad.poll():
            s = self.pad.sticks()
            self._set(np.array([s["ly"], -s["lx"], -s["rx"]]) * self.full)
        self.k += 1
        return self.cmd

    def _set(self, new: np.ndarray) -> None:
        """A new command, clamped to the ranges (what a person asks is bounded by them), logged when it changed."""
        new = np.clip(new, self.lo, self.hi)
        if not np.array_equal(new, self.cmd):
            self.cmd = new
            self.events.append({"step": self.k, "t": self.k * self.dt, "command": new.tolist()})

    def _apply(self, env, code: int) -> None:
        if code == BACKSPACE:
            self.reset = True
            return
        if code == KEY_K:
            v = left_of(env, PUSH_MPS)
            push(env, v)
            self.events.append({"step": self.k, "t": self.k * self.dt, "push": v.tolist()})
            return
        if code == SPACE:
            new = np.zeros(3)
        elif code in STEPS:
            axis, step = STEPS[code]
            new = self.cmd.copy()
            new[axis] = round(new[axis] + step, 6)
        else:
            return
        self._set(new)

    def ended(self) -> bool:
        return self.reset


class Replay:
    """A driven episode's events, given again at the same steps (no window, no keys)."""

    def __init__(self, events: list[dict], end_step: int | None):
        self.events, self.end_step = events, end_step
        self.cmd, self.k, self.i = np.zeros(3), 0, 0

    def command(self, env) -> np.ndarray:
        while self.i < len(self.events) and self.events[self.i]["step"] == self.k:
            e = self.events[self.i]
            if "push" in e:
                push(env, np.asarray(e["push"], float))
            else:
                self.cmd = np.asarray(e["command"], float)
            self.i += 1
        self.k += 1
        return self.cmd

    def ended(self) -> bool:
        return self.end_step is not None and self.k >= self.end_step


def read_driven(data: object, where: str) -> list[dict]:
    """The driven episodes of a results file (`driven`: [{"index", "steps", "ended_by", "events"}]),
    checked: untrusted input, one line per problem."""
    runs = data.get("driven") if isinstance(data, dict) else None
    if not isinstance(runs, list) or not runs:
        raise CmrError(f"{where}: no driven episodes (a results file of cmr-sim2sim --viewer has a 'driven' list)")
    for r in runs:
        ok = isinstance(r, dict) and isinstance(r.get("events"), list) and isinstance(r.get("steps"), int)
        for e in r.get("events", []) if ok else []:
            ok = ok and isinstance(e, dict) and isinstance(e.get("step"), int) and e["step"] >= 0
            vals = e.get("command", e.get("push")) if ok else None
            n = 3 if ok and "command" in e else 2
            ok = ok and isinstance(vals, list) and len(vals) == n
            ok = ok and all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals)
        if not ok:
            raise CmrError(f"{where}: a driven episode is not {{index, steps, ended_by, events: [{{step, command "
                           "[vx, vy, yaw] | push [vx, vy]}}]}}")
        if [e["step"] for e in r["events"]] != sorted(e["step"] for e in r["events"]):
            raise CmrError(f"{where}: driven episode {r.get('index')}: events out of step order")
    return runs


def ended_by(live, result) -> str:
    """How a driven episode ended: reset (Backspace, or the window closed), fall, or duration."""
    if live.ended():
        return "reset"
    return "fall" if result.fell or result.failure else "duration"


def replay(policy, cfg, env_cfg, runs: list[dict], recorder=None) -> dict:
    """The driven episodes `runs` again, headless: the same commands and key pushes at the same steps."""
    from cmr_deploy.evaluate.episodes import make_env, result_of, run_episode

    env = make_env(policy.contract, cfg, env_cfg, 1)
    results = []
    for r in runs:
        live = Replay(r["events"], r["steps"] if r.get("ended_by") == "reset" else None)
        results.append(run_episode(env, policy, cfg, int(r.get("index", len(results))), recorder=recorder, live=live))
    return {**result_of(policy, cfg, env, env_cfg, results), "driven": runs}
