"""G1 environments: model and scene, sensing, observation, actuation and fall checks, batched.

The only simulation path: evaluation (`sim2sim`) and training use it alike. `G1Env` holds n G1
instances on one terrain: one MjModel, n MjData, each stepped by MuJoCo's own C code; everything
between physics steps (state, sensing, noise, observation, fall checks) is numpy over the instance
axis. A single episode is the n = 1 case. One policy step is `observe(commands)` -> policy ->
`step(actions)`: the joint targets default + scale * clip(action) go to the position servos, then
`decimation` physics substeps run.

An instance's numbers depend on its own inputs and random streams only, not on n or its slot: the
per-instance work is elementwise numpy (no BLAS reductions over the batch), so a batched run
reproduces the same episodes one at a time (tests/evaluate/test_batch.py).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.policy.observation import GaitClock, ObservationBuilder, height_map_values
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT, Robot, load_spec, prepare_spec
from cmr_deploy.sim.noise import NoiseConfig, ObservationNoise
from cmr_deploy.sim.perturb import Perturbation, apply_to_model, episode_biases, latency_split
from cmr_deploy.sim.sensors import BaseState, HeightScanner, roll_pitch_of, yaw_of
from cmr_deploy.sim.terrain import Terrain


@dataclass
class EnvConfig:
    """Scene and termination settings."""

    robot: Path = DEFAULT_ROBOT
    fall_height: float = 0.4  # m: pelvis above the terrain below it
    fall_tilt: float = 1.0  # rad: |roll| or |pitch| beyond this is a fall
    spawn_clearance: float = 0.002  # m between the lowest geom and the ground at reset
    perturb: Perturbation = Perturbation()  # the reality-gap axes (neutral: none)
    hang_m: float = 0.0  # > 0: the base welded to the world this far above its position in the robot file


def build_model(
    contract: PolicyContract, robot_path: Path, terrain: Terrain, hold_scale: float = 0.0, hang_m: float = 0.0
) -> tuple[mujoco.MjModel, list[str]]:
    """Compile robot file + contract actuators + terrain into one MjModel (locked joints welded, or held
    by PD at the robot's gains x `hold_scale` when > 0; with hang_m > 0 the floating base welded to the
    world hang_m above its position in the file: a robot on a rigid stand, feet free)."""
    spec = load_spec(robot_path)
    notes = prepare_spec(spec, contract, str(robot_path), hold_scale)
    if hang_m > 0:
        base = next(j.parent for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE)
        base.pos[2] += hang_m  # the weld holds the base at its pose in qpos0
        spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=base.name,
                          solref=[0.004, 1.0], solimp=[0.9999, 0.9999, 0.001, 0.5, 2.0])
    terrain.add_to(spec)
    try:
        model = spec.compile()
    except Exception as e:
        raise CmrError(f"robot file {robot_path}: does not compile ({one_line(e)})") from None
    return model, notes


def fast_index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice when the indices are consecutive and ascending (cheaper than fancy indexing), else them."""
    idx = np.asarray(idx)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


class G1Env:
    """n G1 instances on one terrain, driven through one policy contract.

    State arrays (`qpos`, `qvel`, `tau`, `base`) are copies of the n MjData, refreshed by `reset`
    and `step`; per-instance values below are (n, ...) arrays, joints in contract.joint_names order.
    """

    def __init__(
        self,
        contract: PolicyContract,
        terrain: Terrain,
        cfg: EnvConfig | None = None,
        noise: NoiseConfig | None = None,
        n: int = 1,
    ):
        if n < 1:
            raise CmrError(f"environment batch must be >= 1, found {n}")
        self.cfg = cfg or EnvConfig()
        self.contract = contract
        self.terrain = terrain
        self.n = n
        self.noise = ObservationNoise(noise) if noise is not None else None
        self._draws: int | None = None  # uniform numbers per instance and step (set on the first noisy perceive)
        hm = contract.height_map
        self.scanner = HeightScanner(hm.rows, hm.cols, hm.spacing) if hm is not None else None
        self.scan_clean = self.scan_noisy = None
        self._build_model()
        self._reality_gap()
        self.datas = [self.robot.data] + [mujoco.MjData(self.model) for _ in range(n - 1)]
        self._views = [(d, d.ctrl) for d in self.datas]  # fetched once: an attribute access builds a new view
        self.default = self.robot.default
        self.ctrl_rest = self.robot.rest_ctrl()
        self.obs_builder = ObservationBuilder(contract, n)
        self.clock = GaitClock(contract.phase, contract.control_dt, n) if contract.phase else None
        self.qadr, self.vadr = self.robot.base_qpos, self.robot.base_dof
        self._quat = slice(self.qadr + 3, self.qadr + 7)  # the base quaternion (w, x, y, z) in qpos
        self.n_joints = len(contract.joint_names)
        self.n_actions = len(contract.action_joints)
        self.dt = contract.control_dt
        self.decimation = contract.decimation
        self._indices()
        self._state_arrays()
        for i in range(n):
            self.reset(i)

    def _build_model(self) -> None:
        """The scene compiled (robot, terrain, gantry), the robot bound by name, the model-level axes of
        the perturbation applied."""
        p = self.perturb = self.cfg.perturb
        model, notes = build_model(self.contract, Path(self.cfg.robot), self.terrain, p.locked_hold_scale,
                                   self.cfg.hang_m)
        r = self.robot = Robot.bind(model, self.contract, notes)
        self.model = r.model
        if not p.neutral:  # the motors' axes act on held joints as on driven ones
            apply_to_model(p, model, np.r_[r.act_idx, r.hold_act], np.r_[r.dof_idx, r.hold_dof])

    def _reality_gap(self) -> None:
        """The perturbation's state between steps: delayed actions and observations, IMU biases, pushes."""
        p, c, n = self.perturb, self.contract, self.n
        self._lat_q, self._lat_r = latency_split(p, c.sim_dt, c.decimation)
        self._latent = bool(self._lat_q or self._lat_r)
        self._ahist = np.zeros((n, self._lat_q + 2, len(c.action_joints)))  # newest first
        self._gyro_bias = np.zeros((n, 3))
        self._att_bias = np.tile(np.eye(3), (n, 1, 1))  # the IMU's attitude error (pelvis frame)
        self._biased = p.gyro_bias_rad_s > 0 or p.orientation_bias_rad > 0
        self._push_every = max(1, int(round(p.push_interval_s / c.control_dt))) if p.push_mps > 0 else 0
        self._push_k = np.zeros(n, dtype=np.int64)
        self._obs_delay = int(round(p.obs_delay_ms / 1000.0 / c.control_dt))  # policy steps
        self._obs_hist: deque = deque()
        self._obs_fresh = np.ones(n, dtype=bool)
        self._push_rng: list[np.random.Generator] = [np.random.default_rng(i) for i in range(n)]

    def _indices(self) -> None:
        """The robot's joints, dofs and actuators as slices where consecutive; the joints' ranges; the
        observation terms the contract needs."""
        r, c, model = self.robot, self.contract, self.model
        self._qpos = fast_index(r.qpos_idx)
        self._dof = fast_index(r.dof_idx)
        self._act = fast_index(r.act_idx)
        self._act_action = fast_index(r.act_idx[r.action_sel])
        self._obs_sel = fast_index(r.obs_sel)
        jn = len(c.joint_names)
        self._obs_all = isinstance(self._obs_sel, slice) and self._obs_sel == slice(0, jn)  # every joint, in order
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in c.joint_names]
        limited = model.jnt_limited[jids].astype(bool)
        rng = model.jnt_range[jids]
        self._q_lo = np.where(limited, rng[:, 0], -np.inf)  # rad, per joint_names
        self._q_hi = np.where(limited, rng[:, 1], np.inf)
        hist_terms = c.history.terms if c.history else []
        self._needed = {t.name for t in c.terms} | {t.name for t in hist_terms}

    def _state_arrays(self) -> None:
        """The state's (n, ...) copies and, per instance, the views that refresh them from its MjData."""
        n, jn, model = self.n, self.n_joints, self.model
        self.qpos = np.zeros((n, model.nq))
        self.qvel = np.zeros((n, model.nv))
        self.tau = np.zeros((n, jn))  # actuator force (N m) per joint_names
        self.last_action = np.zeros((n, self.n_actions))
        q, v = self.qadr, self.vadr
        rot = np.zeros((n, 3, 3))
        self._rot9 = rot.reshape(n, 9)
        # views of the state arrays: current after every reset and step
        self.base = BaseState(self.qpos[:, q : q + 3], rot, self.qvel[:, v : v + 3], self.qvel[:, v + 3 : v + 6])
        # per instance, as views made once: its MjData's state arrays and its rows of the copies
        self._rows = [
            (
                d.qpos,
                d.qvel,
                d.actuator_force,
                self.qpos[i],
                self.qvel[i],
                self.tau[i],
                self._rot9[i],
                self.qpos[i, self._quat],
            )
            for i, d in enumerate(self.datas)
        ]

    @property
    def data(self) -> mujoco.MjData:
        """The first instance's MjData (the single-episode path's, and the recorder's)."""
        return self.datas[0]

    # ------------------------------------------------------------------ episode
    def reset(self, i: int = 0, heading: float = 0.0, joint_offsets: np.ndarray | None = None) -> None:
        """Instance `i` standing on the terrain at the origin, pelvis yawed by `heading` (rad, about
        world z), joints at the default pose plus `joint_offsets` (rad, per joint_names; clipped to
        the joint ranges), zero velocity and last action."""
        m, d = self.model, self.datas[i]
        mujoco.mj_resetData(m, d)
        q = self.default if joint_offsets is None else np.clip(self.default + joint_offsets, self._q_lo, self._q_hi)
        d.qpos[self._qpos] = q
        d.qpos[self.robot.hold_qpos] = self.robot.hold_angle  # locked joints held by PD start at their angle
        d.qpos[self.qadr : self.qadr + 3] = 0.0
        d.qpos[self.qadr + 3 : self.qadr + 7] = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))  # w x y z
        mujoco.mj_kinematics(m, d)
        ground = self.terrain.height_at_point(0.0, 0.0)
        d.qpos[self.qadr + 2] = ground - self.robot.lowest_point(d) + self.cfg.spawn_clearance
        if self.cfg.hang_m > 0:  # where the weld holds it
            d.qpos[self.qadr : self.qadr + 7] = m.qpos0[self.qadr : self.qadr + 7]
        d.ctrl[self._act] = self.ctrl_rest
        mujoco.mj_forward(m, d)
        self.last_action[i] = 0.0
        self._ahist[i] = 0.0
        self._push_k[i] = 0
        self._obs_fresh[i] = True
        self.obs_builder.reset(i)
        if self.clock:
            self.clock.reset(i)
        self._gather(i)

    def perturb_episode(self, i: int, rng: np.random.Generator) -> None:
        """Instance i's episode draws of the perturbation (IMU biases, the pushes' phase and directions)."""
        p = self.perturb
        if self._biased:
            self._gyro_bias[i], self._att_bias[i] = episode_biases(p, rng)
        if self._push_every:
            self._push_k[i] = -int(rng.integers(self._push_every))  # the first push at a drawn phase
            self._push_rng[i] = rng

    def _gather(self, i: int) -> None:
        """Copy instance i's MuJoCo state into the state arrays (base rotation from its quaternion)."""
        qpos, qvel, force, q, v, tau, rot9, quat = self._rows[i]
        q[:] = qpos
        v[:] = qvel
        tau[:] = force[self._act]
        mujoco.mju_quat2Mat(rot9, quat)

    # ------------------------------------------------------------------ sensing
    def sense(self, command: np.ndarray) -> dict[str, np.ndarray]:
        """Clean physical values of every observation term, (n, d) each (frames as in `contract`);
        `command` (n, 3): vx, vy (m/s, heading frame), yaw rate (rad/s)."""
        b, need = self.base, self._needed
        values = {
            "command": command,
            "command_lin_vel": command[:, :2],
            "command_ang_vel": command[:, 2:3],
            "last_action": self.last_action,
            "base_ang_vel": b.ang_vel_body,
        }
        if self._biased:  # the IMU's gyro bias and attitude error: g' = R_err^T g
            values["base_ang_vel"] = b.ang_vel_body + self._gyro_bias
        if "base_lin_vel" in need:
            values["base_lin_vel"] = b.lin_vel_body
        if "projected_gravity" in need:
            g = b.projected_gravity
            values["projected_gravity"] = np.einsum("nji,nj->ni", self._att_bias, g) if self._biased else g
        if "dof_pos" in need:
            q = self.qpos[:, self._qpos] - self.default
            values["dof_pos"] = q if self._obs_all else q[:, self._obs_sel]
        if "dof_vel" in need:
            v = self.qvel[:, self._dof]
            values["dof_vel"] = v if self._obs_all else v[:, self._obs_sel]
        if self.clock:
            values["sin_phase"], values["cos_phase"] = self.clock.sin_cos(command)
        if self.scanner is not None:  # terrain heights (m, world z) under the egocentric grids
            values["height_scan"] = self.scanner.scan(self.terrain, b)
        if self._obs_delay:
            return self._delayed(values)
        return values

    def _delayed(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The sensed values of obs_delay policy steps ago (the command and last action are the policy's
        own, never late); an instance that just restarted sees its current values in every slot."""
        late = ("command", "command_lin_vel", "command_ang_vel", "last_action")
        frame = {k: np.array(v, copy=True) for k, v in values.items() if k not in late}
        hist = self._obs_hist
        hist.append(frame)
        fresh = self._obs_fresh
        if fresh.any():
            for old in hist:
                for k, v in old.items():
                    v[fresh] = frame[k][fresh]
            fresh[:] = False
        while len(hist) > self._obs_delay + 1:
            hist.popleft()
        return {**values, **hist[0]}

    def imu_rot(self) -> np.ndarray:
        """(n, 3, 3) the pelvis's rotation (body -> world) as its IMU reads it: R R_err with the episode's
        attitude error (`perturb_episode`), the one projected_gravity is seen through."""
        return self.base.rot @ self._att_bias if self._biased else self.base.rot

    def perceive(self, values: dict[str, np.ndarray], rngs: list[np.random.Generator] | None) -> dict[str, np.ndarray]:
        """A noisy copy of `values` (instance i's noise drawn from rngs[i]; none without rngs), with
        the height map. The clean and noisy terrain scans of the last call are kept in `scan_clean` /
        `scan_noisy` (n, rows, cols)."""
        noisy = self.noise is not None and rngs is not None
        if not noisy and self.scanner is None:
            return values
        out = dict(values)
        if noisy:
            if self._draws is None:  # the terms present never change: size the draw once
                dims = {k: v.shape[-1] for k, v in values.items() if k != "height_scan"}
                cells = values["height_scan"][0].size if self.scanner is not None else 0
                self._draws = self.noise.draw_size(dims, cells)
            u = self.noise.draw(rngs, self._draws)
            used = self.noise.proprio(out, u)
        if self.scanner is not None:
            self.scan_clean = values["height_scan"]
            self.scan_noisy = self.noise.heights(self.scan_clean, u[:, used:]) if noisy else self.scan_clean
            rel = self.base.pos[:, 2:3] - self.scan_noisy.reshape(self.n, -1)  # pelvis z - terrain z (m)
            out["height_map"] = height_map_values(rel, self.contract.height_map, out=rel)
        return out

    def observe(
        self, command: np.ndarray, rngs: list[np.random.Generator] | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The (n, D) policy inputs for this step: sensors -> noise (from `rngs`) -> observation,
        written into `out` (the policy's input buffer) when given."""
        return self.obs_builder.build(self.perceive(self.sense(command), rngs), out)

    # ------------------------------------------------------------------ acting
    def step(self, action: np.ndarray, active: np.ndarray | None = None) -> None:
        """Apply (n, A) policy actions and advance physics by one control period; with `active` (an
        (n,) mask), only those instances move (the others keep their state)."""
        m, sel, nstep, views, gather = self.model, self._act_action, self.decimation, self._views, self._gather
        every = active is None or bool(active.all())
        if self._latent:  # newest first: the action the motors see this step is q steps old
            self._ahist[:, 1:] = self._ahist[:, :-1]
            self._ahist[:, 0] = action
        q, r = self._lat_q, self._lat_r
        for i in range(self.n) if every else np.flatnonzero(active).tolist():
            d, ctrl = views[i]
            if not self._latent:
                ctrl[sel] = action[i]  # the actuators form default + scale * clip(a)
                mujoco.mj_step(m, d, nstep=nstep)
            else:  # latency q decimation + r substeps: action t-q-1 for r substeps, then action t-q
                if r:
                    ctrl[sel] = self._ahist[i, q + 1]
                    mujoco.mj_step(m, d, nstep=r)
                ctrl[sel] = self._ahist[i, q]
                mujoco.mj_step(m, d, nstep=nstep - r)
            if self._push_every:
                self.push(i, d)
            gather(i)
        if every:
            self.last_action[:] = action
        else:
            self.last_action[active] = action[active]
        if self.clock:
            self.clock.advance(None if every else active)

    def push(self, i: int, d: mujoco.MjData) -> None:
        """Every push_interval_s: the base's planar velocity + push_mps in a drawn direction (world frame)."""
        self._push_k[i] += 1
        if self._push_k[i] > 0 and self._push_k[i] % self._push_every == 0:
            a = self._push_rng[i].uniform(0.0, 2 * math.pi)
            d.qvel[self.vadr : self.vadr + 2] += self.perturb.push_mps * np.array([math.cos(a), math.sin(a)])

    def joint_targets(self) -> np.ndarray:
        """(n, J) PD targets (rad) of every driven joint, contract.joint_names order: default + scale *
        clip(action) for action joints, the held default for the others."""
        return np.stack([self.robot.targets(d.ctrl[self._act]) for d in self.datas])

    @property
    def joint_torque(self) -> np.ndarray:
        """(n, J) actuator torque (N m) per driven joint, contract.joint_names order."""
        return self.tau

    @property
    def base_qpos(self) -> np.ndarray:
        """(n, 7) free-joint qpos of the base: position (m, world) and quaternion (w, x, y, z)."""
        return self.qpos[:, self.qadr : self.qadr + 7]

    @property
    def base_qvel(self) -> np.ndarray:
        """(n, 6) free-joint qvel of the base: linear velocity (world frame), angular velocity (body frame)."""
        return self.qvel[:, self.vadr : self.vadr + 6]

    @property
    def joint_vel(self) -> np.ndarray:
        """(n, J) joint velocities (rad/s)."""
        return self.qvel[:, self._dof]

    def heading(self) -> np.ndarray:
        """(n,) yaw of the pelvis (rad, about world z, 0 along +x)."""
        return yaw_of(self.base.rot)

    def fallen(self) -> np.ndarray:
        """(n,) pelvis below fall_height above the terrain, or roll/pitch beyond fall_tilt."""
        b = self.base
        low = b.pos[:, 2] - self.terrain.height_at(b.pos[:, 0], b.pos[:, 1]) < self.cfg.fall_height
        roll, pitch = roll_pitch_of(b.rot)
        return low | (np.maximum(np.abs(roll), np.abs(pitch)) > self.cfg.fall_tilt)
