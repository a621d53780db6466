"""cmr-deploy's deadline loop: one thread at 500 Hz (the writer's rate) that keeps time and never catches
up (`clock.Ticker`: missed ticks are skipped, counted and logged with their length).

Each tick takes the newest LowState and what it says (`watch.Watch`), feeds the state machine (`fsm.step`,
a pure function of the inputs and the clock) and sends one LowCmd through `safety.limit` (its slew per
elapsed second). The policy steps at its control period by the clock, on a LowState that arrived since the
last command (it waits for the next one, at most FRESH_WAIT, so that it acts on a state well under a
millisecond old). A stall longer than watchdog_ms (the process stopped, starved or paging) is a fault:
damping, latched, as for a silent robot, since the runtime cannot vouch for a robot it did not watch. What
comes before and after the loop (the bus, the robot's acceptance, the log): `session.Session`.
"""

from __future__ import annotations

import time

import numpy as np

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime import fsm, safety
from cmr_deploy.real.runtime.clock import Ticker
from cmr_deploy.real.runtime.config import DeployConfig
from cmr_deploy.real.runtime.fsm import Inputs, Machine, Mode, ramp

TICK = 0.002  # s: the writer's period (500 Hz)
FRESH_WAIT = 0.0025  # s: on a policy tick, how long to wait for a LowState newer than the last command
POLL = 0.0001  # s: how often to look for it


class Loop:
    """The loop of a started session (`s`: its options, driver, limits, timing, log, keys and counters),
    with the robot's watch, our LowCmd writer and the command record (its mode_machine the robot's)."""

    def __init__(self, s, watch, writer, cmd: np.ndarray):
        self.cfg, self.echo, self.s, self.watch, self.writer, self.cmd = s.cfg, s.echo, s, watch, writer, cmd
        self.driver, self.limits, self.timing, self.log, self.stats = s.driver, s.limits, s.timing, s.log, s.stats
        clip = s.contract is not None and s.driver.clip is not None
        # the remote's sticks drive the policy (a walker without a command script)
        self.sticks_drive = s.contract is not None and s.driver.commands.script is None and not clip
        # the states the policy steps in: a clip's end held by the policy too
        self.policy_modes = {Mode.POLICY} | ({Mode.CLIP_END} if clip and s.cfg.clip_end == "hold" else set())
        self._zeros = np.zeros(len(G1_MOTORS))  # no velocity target, no feed-forward torque
        self.m = Machine()
        self.last_q, self.t_sent, self.ticker = None, None, None
        self.periods: list[float] = []
        self.latency: list[float] = []
        self.compute: list[float] = []  # s from the policy tick's start (state in hand) to its LowCmd written

    # ------------------------------------------------------------------ the machine's moves
    def start(self, now: float) -> None:
        """The first step (waiting -> damping); the watchdog's stall counts from `now`."""
        self.t_sent = now
        self.apply(fsm.step(self.m, Inputs(now), self.timing), now)

    def apply(self, s: fsm.Step, now: float) -> bool:
        """Act on the machine's step: print, log, enter the new state; True when the run ends now."""
        prev, self.m = self.m, s.machine
        if s.notice:
            self.echo(s.notice)
        if s.machine.mode != prev.mode:
            self.echo(f"state {prev.mode.value} -> {s.machine.mode.value} ({s.why})")
            if self.log is not None:
                self.log.event(kind="state", previous=prev.mode.value, state=s.machine.mode.value, why=s.why)
            self._enter(s.machine.mode, now)
        elif s.machine.latched and not prev.latched and self.log is not None:  # latched where it already damped
            self.log.event(kind="latched", state=s.machine.mode.value, why=s.machine.latched)
        if s.exit:
            self.echo(f"exit after {self.cfg.exit_damping_s:g} s of damping ({s.exit})")
        return s.exit is not None

    def fault(self, why: str, now: float) -> None:
        """A reason to damp found inside a tick: the machine latches at once, this tick's frame damps."""
        self.apply(fsm.step(self.m, Inputs(now, fault=why), self.timing), now)

    def _enter(self, mode: Mode, now: float) -> None:
        if mode == Mode.RAMP:  # from the pose measured now, per motor (not the last frame's q: damping's is 0)
            q = np.asarray(self.watch.rec["motor_state"]["q"][: len(G1_MOTORS)], float)
            self.ramp_from = np.clip(q, self.limits.q_lo, self.limits.q_hi)
            self.last_q = self.ramp_from.copy()  # the slew limit counts from there, not from damping's q
        elif mode in (Mode.POLICY, Mode.EXCITE):
            self.driver.enter(now)
            self.next_policy, self.last_policy = now, None
        elif mode == Mode.CLIP_END:  # --clip-end stand ramps from the policy's last targets
            self.end_from = self.driver.target_q.copy()

    def _inputs(self, now: float, fresh: bool, stall: str | None, stop: dict) -> Inputs:
        m, w = self.m, self.watch
        fault = stall or w.stale(now)
        if fault is None and fresh and m.latched is None:
            fault = w.alarm(m.mode, m.mode == Mode.POLICY and self.sticks_drive)
        pressed = frozenset() if self.cfg.arm else frozenset(w.pressed() | self.s.keys.pressed())
        refusal = w.refusal() if m.mode == Mode.DAMPING and m.latched is None else None
        done = self.driver.done(now) if m.mode == self.timing.active else None
        return Inputs(now, True, fault, stop["why"], pressed, refusal, done)

    # ------------------------------------------------------------------ frames
    def _frame(self, now: float) -> dict[str, np.ndarray]:
        m, s = self.m, self.s
        if m.latched or m.mode in (Mode.DAMPING, Mode.WAITING):
            return safety.damping()
        if m.mode == Mode.EXCITE:
            return self.driver.frame(now, self.log, self._zeros)
        if m.mode == Mode.RAMP:
            q = ramp.target(self.ramp_from, s.pose_q, m.elapsed(now), self.cfg.ramp_s)
        elif m.mode == Mode.CLIP_END and m.mode not in self.policy_modes:  # --clip-end stand
            q = ramp.target(self.end_from, s.default_q, m.elapsed(now), self.cfg.clip_end_s)
        else:
            q = self.driver.target_q if m.mode in self.policy_modes else s.pose_q
        return {"q": q, "dq": self._zeros, "kp": s.kp, "kd": s.kd, "tau": self._zeros}

    def _send(self, frame: dict[str, np.ndarray], now: float) -> None:
        """The frame through the safety layer, signed and written; a stall since `now` damps it instead."""
        t = time.monotonic()
        if (t - now) * 1000.0 > self.cfg.watchdog_ms:  # stopped between the tick's inputs and its frame
            self.fault(_stalled(t - now, self.cfg), t)
            frame = safety.damping()
        dt = TICK if self.t_sent is None else min(t - self.t_sent, self.cfg.watchdog_ms / 1000.0)
        damping = self.m.mode == Mode.DAMPING
        safe, damped = safety.limit(frame, None if damping else self.last_q, self.limits, dt)
        if damped and self.m.latched is None:
            self.fault("a frame had a non-finite value", t)
        self.stats["damped_frames"] += int(damping or damped)
        data = wire.CMD_LAYOUT.to_cdr(wire.set_motors(self.cmd, safe))
        self.writer.write_bytes(data)
        if self.log is not None:
            self.log.lowcmd(data, time.monotonic_ns())
        self.stats["frames_sent"] += 1
        self.last_q, self.t_sent = safe["q"], t

    def damp_out(self) -> None:
        """Damping frames for exit_damping_s (after an error: the loop is gone, the robot must not be limp)."""
        t_end = time.monotonic() + self.cfg.exit_damping_s
        while time.monotonic() < t_end:
            self._send(safety.damping(), time.monotonic())
            time.sleep(TICK)

    # ------------------------------------------------------------------ the loop
    def run(self, states, stop: dict) -> None:
        """The deadline loop: inputs, the machine, the policy when due, one frame; missed ticks skipped."""
        cfg = self.cfg
        ticker = self.ticker = Ticker(time.monotonic(), TICK)
        fresh, stalls = False, 0
        while True:
            now = time.monotonic()
            stall = _stalled(now - self.t_sent, cfg) if (now - self.t_sent) * 1000.0 > cfg.watchdog_ms else None
            fresh |= self.watch.intake(states)
            due = self.m.mode in self.policy_modes and self.m.latched is None and now >= self.next_policy - TICK / 2
            if due and not fresh:  # act on a state as it arrives, not on one up to a tick old
                t_wait = now + FRESH_WAIT
                while not fresh and time.monotonic() < t_wait:
                    time.sleep(POLL)
                    fresh = self.watch.intake(states)
                now = time.monotonic()
            if self.apply(fsm.step(self.m, self._inputs(now, fresh, stall, stop), self.timing), now):
                return
            stepped = due and self.m.mode in self.policy_modes and self.m.latched is None
            if stepped:
                self._policy_tick(now)
            self._send(self._frame(now), now)
            fresh = False
            if stepped:
                self.latency.append(self.t_sent - self.watch.t_rec)
                self.compute.append(self.t_sent - now)
            wait = ticker.next(self.t_sent) - time.monotonic()
            if len(ticker.stalls) > stalls and self.log is not None:
                stalls = len(ticker.stalls)
                self.log.event(kind="missed", late_ms=round(ticker.stalls[-1] * 1000.0, 3), missed=ticker.missed)
            if wait > 0:
                time.sleep(wait)

    def _policy_tick(self, now: float) -> None:
        """One policy step, its period measured; the next one a control period later by the clock (steps
        missed in a stall are skipped and counted, never run in a burst)."""
        dt = self.s.contract.control_dt
        if self.last_policy is not None:
            self.periods.append(now - self.last_policy)
            self.stats["overruns"] += int(now - self.last_policy > dt * 1.5)
        self.last_policy = now
        self.next_policy += dt
        if self.next_policy < now:
            skipped = int((now - self.next_policy) // dt) + 1
            self.next_policy += skipped * dt
            self.stats["policy_missed"] += skipped
        why = self.driver.step(self.watch.rec, now, self.log)
        if why:
            self.fault(why, now)


def _stalled(late_s: float, cfg: DeployConfig) -> str:
    return (f"loop stalled: no frame for {late_s * 1000:.0f} ms (> --watchdog-ms {cfg.watchdog_ms:g}): the robot "
            "was not watched")
