"""What the newest LowState says, each tick: taken (CRC, tick, counts; every LowState into the log), fresh
or stale (its age by the robot's tick on the local clock, `clock.TickClock`; an IMU or a remote that
stopped changing), and the robot's own alarms (health, a fall in a stiff state, a remote frozen while
its sticks command motion). Each check gives the one-line reason to damp, or None."""

from __future__ import annotations

import time

import numpy as np

from cmr_deploy.policy.observation import tilt
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime import health
from cmr_deploy.real.runtime.clock import TickClock
from cmr_deploy.real.runtime.commands import DEADZONE
from cmr_deploy.real.runtime.config import DeployConfig
from cmr_deploy.real.runtime.fsm import STIFF, Mode
from cmr_deploy.real.runtime.state import gravity_of


class Watch:
    def __init__(self, cfg: DeployConfig, rec: np.ndarray, t_rec: float, present, stats: dict, log, log_states):
        self.cfg, self.present, self.stats, self.log, self.log_states = cfg, present, stats, log, log_states
        self.rec, self.t_rec = rec, t_rec
        self.clock = TickClock()
        self.clock.observe(int(rec["tick"]), t_rec)
        self.last_tick, self.imu_seen, self.remote_seen = int(rec["tick"]), t_rec, t_rec

    def intake(self, states) -> bool:
        """Take the newest LowState if one came: log it, check its CRC and tick; True for a new tick."""
        got = states.take()
        if got is None:
            return False
        if self.log_states is not None:  # every LowState since the last one taken (the log's reader keeps them)
            t = time.monotonic_ns()
            for data in self.log_states.take_all():
                self.log.lowstate(data, t)
        new, t_new = got
        if not wire.crc_ok(new):
            self.stats["crc_bad"] += 1
            return False
        self.stats["states_received"] += 1
        tick = int(new["tick"])
        if tick == self.last_tick:
            self.stats["tick_repeats"] += 1
            return False
        if tick - self.last_tick > 3:  # the robot's tick counts ms; LowState comes every 2
            self.stats["tick_gaps"] += 1
        if not np.array_equal(new["wireless_remote"], self.rec["wireless_remote"]):
            self.remote_seen = t_new  # a hand on an analog stick never repeats its frame for long
        imu, old = new["imu_state"], self.rec["imu_state"]
        if not (np.array_equal(imu["gyroscope"], old["gyroscope"])
                and np.array_equal(imu["quaternion"], old["quaternion"])):
            self.imu_seen = t_new  # a live IMU never repeats its gyro and quaternion bit for bit
        self.clock.observe(tick, t_new)
        self.last_tick, self.rec, self.t_rec = tick, new, t_new
        return True

    def stale(self, now: float) -> str | None:
        """No new tick for watchdog_ms, by receipt or by the tick's own age (a sample taken after a stall, or
        delivered late, is as old as its tick); an IMU unchanged for as long."""
        limit = self.cfg.watchdog_ms
        if (now - self.t_rec) * 1000.0 > limit:
            return f"stale state: no new LowState tick for {(now - self.t_rec) * 1000:.0f} ms"
        if self.clock.age(now) * 1000.0 > limit:
            return f"stale state: the newest LowState made {self.clock.age(now) * 1000:.0f} ms ago by its tick"
        if (now - self.imu_seen) * 1000.0 > limit:
            return f"stale IMU: gyroscope and quaternion unchanged for {(now - self.imu_seen) * 1000:.0f} ms"
        return None

    def alarm(self, mode: Mode, sticks_drive: bool) -> str | None:
        """On a new LowState, in every state: the robot's health report (`health.alarm`), the remote frozen
        (`sticks_drive`: the policy takes its command from the sticks), and in the stiff states a fall."""
        rec = self.rec
        why = health.alarm(rec, self.present) or (self._remote_frozen(rec) if sticks_drive else None)
        if why is None and mode in STIFF:
            lean = tilt(gravity_of(rec["imu_state"]["quaternion"]))
            if lean > self.cfg.fall_tilt:
                why = f"fall: tilt {lean:.2f} rad > {self.cfg.fall_tilt:g} in {mode.value}"
        return why

    def _remote_frozen(self, rec: np.ndarray) -> str | None:
        """Sticks commanding motion from frames unchanged for remote_timeout_s (a remote that lost its link
        repeats its last frame). Centred sticks from unchanged frames are not: the robot stands, and damping
        would drop it."""
        age = self.t_rec - self.remote_seen
        if age <= self.cfg.remote_timeout_s:
            return None
        r = wire.read_remote(rec["wireless_remote"])
        sticks = {k: r[k] for k in ("lx", "ly", "rx")}
        if max(abs(v) for v in sticks.values()) < DEADZONE:
            return None
        held = ", ".join(f"{k} {v:+.2f}" for k, v in sticks.items())
        return (f"remote frozen: its frames unchanged for {age:.1f} s (> {self.cfg.remote_timeout_s:g} s) with the "
                f"sticks at {held}")

    def refusal(self) -> str | None:
        """Why the robot cannot be armed now (`health.arm_refusal`: upright and still), or None."""
        rec = self.rec
        return health.arm_refusal(rec, tilt(gravity_of(rec["imu_state"]["quaternion"])), self.present)

    def pressed(self) -> set[str]:
        """The remote's buttons held in the newest LowState."""
        buttons = wire.read_remote(self.rec["wireless_remote"])["buttons"]
        return {b for b, bit in wire.BUTTONS.items() if buttons >> bit & 1}
