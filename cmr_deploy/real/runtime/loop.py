"""cmr-deploy's loop: one ONNX policy with its contract (or the excitation run) on a G1 over DDS, or on the
emulator behind the same wire.

One thread, a deadline loop at 500 Hz (the writer's rate) that keeps time and never catches up
(`clock.Ticker`: missed ticks are skipped, counted and logged with their length). Each tick takes the
newest LowState and what it says (`watch.Watch`), feeds the state machine (`fsm.step`, a pure function of
the inputs and the clock) and sends one LowCmd through `safety.limit` (its slew per elapsed second). The
policy steps at its control period by the clock, on a LowState that arrived since the last command (it
waits for the next one, at most FRESH_WAIT, so that it acts on a state well under a millisecond old).
A stall longer than watchdog_ms (the process stopped, starved or paging) is a fault: damping, latched,
as for a silent robot, since the runtime cannot vouch for a robot it did not watch.

At start it asks for real-time scheduling (`realtime.request`); the log is written by a process of its own
(`log.writer.RunLog`); Python's collector is frozen after start-up (gc.freeze) so that its full
collections do not walk the start-up's objects inside the loop. Before any frame: the robot's own motion
control must be released (`motion_control`), and no other writer may be on rt/lowcmd. Every way out (an
error, a signal, select) ends in damping frames for exit_damping_s.
"""

from __future__ import annotations

import dataclasses
import gc
import signal
import time

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP, stand_pose
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime import fsm, safety, startup
from cmr_deploy.real.runtime.clock import Ticker
from cmr_deploy.real.runtime.config import DeployConfig
from cmr_deploy.real.runtime.fsm import Inputs, Machine, Mode, ramp
from cmr_deploy.real.runtime.keys import Keys
from cmr_deploy.real.runtime.report import percentiles, print_summary
from cmr_deploy.real.runtime.state import TOPIC

TICK = 0.002  # s: the writer's period (500 Hz)
LOG_DEPTH = 256  # LowStates the log's reader holds between two drains (0.5 s: a stall shorter than it loses none)
FRESH_WAIT = 0.0025  # s: on a policy tick, how long to wait for a LowState newer than the last command
POLL = 0.0001  # s: how often to look for it


class Runtime:
    def __init__(self, cfg: DeployConfig, echo=print):
        from cmr_deploy.core.robot_limits import joint_limits

        self.cfg, self.echo = cfg, echo
        n = len(G1_MOTORS)
        self.default_q, self.kp, self.kd = np.zeros(n), np.array(HOLD_KP), np.array(HOLD_KD)  # core.g1's hold gains
        self._zeros = np.zeros(n)  # no velocity target, no feed-forward torque (safety.limit does not change it)
        joints = joint_limits(cfg.robot)  # joint ranges and effort limits, by name (the G1's: no MuJoCo)
        self.limits = None
        if cfg.excite is None:
            from cmr_deploy.real.runtime.fsm.policy import PolicyDriver

            self.driver = PolicyDriver(cfg, TICK, self.default_q, self.kp, self.kd)
            self.contract = self.driver.contract
        else:
            self.default_q[:] = stand_pose()
            self.contract = None
        self.limits = safety.Limits.from_joints(joints, cfg.margin, cfg.slew, cfg.kp_max_scale * self.kp,
                                                cfg.kp_max_scale * self.kd)  # fmt: skip
        if cfg.excite is not None:
            from cmr_deploy.real.runtime import excite
            from cmr_deploy.real.runtime.fsm.excite import ExciteDriver

            ex = excite.for_limits(joints, self.limits.q_lo, self.limits.q_hi, tuple(cfg.excite))
            self.driver = ExciteDriver(ex, TICK, echo)
        active = Mode.EXCITE if cfg.excite is not None else Mode.POLICY  # the state hold leads to
        self.timing = fsm.Timing(cfg.arm, cfg.damping_s, cfg.ramp_s, cfg.hold_s, cfg.exit_damping_s, active=active)
        self.m = Machine()
        self.log = self.log_states = self.present = None
        self.stats = {"overruns": 0, "states_received": 0, "crc_bad": 0, "tick_repeats": 0, "tick_gaps": 0,
                      "frames_sent": 0, "damped_frames": 0, "malformed": 0, "policy_missed": 0}  # fmt: skip
        self.periods: list[float] = []
        self.latency: list[float] = []
        self.compute: list[float] = []  # s from the policy tick's start (state in hand) to its LowCmd written
        self.scheduling = self.log_report = self.ticker = None

    # ------------------------------------------------------------------ the machine's moves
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

    def _inputs(self, now: float, fresh: bool, stall: str | None, stop: dict) -> Inputs:
        m, w = self.m, self.watch
        fault = stall or w.stale(now)
        if fault is None and fresh and m.latched is None:
            sticks = m.mode == Mode.POLICY and self.contract is not None and self.driver.commands.script is None
            fault = w.alarm(m.mode, sticks)
        pressed = frozenset() if self.cfg.arm else frozenset(w.pressed() | self.keys.pressed())
        refusal = w.refusal() if m.mode == Mode.DAMPING and m.latched is None else None
        done = self.driver.done(now) if m.mode == self.timing.active else None
        return Inputs(now, True, fault, stop["why"], pressed, refusal, done)

    # ------------------------------------------------------------------ frames
    def _frame(self, now: float) -> dict[str, np.ndarray]:
        m = self.m
        if m.latched or m.mode in (Mode.DAMPING, Mode.WAITING):
            return safety.damping()
        if m.mode == Mode.EXCITE:
            return self.driver.frame(now, self.log, self._zeros)
        if m.mode == Mode.RAMP:
            q = ramp.target(self.ramp_from, self.default_q, m.elapsed(now), self.cfg.ramp_s)
        else:
            q = self.driver.target_q if m.mode == Mode.POLICY else self.default_q
        return {"q": q, "dq": self._zeros, "kp": self.kp, "kd": self.kd, "tau": self._zeros}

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

    # ------------------------------------------------------------------ run
    def run(self) -> dict:
        from cmr_deploy.real.dds.endpoints import Bus
        from cmr_deploy.real.dds.rpc import Client
        from cmr_deploy.real.log.writer import RunLog
        from cmr_deploy.real.runtime import realtime
        from cmr_deploy.real.runtime.motion_control import SERVICE

        cfg = self.cfg
        self.scheduling = realtime.request(cfg.rt_priority, cfg.cpu)  # before the bus: DDS's threads inherit it
        bus = Bus(cfg.interface, cfg.domain)
        switcher = Client(bus, SERVICE)  # made first: discovery finds the service while the state is awaited
        states = bus.reader(wire.STATE_TOPIC)
        # the log's own reader: every LowState (the control reader keeps only the newest)
        self.log_states = bus.reader(wire.STATE_TOPIC, depth=LOG_DEPTH) if cfg.log else None
        others = bus.reader(wire.CMD_TOPIC)  # before our writer exists: who else writes commands
        if self.contract is not None and self.driver.map_kind == TOPIC and self.driver.source.hm:
            self.driver.maps = bus.reader(wire.HEIGHT_MAP_TOPIC)
        self.cmd, self.last_q, self.t_sent = wire.new_cmd(), None, None
        self.log = RunLog(cfg.log) if cfg.log else None  # its process at the normal priority (reset on fork)
        if self.log is not None:
            self.log.event(kind="scheduling", got=self.scheduling)
        stop = {"why": None}

        def on_signal(sig, _frame):
            stop["why"] = f"{signal.Signals(sig).name} received"

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        self.keys = Keys(enabled=not cfg.arm)
        if self.keys.fd is not None:
            self.echo("keys: s = start (ramp to the default pose), a = policy, b = damping, q = damping and exit")
        try:
            self._start(states, switcher, others, bus)
            try:
                gc.collect()
                gc.freeze()  # the start-up's objects (model, session, modules) out of the collector's walks
                self._loop(states, stop)
            except BaseException as e:  # any way out of the loop ends in damping frames
                self.fault(f"error: {type(e).__name__}", time.monotonic())
                self._damp_out()
                raise
        finally:
            self._close(states, old)
        return self.summary()

    def _start(self, states, switcher, others, bus) -> None:
        """The first signed LowState, the robot's variant and IMU checked, its motion control released, no
        other writer of rt/lowcmd; then our writer, and damping."""
        from cmr_deploy.real.runtime.motion_control import ensure_released
        from cmr_deploy.real.runtime.watch import Watch

        cfg = self.cfg
        rec, t_rec = startup.first_state(states, cfg, self.stats)
        driven = self.contract.action_joints if self.contract else list(G1_MOTORS)
        v = startup.variant(int(rec["mode_machine"]), cfg, driven)
        self.limits = dataclasses.replace(self.limits, off=v.off_mask())
        self.present = startup.present_motors(v)
        off = f"; kp = kd = 0 on {len(v.unusable())} absent or locked motors" if v.unusable() else ""
        self.echo(f"robot: {v.name}, mode_machine {int(rec['mode_machine'])}{off}")
        startup.check_gravity(rec)
        self.echo(self.scheduling)  # the robot accepted: what the loop that drives it got
        self.watch = Watch(cfg, rec, t_rec, self.present, self.stats, self.log, self.log_states)
        self.cmd["mode_machine"] = rec["mode_machine"]  # copied from the first LowState, as the SDK does
        time.sleep(0.3)  # discovery: another controller's writer shows up within it
        active = ensure_released(switcher, cfg.release_motion_control, cfg.service_timeout_s, self.echo)
        if self.log is not None:
            self.log.event(kind="motion_control", active=active, released=bool(active))
        if others.writers() > 0:
            raise CmrError(f"another writer publishes rt/lowcmd on {cfg.interface}, domain {cfg.domain}: "
                           "release the robot's own controller (or stop the other program) first")  # fmt: skip
        self.writer = bus.writer(wire.CMD_TOPIC)
        now = self.t_sent = time.monotonic()  # the watchdog's stall counts from here
        self.apply(fsm.step(self.m, Inputs(now), self.timing), now)

    def _close(self, states, old: dict) -> None:
        self.stats["malformed"] = states.malformed
        if self.contract is not None and self.driver.maps is not None:
            self.stats["maps_malformed"] = self.driver.maps.malformed
        self.keys.close()
        for s, h in old.items():
            signal.signal(s, h)
        if self.log is not None:
            r = self.log_report = self.log.close()
            if not r["complete"] or r["dropped"]:
                what = f"cut short ({r['error']})" if r["error"] else "whole"
                self.echo(f"log {self.cfg.log}: {what}; {r['written']} messages written; dropped: {r['dropped'] or 0}")

    def _damp_out(self) -> None:
        """Damping frames for exit_damping_s (after an error: the loop is gone, the robot must not be limp)."""
        t_end = time.monotonic() + self.cfg.exit_damping_s
        while time.monotonic() < t_end:
            self._send(safety.damping(), time.monotonic())
            time.sleep(TICK)

    def _loop(self, states, stop: dict) -> None:
        """The deadline loop: inputs, the machine, the policy when due, one frame; missed ticks skipped."""
        cfg = self.cfg
        ticker = self.ticker = Ticker(time.monotonic(), TICK)
        fresh, stalls = False, 0
        while True:
            now = time.monotonic()
            stall = _stalled(now - self.t_sent, cfg) if (now - self.t_sent) * 1000.0 > cfg.watchdog_ms else None
            fresh |= self.watch.intake(states)
            due = self.m.mode == Mode.POLICY and self.m.latched is None and now >= self.next_policy - TICK / 2
            if due and not fresh:  # act on a state as it arrives, not on one up to a tick old
                t_wait = now + FRESH_WAIT
                while not fresh and time.monotonic() < t_wait:
                    time.sleep(POLL)
                    fresh = self.watch.intake(states)
                now = time.monotonic()
            if self.apply(fsm.step(self.m, self._inputs(now, fresh, stall, stop), self.timing), now):
                return
            stepped = due and self.m.mode == Mode.POLICY and self.m.latched is None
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
        dt = self.contract.control_dt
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

    def summary(self) -> dict:
        dt = self.contract.control_dt if self.contract else TICK
        ticker = self.ticker
        stalls = ticker.stalls if ticker else []
        return {
            "loop_period_ms": percentiles(self.periods),
            "period_error_ms": percentiles([abs(x - dt) for x in self.periods]),
            "state_to_command_ms": percentiles(self.latency),
            "policy_compute_ms": percentiles(self.compute),
            **self.stats,
            "missed_ticks": ticker.missed if ticker else 0,
            "stalls": len(stalls),
            "stall_max_ms": round(max(stalls, default=0.0) * 1000.0, 3),
            "policy_steps": len(self.latency),
            **({"maps_used": self.driver.maps_used} if self.contract and self.driver.maps is not None else {}),
            "latched": self.m.latched,
            "completed": self.m.completed,
            "scheduling": self.scheduling,
            "log": self.log_report,
        }


def _stalled(late_s: float, cfg: DeployConfig) -> str:
    return (f"loop stalled: no frame for {late_s * 1000:.0f} ms (> --watchdog-ms {cfg.watchdog_ms:g}): the robot "
            "was not watched")  # fmt: skip


def run(cfg: DeployConfig, echo=print) -> dict:
    out = Runtime(cfg, echo).run()
    print_summary(out, cfg.excite is not None, echo)
    return out
