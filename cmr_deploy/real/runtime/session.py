"""A cmr-deploy run around its loop: the policy (or the excitation) and the limits built, the priority asked
for, the bus and its readers opened, the robot accepted (its first signed LowState, variant and IMU, its
motion control released, no other writer of rt/lowcmd), the loop (`loop.Loop`) run, and everything closed
however it ends (the signals' handlers restored, the terminal, the log) with the summary's numbers.

At start it asks for real-time scheduling (`realtime.request`, before the bus: DDS's threads inherit it);
the log is written by a process of its own (`log.writer.RunLog`); Python's collector is frozen after
start-up (gc.freeze) so that its full collections do not walk the start-up's objects inside the loop."""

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
from cmr_deploy.real.runtime.config import DeployConfig
from cmr_deploy.real.runtime.fsm import Mode
from cmr_deploy.real.runtime.keys import Keys
from cmr_deploy.real.runtime.loop import TICK, Loop
from cmr_deploy.real.runtime.report import percentiles, print_summary
from cmr_deploy.real.runtime.state import TOPIC

LOG_DEPTH = 256  # LowStates the log's reader holds between two drains (0.5 s: a stall shorter than it loses none)


class Session:
    def __init__(self, cfg: DeployConfig, echo=print):
        from cmr_deploy.core.robot_limits import joint_limits

        self.cfg, self.echo = cfg, echo
        n = len(G1_MOTORS)
        self.default_q, self.kp, self.kd = np.zeros(n), np.array(HOLD_KP), np.array(HOLD_KD)  # core.g1's hold gains
        joints = joint_limits(cfg.robot)  # joint ranges and effort limits, by name (the G1's: no MuJoCo)
        if cfg.excite is None:
            from cmr_deploy.real.runtime.fsm.policy import PolicyDriver

            self.driver = PolicyDriver(cfg, TICK, self.default_q, self.kp, self.kd)
            self.contract = self.driver.contract
            self.pose_q = self.driver.pose_q  # where ramp and hold go: the default pose or a clip's first frame
        else:
            self.default_q[:] = stand_pose()
            self.contract, self.pose_q = None, self.default_q
        self.limits = safety.Limits.from_joints(joints, cfg.margin, cfg.slew, cfg.kp_max_scale * self.kp,
                                                cfg.kp_max_scale * self.kd)
        if cfg.excite is not None:
            from cmr_deploy.real.runtime import excite
            from cmr_deploy.real.runtime.fsm.excite import ExciteDriver

            ex = excite.for_limits(joints, self.limits.q_lo, self.limits.q_hi, tuple(cfg.excite))
            self.driver = ExciteDriver(ex, TICK, echo)
        active = Mode.EXCITE if cfg.excite is not None else Mode.POLICY  # the state hold leads to
        clip = cfg.excite is None and self.driver.clip is not None
        self.timing = fsm.Timing(cfg.arm, cfg.damping_s, cfg.ramp_s, cfg.hold_s, cfg.exit_damping_s, active=active,
                                 end=Mode.CLIP_END if clip else None, end_s=cfg.clip_end_s,
                                 pose="the clip's first frame" if clip else "the default pose")
        self.log = self.log_states = self.loop = None
        self.stats = {"overruns": 0, "states_received": 0, "crc_bad": 0, "tick_repeats": 0, "tick_gaps": 0,
                      "frames_sent": 0, "damped_frames": 0, "malformed": 0, "policy_missed": 0}
        self.scheduling = self.log_report = None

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
                self.loop.run(states, stop)
            except BaseException as e:  # any way out of the loop ends in damping frames
                self.loop.fault(f"error: {type(e).__name__}", time.monotonic())
                self.loop.damp_out()
                raise
        finally:
            self._close(states, old)
        return self.summary()

    def _start(self, states, switcher, others, bus) -> None:
        """The first signed LowState, the robot's variant and IMU checked, its motion control released, no
        other writer of rt/lowcmd; then our writer, the loop, and damping."""
        from cmr_deploy.real.runtime.motion_control import ensure_released
        from cmr_deploy.real.runtime.watch import Watch

        cfg = self.cfg
        rec, t_rec = startup.first_state(states, cfg, self.stats)
        driven = self.contract.action_joints if self.contract else list(G1_MOTORS)
        v = startup.variant(int(rec["mode_machine"]), cfg, driven)
        self.limits = dataclasses.replace(self.limits, off=v.off_mask())
        present = startup.present_motors(v)
        off = f"; kp = kd = 0 on {len(v.unusable())} absent or locked motors" if v.unusable() else ""
        self.echo(f"robot: {v.name}, mode_machine {int(rec['mode_machine'])}{off}")
        startup.check_gravity(rec)
        self.echo(self.scheduling)  # the robot accepted: what the loop that drives it got
        watch = Watch(cfg, rec, t_rec, present, self.stats, self.log, self.log_states)
        cmd = wire.new_cmd()
        cmd["mode_machine"] = rec["mode_machine"]  # copied from the first LowState, as the SDK does
        time.sleep(0.3)  # discovery: another controller's writer shows up within it
        active = ensure_released(switcher, cfg.release_motion_control, cfg.service_timeout_s, self.echo)
        if self.log is not None:
            self.log.event(kind="motion_control", active=active, released=bool(active))
        if others.writers() > 0:
            raise CmrError(f"another writer publishes rt/lowcmd on {cfg.interface}, domain {cfg.domain}: "
                           "release the robot's own controller (or stop the other program) first")
        self.loop = Loop(self, watch, bus.writer(wire.CMD_TOPIC), cmd)
        # the start-up's objects (model, session, modules, the loop) out of the collector's walks, before the
        # watchdog's clock starts: this full collection takes 30 ms on an idle two-core machine, over 50 loaded
        gc.collect()
        gc.freeze()
        self.loop.start(time.monotonic())  # the watchdog's stall counts from here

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

    def summary(self) -> dict:
        dt = self.contract.control_dt if self.contract else TICK
        lp = self.loop
        stalls = lp.ticker.stalls if lp.ticker else []
        return {
            "loop_period_ms": percentiles(lp.periods),
            "period_error_ms": percentiles([abs(x - dt) for x in lp.periods]),
            "state_to_command_ms": percentiles(lp.latency),
            "policy_compute_ms": percentiles(lp.compute),
            **self.stats,
            "missed_ticks": lp.ticker.missed if lp.ticker else 0,
            "stalls": len(stalls),
            "stall_max_ms": round(max(stalls, default=0.0) * 1000.0, 3),
            "policy_steps": len(lp.latency),
            **({"clip_frames": self.driver.clip.frames} if self.contract and self.driver.clip else {}),
            **({"maps_used": self.driver.maps_used} if self.contract and self.driver.maps is not None else {}),
            "latched": lp.m.latched,
            "completed": lp.m.completed,
            "scheduling": self.scheduling,
            "log": self.log_report,
        }


def run(cfg: DeployConfig, echo=print) -> dict:
    """One cmr-deploy run, its summary printed and returned."""
    out = Session(cfg, echo).run()
    print_summary(out, cfg.excite is not None, echo)
    return out
