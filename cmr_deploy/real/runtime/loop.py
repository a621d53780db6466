"""cmr-deploy's loop: one ONNX policy with its contract on a G1 over DDS (or the emulator behind the same
wire).

One thread, a deadline loop at 500 Hz (the writer's rate): each tick takes the newest LowState, runs the
watchdog and the state machine, and sends one LowCmd; every `control_dt / 0.002` ticks in the policy
state it builds the observation (the one `ObservationBuilder`, fed by `state.StateSource`) and calls the
policy, on a LowState that arrived since the last command: when none has, it waits for the next one
(at most FRESH_WAIT), so the policy acts on a state well under a millisecond old rather than on one up
to a tick old. Every frame passes `safety.limit` before it is signed and sent. The log is written by
its own thread (`log.RunLog`); Python's collector is frozen after start-up (gc.freeze) so that its
full collections do not walk the start-up's objects inside the loop.

Before any frame: the robot's own motion control must be released (`motion_control`: checked with its
motion_switcher service, released with `release_motion_control`, else a one-line refusal), and no other
writer may be on rt/lowcmd.

States, each change printed and logged: waiting (for the first LowState; a one-line error after
`wait_s`) -> damping -> ramp (from the measured pose to the default pose over ramp_s) -> hold -> policy
-> damping. With `arm` the sequence runs unattended (damping damping_s, ramp, hold hold_s, policy for
`duration`); without it the remote's buttons (or keys on a terminal: s, a, b, q) move it on: start = ramp,
A = policy, B = damping (latched), select = damping and exit. The policy never starts by itself. Any
stale state (no LowState for watchdog_ms, or a tick that stops advancing), a remote that froze while its
sticks command motion (`_remote_frozen`), a non-finite action, a fall
(tilt > fall_tilt) -> damping, latched until the run ends; SIGINT / SIGTERM -> damping frames for
exit_damping_s, then exit; so does any error.
"""

from __future__ import annotations

import gc
import signal
import time

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP, MOTOR_INDEX, stand_pose
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime import health, safety
from cmr_deploy.real.runtime.commands import DEADZONE, CommandInput, load_script
from cmr_deploy.real.runtime.config import DeployConfig, height_map_source
from cmr_deploy.real.runtime.keys import Keys
from cmr_deploy.real.runtime.report import percentiles, print_summary
from cmr_deploy.real.runtime.startup import no_state, unsigned_frames
from cmr_deploy.real.runtime.state import TOPIC, StateSource, gravity_of, motor_indices

TICK = 0.002  # s: the writer's period (500 Hz)
LOG_DEPTH = 256  # LowStates the log's reader holds between two drains (one each tick, 2 ms: about one arrives)
FRESH_WAIT = 0.0025  # s: on a policy tick, how long to wait for a LowState newer than the last command
POLL = 0.0001  # s: how often to look for it
STIFF = ("ramp", "hold", "policy", "excite")  # the states whose frames hold a pose (kp > 0)
SETTLE_S = 3.0  # s more of damping --arm gives a robot still moving before it refuses to arm


class Runtime:
    def __init__(self, cfg: DeployConfig, echo=print):
        from cmr_deploy.core.robot_limits import joint_limits

        self.cfg, self.echo = cfg, echo
        n = len(G1_MOTORS)
        self.default_q, self.kp, self.kd = np.zeros(n), np.array(HOLD_KP), np.array(HOLD_KD)  # core.g1's hold gains
        self._zeros = np.zeros(n)  # no velocity target, no feed-forward torque (safety.limit does not change it)
        self.contract = self.excitation = None
        joints = joint_limits(cfg.robot)  # joint ranges and effort limits, by name (the G1's: no MuJoCo)
        if cfg.excite is None:
            self._init_policy(cfg)
        else:
            self.default_q[:] = stand_pose()
        self.limits = safety.Limits.from_joints(joints, cfg.margin, cfg.slew, TICK,
                                                cfg.kp_max_scale * self.kp, cfg.kp_max_scale * self.kd)  # fmt: skip
        if cfg.excite is not None:
            from cmr_deploy.real.runtime import excite

            self.excitation = excite.for_limits(joints, self.limits.q_lo, self.limits.q_hi, tuple(cfg.excite))
            self.segment = -1
        self.active = "excite" if cfg.excite is not None else "policy"  # the state that hold leads to
        self.state = "waiting"
        self.latched: str | None = None
        self.ending: tuple[float, str] | None = None  # (monotonic deadline of the exit damping, why)
        self.completed = False  # --arm: the policy ran its whole --duration; --excite: the whole excitation
        self.log_states = None  # the log's own LowState reader (run() makes it with the log)
        self.present = None  # the robot's motors (its variant's), once its first LowState came: None = all
        self._refused: str | None = None  # the last reason a start was ignored (printed once)
        self.stats = {"overruns": 0, "states_received": 0, "crc_bad": 0, "tick_repeats": 0, "tick_gaps": 0,
                      "frames_sent": 0, "damped_frames": 0, "malformed": 0}  # fmt: skip
        self.periods: list[float] = []
        self.latency: list[float] = []
        self.compute: list[float] = []  # s from the policy tick's start (state in hand) to its LowCmd written

    def _init_policy(self, cfg: DeployConfig) -> None:
        """The policy, its contract and what they fix: the default pose, the gains, the action map."""
        from cmr_deploy.core.frameworks.source import read_contract_file
        from cmr_deploy.policy.commands import ranges_for
        from cmr_deploy.policy.observation import GaitClock, ObservationBuilder
        from cmr_deploy.policy.onnx import OnnxPolicy

        self.map_kind, pelvis = height_map_source(cfg.height_map)
        table = read_contract_file(cfg.contract) if cfg.contract else None
        self.policy = OnnxPolicy(cfg.policy, table, contract_source=cfg.contract and str(cfg.contract))
        c = self.contract = self.policy.contract
        self.decim = round(c.control_dt / TICK)
        if abs(self.decim * TICK - c.control_dt) > 1e-9:
            raise CmrError(
                f"contract: control period {c.control_dt:g} s is not a multiple of the {TICK * 1000:g} ms writer"
            )
        self.joint_motors = motor_indices(c.joint_names, "contract joint_names")
        self.action_motors = motor_indices(c.action_joints, "contract action_joints")
        locked = motor_indices(list(c.locked_joints), "contract locked_joints")
        driven = set(self.joint_motors.tolist()) | set(locked.tolist())
        idle = [G1_MOTORS[i] for i in range(len(G1_MOTORS)) if i not in driven]
        if idle:
            raise CmrError(f"contract: motor '{idle[0]}' is neither driven nor locked: the robot would leave it limp")
        self.source = StateSource(c, self.map_kind, pelvis)
        self.maps_used = 0
        self.builder = ObservationBuilder(c, 1)
        self.clock = GaitClock(c.phase, c.control_dt, 1) if c.phase else None
        script = load_script(cfg.commands) if cfg.commands else None
        self.commands = CommandInput(ranges_for({}, [c]), c.control_dt, script)
        # targets and gains per motor when holding the default pose (the contract's joints; locked ones)
        self.default_q[self.joint_motors] = c.default_pos
        self.kp[self.joint_motors], self.kd[self.joint_motors] = c.kp, c.kd
        for j, a in c.locked_joints.items():
            self.default_q[MOTOR_INDEX[j]] = a
        index = {nm: i for i, nm in enumerate(c.joint_names)}
        sel = [index[j] for j in c.action_joints]
        self.offset = np.asarray(c.default_pos)[sel] if c.action_offset is None else np.asarray(c.action_offset)
        self.scale = np.broadcast_to(np.asarray(c.action_scale, float), (len(sel),))
        self.clip = np.inf if c.action_clip is None else float(c.action_clip)
        self.last_action = np.zeros(len(sel))

    # ------------------------------------------------------------------ state machine
    def enter(self, state: str, why: str) -> None:
        if state == self.state:
            return
        self.echo(f"state {self.state} -> {state} ({why})")
        if self.log is not None:
            self.log.event(kind="state", previous=self.state, state=state, why=why)
        self.state, self.t_state = state, time.monotonic()
        if state == "ramp":  # from the pose measured now, per motor (not the last frame's q: damping's is 0)
            self.ramp_from = np.clip(self.measured_q(), self.limits.q_lo, self.limits.q_hi)
            self.last_q = self.ramp_from.copy()  # the slew limit counts from there, not from damping's q
        if state == "excite":
            self.t_excite = time.monotonic()
        if state == "policy":
            self.builder.reset()
            if self.clock:
                self.clock.reset()
            self.policy.reset()
            self.last_action[:] = 0.0
            self.t_policy = time.monotonic()

    def measured_q(self) -> np.ndarray:
        """rad per motor (motor order) in the newest accepted LowState."""
        return np.asarray(self.rec["motor_state"]["q"][: len(G1_MOTORS)], float)

    def latch(self, why: str) -> None:
        if self.latched is None:
            self.latched = why
            self.echo(f"damping latched: {why}")
            self.enter("damping", why)
            if self.cfg.arm and self.ending is None:  # unattended: damp, then end the run
                self.ending = (time.monotonic() + self.cfg.exit_damping_s, why)

    # ------------------------------------------------------------------ frames
    def _frame(self, now: float) -> dict[str, np.ndarray]:
        if self.state == "damping" or self.latched:
            return safety.damping()
        if self.state == "ramp":
            x = min(1.0, (now - self.t_state) / max(self.cfg.ramp_s, 1e-9))
            q = self.ramp_from + x * (self.default_q - self.ramp_from)
        elif self.state == "excite":
            return self._excite_frame(now)
        else:
            q = self.target_q if self.state == "policy" else self.default_q
        return {"q": q, "dq": self._zeros, "kp": self.kp, "kd": self.kd, "tau": self._zeros}

    def _excite_frame(self, now: float) -> dict[str, np.ndarray]:
        """The excitation's frame for now; each segment's start logged; at its end damping (completed)."""
        ex = self.excitation
        k = int((now - self.t_excite) / TICK)
        if k >= ex.q.shape[0]:
            self.completed = True
            self.latch("excitation done")
            return safety.damping()
        i = int(ex.segment[k])
        if i != self.segment:
            self.segment, seg = i, ex.segments[i]
            self.echo(f"excitation: {seg.group or 'all'} {seg.name} ({seg.stop - seg.start:g} s)")
            if self.log is not None:
                self.log.event(kind="excite", group=seg.group, segment=seg.name, index=i)
        return {"q": ex.q[k], "dq": self._zeros, "kp": ex.kp[k], "kd": ex.kd[k], "tau": self._zeros}

    def _take_map(self, now: float) -> None:
        """The newest rt/heightmap into the observation; damping when it does not fit or is stale."""
        got = self.maps.take()
        if got is not None:
            msg, t = got
            if self.log is not None:
                self.log.heightmap(self.maps.data, time.monotonic_ns())
            why = self.source.take_map(msg)
            if why:
                self.latch(why)
                return
            self.map_seen = t
        if self.map_seen is None or (now - self.map_seen) * 1000.0 > self.cfg.map_timeout_ms:
            age = "none received" if self.map_seen is None else f"{(now - self.map_seen) * 1000:.0f} ms old"
            self.latch(f"stale height map on rt/heightmap: {age} (> {self.cfg.map_timeout_ms:g} ms)")

    def _policy_step(self, rec: np.ndarray, now: float) -> None:
        if self.maps is not None:
            self._take_map(now)
            if self.latched:
                return
            self.maps_used += 1
        cmd = self.commands.update(now - self.t_policy, wire.read_remote(rec["wireless_remote"]))
        phase = self.clock.sin_cos(cmd[None]) if self.clock else None
        values = self.source.values(rec, cmd, self.last_action, phase)
        self.builder.build(values, out=self.policy.input)
        action, _ = self.policy.run()
        a = action[0]
        if self.log is not None:  # the step's observation and action, as the policy saw and gave them
            self.log.policy_step(int(rec["tick"]), self.policy.input[0], a)
        if not np.isfinite(a).all():
            self.latch("the policy's action is not finite")
            return
        self.last_action = a.astype(float)
        if self.clock:
            self.clock.advance()
        q = self.default_q.copy()
        q[self.action_motors] = self.offset + self.scale * np.clip(
            a, -self.clip, self.clip
        )  # target = offset + s clip(a)
        self.target_q = q

    def _send(self, frame: dict[str, np.ndarray]) -> np.ndarray:
        safe, damped = safety.limit(frame, self.last_q if self.state != "damping" else None, self.limits)
        if damped and not self.latched:
            self.latch("a frame had a non-finite value")
        self.stats["damped_frames"] += int(self.state == "damping" or damped)
        data = wire.CMD_LAYOUT.to_cdr(wire.set_motors(self.cmd, safe))
        self.writer.write_bytes(data)
        t = time.monotonic_ns()
        if self.log is not None:
            self.log.lowcmd(data, t)
        self.stats["frames_sent"] += 1
        self.last_q = safe["q"]
        return safe

    # ------------------------------------------------------------------ run
    def run(self) -> dict:
        from cmr_deploy.real.dds.endpoints import Bus
        from cmr_deploy.real.dds.rpc import Client
        from cmr_deploy.real.log.writer import RunLog
        from cmr_deploy.real.runtime.motion_control import SERVICE, ensure_released

        cfg = self.cfg
        bus = Bus(cfg.interface, cfg.domain)
        switcher = Client(bus, SERVICE)  # made first: discovery finds the service while the state is awaited
        states = bus.reader(wire.STATE_TOPIC)
        # the log's own reader: every LowState (the control reader keeps only the newest)
        self.log_states = bus.reader(wire.STATE_TOPIC, depth=LOG_DEPTH) if cfg.log else None
        others = bus.reader(wire.CMD_TOPIC)  # before our writer exists: who else writes commands
        self.maps = None
        if self.contract is not None and self.map_kind == TOPIC and self.source.hm:
            self.maps = bus.reader(wire.HEIGHT_MAP_TOPIC)
        self.map_seen: float | None = None
        self.log = RunLog(cfg.log) if cfg.log else None
        self.cmd = wire.new_cmd()
        self.last_q = None
        self.target_q = self.default_q.copy()
        stop = {"why": None}

        def on_signal(sig, _frame):
            stop["why"] = f"{signal.Signals(sig).name} received"

        old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        self.keys = Keys(enabled=not cfg.arm)
        if self.keys.fd is not None:
            self.echo("keys: s = start (ramp to the default pose), a = policy, b = damping, q = damping and exit")
        try:
            rec, t_rec = self._wait(states)
            self.cmd["mode_machine"] = rec["mode_machine"]  # copied from the first LowState, as the SDK does
            time.sleep(0.3)  # discovery: another controller's writer shows up within it
            active = ensure_released(switcher, cfg.release_motion_control, cfg.service_timeout_s, self.echo)
            if self.log is not None:
                self.log.event(kind="motion_control", active=active, released=bool(active))
            if others.writers() > 0:
                raise CmrError(f"another writer publishes rt/lowcmd on {cfg.interface}, domain {cfg.domain}: "
                               "release the robot's own controller (or stop the other program) first")  # fmt: skip
            self.writer = bus.writer(wire.CMD_TOPIC)
            self.enter("damping", "first LowState received")
            try:
                gc.collect()
                gc.freeze()  # the start-up's objects (model, session, modules) out of the collector's walks
                self._loop(states, rec, t_rec, stop)
            except BaseException as e:  # any way out of the loop ends in damping frames
                self.latch(f"error: {type(e).__name__}")
                self._damp_out()
                raise
        finally:
            self.stats["malformed"] = states.malformed
            if self.maps is not None:
                self.stats["maps_malformed"] = self.maps.malformed
            self.keys.close()
            for s, h in old.items():
                signal.signal(s, h)
            if self.log is not None:
                self.log.close()
        return self.summary()

    def _damp_out(self) -> None:
        """Damping frames for exit_damping_s (after an error: the loop is gone, the robot must not be limp)."""
        t_end = time.monotonic() + self.cfg.exit_damping_s
        while time.monotonic() < t_end:
            self._send(safety.damping())
            time.sleep(TICK)

    def _wait(self, states) -> tuple[np.ndarray, float]:
        cfg = self.cfg
        refused: list[tuple[int, int, int]] = []  # (crc, tick, mode_machine) of each frame refused
        t_end = time.monotonic() + cfg.wait_s
        while time.monotonic() < t_end:
            got = states.take()
            if got is not None:
                rec, t = got
                if not wire.crc_ok(rec):
                    self.stats["crc_bad"] += 1
                    refused.append((int(rec["crc"]), int(rec["tick"]), int(rec["mode_machine"])))
                    continue
                self._self_check(rec)
                return rec, t
            time.sleep(0.001)
        raise CmrError(unsigned_frames(refused, cfg) if refused else no_state(states, cfg))

    def _variant(self, mm: int) -> None:
        """The robot's variant by its mode_machine (core.g1_variants), or a one-line refusal: a deprecated or
        unknown one (--mode-machine N accepts an unknown N as 29 motors, none locked), or one that lacks or
        locks a joint the contract drives. From then on its absent and locked motors get kp = kd = 0."""
        from dataclasses import replace

        from cmr_deploy.core.g1_variants import DEPRECATED, VARIANTS, unknown

        v = VARIANTS.get(mm)
        if v is None and mm in DEPRECATED:
            raise CmrError(f"mode_machine {mm}: the vendor's deprecated {DEPRECATED[mm]}: refusing to arm")
        if v is None and mm != self.cfg.mode_machine:
            known = ", ".join(map(str, VARIANTS))
            raise CmrError(f"mode_machine {mm} is not in the vendor's table of G1 variants ({known}): refusing to "
                           f"arm (--mode-machine {mm} accepts it as 29 motors, none locked)")  # fmt: skip
        v = v or unknown(mm)
        driven = self.contract.action_joints if self.contract else list(G1_MOTORS) if self.cfg.excite else []
        bad = [j for j in driven if j in v.unusable()]
        if bad:
            how = "locks" if bad[0] in v.locked else "has no"
            raise CmrError(f"{v.name} (mode_machine {mm}) {how} {bad[0]}, which the contract drives"
                           f"{f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''}: refusing to arm; no stiff "
                           "frame was sent")  # fmt: skip
        self.limits = replace(self.limits, off=v.off_mask())
        self.present = ~np.isin(G1_MOTORS, v.absent)  # the motors whose report is read (health, stillness)
        self.echo(f"robot: {v.name}, mode_machine {mm}"
                  + (f"; kp = kd = 0 on {len(v.unusable())} absent or locked motors" if v.unusable() else ""))

    def _self_check(self, rec: np.ndarray) -> None:
        """Refuse to arm with a one-line reason: a variant the contract does not fit, gravity with the wrong sign."""
        self._variant(int(rec["mode_machine"]))
        g = gravity_of(rec["imu_state"]["quaternion"])
        if not np.isfinite(g).all() or abs(np.linalg.norm(g) - 1.0) > 1e-3 or g[2] > 0.0:
            raise CmrError(f"first LowState: projected gravity {np.round(g, 3).tolist()} points up or is not unit "
                           "(IMU quaternion order or sign wrong): refusing to arm")  # fmt: skip

    def _intake(self, states) -> bool:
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
                and np.array_equal(imu["quaternion"], old["quaternion"])):  # fmt: skip
            self.imu_seen = t_new  # a live IMU never repeats its gyro and quaternion bit for bit
        self.last_tick, self.tick_seen = tick, t_new
        self.rec, self.t_rec = new, t_new
        return True

    def _loop(self, states, rec: np.ndarray, t_rec: float, stop: dict) -> None:
        cfg = self.cfg
        t0 = time.monotonic()
        self.rec, self.t_rec = rec, t_rec
        self.last_tick, self.tick_seen, self.imu_seen, self.remote_seen = int(rec["tick"]), t_rec, t_rec, t_rec
        k, last_policy, fresh = 0, None, False
        while True:
            fresh |= self._intake(states)
            policy_tick = self.state == "policy" and not self.latched and k % self.decim == 0
            if policy_tick and not fresh:
                # act on a state as it arrives, not on one up to a tick old: wait for the next LowState
                # (they come every 2 ms) for at most FRESH_WAIT, polling every POLL
                t_wait = time.monotonic() + FRESH_WAIT
                while not fresh and time.monotonic() < t_wait:
                    time.sleep(POLL)
                    fresh = self._intake(states)
            now = time.monotonic()
            rec, t_rec = self.rec, self.t_rec
            stale_ms = (now - t_rec) * 1000.0
            if stale_ms > cfg.watchdog_ms or (now - self.tick_seen) * 1000.0 > cfg.watchdog_ms:
                self.latch(f"stale state: no new LowState tick for "
                           f"{max(stale_ms, (now - self.tick_seen) * 1000):.0f} ms")  # fmt: skip
            elif (now - self.imu_seen) * 1000.0 > cfg.watchdog_ms:
                self.latch(f"stale IMU: gyroscope and quaternion unchanged for {(now - self.imu_seen) * 1000:.0f} ms")
            if stop["why"] and self.ending is None:
                self.latch(stop["why"])
                self.ending = (now + cfg.exit_damping_s, stop["why"])
            if fresh and not self.latched:
                self._watch(rec)
            why = self._transitions(rec, now)
            if why and not stop["why"]:
                stop["why"] = why
            if policy_tick and self.state == "policy" and not self.latched:
                if last_policy is not None:
                    self.periods.append(now - last_policy)
                    if now - last_policy > self.contract.control_dt * 1.5:
                        self.stats["overruns"] += 1
                last_policy = now
                self._policy_step(rec, now)
                if cfg.arm and cfg.duration and now - self.t_policy >= cfg.duration and self.ending is None:
                    self.completed = True
                    self.latch(f"--duration {cfg.duration:g} s of policy done")
                sent_policy = True
            else:
                sent_policy = False
            self._send(self._frame(now))
            fresh = False
            if sent_policy:
                t_sent = time.monotonic()
                self.latency.append(t_sent - t_rec)
                self.compute.append(t_sent - now)
            if self.ending is not None and now >= self.ending[0]:
                self.echo(f"exit after {cfg.exit_damping_s:g} s of damping ({self.ending[1]})")
                return
            k += 1
            wait = t0 + k * TICK - time.monotonic()
            if wait > 0:
                time.sleep(wait)

    def _watch(self, rec: np.ndarray) -> None:
        """Each new LowState, in every state: the robot's health report (`health.alarm`), and in the states
        that send stiff frames a fall (tilt > fall_tilt); either latches damping with its reason."""
        why = health.alarm(rec, self.present) or self._remote_frozen(rec)
        if why is None and self.state in STIFF:
            tilt = safety.tilt(gravity_of(rec["imu_state"]["quaternion"]))
            if tilt > self.cfg.fall_tilt:
                why = f"fall: tilt {tilt:.2f} rad > {self.cfg.fall_tilt:g} in {self.state}"
        if why is not None:
            self.latch(why)

    def _remote_frozen(self, rec: np.ndarray) -> str | None:
        """In the policy state with the remote's sticks as the command: sticks commanding motion from frames
        unchanged for remote_timeout_s (a remote that lost its link repeats its last frame) is a reason to
        damp. Centred sticks from unchanged frames are not: the robot stands, and damping would drop it."""
        if self.state != "policy" or self.commands.script is not None:
            return None
        age = self.t_rec - self.remote_seen
        if age <= self.cfg.remote_timeout_s:
            return None
        r = wire.read_remote(rec["wireless_remote"])
        sticks = {k: r[k] for k in ("lx", "ly", "rx")}
        if max(abs(v) for v in sticks.values()) < DEADZONE:
            return None
        held = ", ".join(f"{k} {v:+.2f}" for k, v in sticks.items())
        return (f"remote frozen: its frames unchanged for {age:.1f} s (> {self.cfg.remote_timeout_s:g} s) with the "
                f"sticks at {held}")  # fmt: skip

    def _arm(self, rec: np.ndarray, why: str, waited: float = 0.0) -> None:
        """damping -> ramp, only on an upright, still robot (`health.arm_refusal`): refused, --arm latches
        damping and ends the run (a robot still moving, as one just released by its motion control swings
        on the gantry, gets SETTLE_S more of damping first); the remote's start is ignored with the reason
        printed once."""
        refusal = health.arm_refusal(rec, safety.tilt(gravity_of(rec["imu_state"]["quaternion"])), self.present)
        if refusal is None:
            self.enter("ramp", why)
        elif self.cfg.arm and refusal.startswith("moving") and waited < SETTLE_S:
            if refusal.split(" at ")[0] != (self._refused or "").split(" at ")[0]:
                self._refused = refusal
                self.echo(f"arming waits for the robot to settle: {refusal}")
        elif self.cfg.arm:
            self.latch(f"refusing to arm: {refusal}")
        elif refusal != self._refused:
            self._refused = refusal
            self.echo(f"start ignored: {refusal}")

    def _transitions(self, rec: np.ndarray, now: float) -> str | None:
        """Move the state machine on; a reason to end the run, or None."""
        cfg, s, dt = self.cfg, self.state, now - getattr(self, "t_state", now)
        if cfg.arm:
            if self.latched:
                return None
            if s == "damping" and dt >= cfg.damping_s:
                self._arm(rec, "--arm: damping done", dt - cfg.damping_s)
            elif s == "ramp" and dt >= cfg.ramp_s:
                self.enter("hold", "--arm: at the default pose")
            elif s == "hold" and dt >= cfg.hold_s:
                self.enter(self.active, "--arm: hold done")
            return None
        buttons = wire.read_remote(rec["wireless_remote"])["buttons"]
        pressed = {b for b, bit in wire.BUTTONS.items() if buttons >> bit & 1} | self.keys.pressed()
        if "select" in pressed:  # read in every state, latched damping included: the way out
            return "select pressed"
        if self.latched:
            return None
        if "B" in pressed:
            self.latch("B pressed")
        elif s == "damping" and "start" in pressed:
            self._arm(rec, "start pressed")
        elif s == "ramp" and dt >= cfg.ramp_s:
            self.enter("hold", "at the default pose")
        elif s == "hold" and "A" in pressed:
            self.enter(self.active, "A pressed")
        return None

    def summary(self) -> dict:
        dt = self.contract.control_dt if self.contract else TICK
        return {
            "loop_period_ms": percentiles(self.periods),
            "period_error_ms": percentiles([abs(x - dt) for x in self.periods]),
            "state_to_command_ms": percentiles(self.latency),
            "policy_compute_ms": percentiles(self.compute),
            **self.stats,
            "policy_steps": len(self.latency),
            **({"maps_used": self.maps_used} if self.contract and self.map_kind == TOPIC else {}),
            "latched": self.latched,
            "completed": self.completed,
        }


def run(cfg: DeployConfig, echo=print) -> dict:
    out = Runtime(cfg, echo).run()
    print_summary(out, cfg.excite is not None, echo)
    return out
