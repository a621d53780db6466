"""policy: the contract's observation from the newest LowState (the one `ObservationBuilder`, fed by
`state.StateSource`), one ONNX call, target = offset + scale * clip(action) per action motor, at the
contract's control period by the clock; a motion clip's policy also observes its clip's reference
(`clip.ClipSource`). A non-finite action, a height map that does not fit or is stale: a fault (the machine
latches damping)."""

from __future__ import annotations

import time

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, MOTOR_INDEX
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime.commands import CommandInput, load_script
from cmr_deploy.real.runtime.config import DeployConfig, height_map_source
from cmr_deploy.real.runtime.state import StateSource, motor_indices


class PolicyDriver:
    """One policy with its contract, and what they fix: the default pose, the gains, the action map."""

    def __init__(self, cfg: DeployConfig, tick: float, default_q: np.ndarray, kp: np.ndarray, kd: np.ndarray):
        """Fills default_q, kp, kd (motor order) with the contract's pose and gains for its joints."""
        from cmr_deploy.core.frameworks.source import read_contract_file
        from cmr_deploy.policy.commands import ranges_for
        from cmr_deploy.policy.observation import GaitClock, ObservationBuilder
        from cmr_deploy.policy.onnx import OnnxPolicy

        self.cfg = cfg
        self.map_kind, pelvis = height_map_source(cfg.height_map)
        table = read_contract_file(cfg.contract) if cfg.contract else None
        self.policy = OnnxPolicy(cfg.policy, table, contract_source=cfg.contract and str(cfg.contract))
        c = self.contract = self.policy.contract
        if abs(round(c.control_dt / tick) * tick - c.control_dt) > 1e-9:
            raise CmrError(
                f"contract: control period {c.control_dt:g} s is not a multiple of the {tick * 1000:g} ms writer"
            )
        joint_motors = motor_indices(c.joint_names, "contract joint_names")
        self.action_motors = motor_indices(c.action_joints, "contract action_joints")
        locked = motor_indices(list(c.locked_joints), "contract locked_joints")
        driven = set(joint_motors.tolist()) | set(locked.tolist())
        idle = [G1_MOTORS[i] for i in range(len(G1_MOTORS)) if i not in driven]
        if idle:
            raise CmrError(f"contract: motor '{idle[0]}' is neither driven nor locked: the robot would leave it limp")
        self.source = StateSource(c, self.map_kind, pelvis)
        self.maps_used = 0
        self.builder = ObservationBuilder(c, 1)
        self.clock = GaitClock(c.phase, c.control_dt, 1) if c.phase else None
        script = load_script(cfg.commands) if cfg.commands else None
        self.commands = CommandInput(ranges_for({}, [c]), c.control_dt, script)
        default_q[joint_motors] = c.default_pos
        kp[joint_motors], kd[joint_motors] = c.kp, c.kd
        for j, a in c.locked_joints.items():
            default_q[MOTOR_INDEX[j]] = a
        self.default_q = default_q
        index = {nm: i for i, nm in enumerate(c.joint_names)}
        sel = [index[j] for j in c.action_joints]
        self.offset = np.asarray(c.default_pos)[sel] if c.action_offset is None else np.asarray(c.action_offset)
        self.scale = np.broadcast_to(np.asarray(c.action_scale, float), (len(sel),))
        self.bound = np.inf if c.action_clip is None else float(c.action_clip)
        self.last_action = np.zeros(len(sel))
        self.target_q = default_q.copy()
        self.t_start = 0.0
        self.maps = self.map_seen = None
        self.clip = None
        if c.motion is not None:
            from cmr_deploy.real.runtime.fsm.clip import ClipSource

            self.clip = ClipSource(self.policy.session, c, str(cfg.policy), cfg.duration, cfg.clip_hold_s,
                                   cfg.motion, cfg.motion_fps)
        elif cfg.motion is not None:
            raise CmrError(f"--motion {cfg.motion}: {cfg.policy} is not a motion-tracking policy")
        # the pose ramp and hold bring the robot to: the default pose, or a clip's first frame
        self.pose_q = self.clip.first_pose(default_q) if self.clip else default_q

    def enter(self, now: float) -> None:
        """A fresh start: the history, the gait clock, the recurrent state and the last action zeroed."""
        self.builder.reset()
        if self.clock:
            self.clock.reset()
        self.policy.reset()
        self.last_action[:] = 0.0
        self.target_q = self.pose_q.copy()
        self.t_start = now
        if self.clip:
            self.clip.restart()

    def done(self, now: float) -> str | None:
        """--arm --duration, or a clip's last frame played: the reason the policy's run is complete, once it is."""
        if self.clip:
            return f"the clip's {self.clip.frames} frames played" if self.clip.done else None
        d = self.cfg.duration
        return f"--duration {d:g} s of policy done" if self.cfg.arm and d and now - self.t_start >= d else None

    def _take_map(self, now: float, log) -> str | None:
        """The newest rt/heightmap into the observation; the reason to damp when it does not fit or is stale."""
        got = self.maps.take()
        if got is not None:
            msg, t = got
            if log is not None:
                log.heightmap(self.maps.data, time.monotonic_ns())
            why = self.source.take_map(msg)
            if why:
                return why
            self.map_seen = t
        limit = self.cfg.map_timeout_ms
        if self.map_seen is None or (now - self.map_seen) * 1000.0 > limit:
            age = "none received" if self.map_seen is None else f"{(now - self.map_seen) * 1000:.0f} ms old"
            return f"stale height map on rt/heightmap: {age} (> {limit:g} ms)"
        return None

    def step(self, rec: np.ndarray, now: float, log) -> str | None:
        """One policy step on LowState `rec`: the new target_q, or the reason to damp."""
        if self.maps is not None:
            why = self._take_map(now, log)
            if why:
                return why
            self.maps_used += 1
        cmd = self.commands.update(now - self.t_start, wire.read_remote(rec["wireless_remote"]))
        phase = self.clock.sin_cos(cmd[None]) if self.clock else None
        values = self.source.values(rec, cmd, self.last_action, phase)
        frame = -1
        if self.clip:
            values.update(self.clip.terms(rec))
            frame = self.clip.frame
        self.builder.build(values, out=self.policy.input)
        a = self.clip.act(self.policy.input[0]) if self.clip else self.policy.run()[0][0]
        if log is not None:  # the step's observation and action, as the policy saw and gave them, and its frame
            log.policy_step(int(rec["tick"]), self.policy.input[0], a, frame)
        if not np.isfinite(a).all():
            return "the policy's action is not finite"
        self.last_action = a.astype(float)
        if self.clock:
            self.clock.advance()
        q = self.default_q.copy()
        q[self.action_motors] = self.offset + self.scale * np.clip(a, -self.bound, self.bound)  # offset + s clip(a)
        self.target_q = q
        return None
