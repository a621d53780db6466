"""One G1 environment: model and scene, sensing, observation, actuation and fall checks.

The only simulation path: evaluation (`sim2sim`) and training use it alike. One policy step is
`observe(command)` -> policy -> `step(action)`: the joint targets default + scale * clip(action)
go to the position servos, then `decimation` physics substeps run in MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.contract import PolicyContract
from cmr_deploy.errors import CmrError, one_line
from cmr_deploy.noise import NoiseConfig, ObservationNoise
from cmr_deploy.observation import GaitClock, ObservationBuilder
from cmr_deploy.robot import DEFAULT_ROBOT, Robot, load_spec, prepare_spec
from cmr_deploy.sensors import BaseState, HeightScanner, read_base, roll_pitch_of, yaw_of
from cmr_deploy.terrain import Terrain


@dataclass
class EnvConfig:
    """Scene and termination settings."""

    robot: Path = DEFAULT_ROBOT
    fall_height: float = 0.4  # m: pelvis above the terrain below it
    fall_tilt: float = 1.0  # rad: |roll| or |pitch| beyond this is a fall
    spawn_clearance: float = 0.002  # m between the lowest geom and the ground at reset


def build_model(contract: PolicyContract, robot_path: Path, terrain: Terrain) -> tuple[mujoco.MjModel, list[str]]:
    """Compile robot file + contract actuators + terrain into one MjModel."""
    spec = load_spec(robot_path)
    notes = prepare_spec(spec, contract, str(robot_path))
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
    """A G1 on a terrain, driven through a policy contract."""

    def __init__(
        self, contract: PolicyContract, terrain: Terrain, cfg: EnvConfig | None = None, noise: NoiseConfig | None = None
    ):
        self.cfg = cfg or EnvConfig()
        self.contract = contract
        self.terrain = terrain
        self.noise = ObservationNoise(noise) if noise is not None else None
        hm = contract.height_map
        self.scanner = HeightScanner(hm.rows, hm.cols, hm.spacing) if hm is not None else None
        self.scan_clean = self.scan_noisy = None
        model, notes = build_model(contract, Path(self.cfg.robot), terrain)
        self.robot = Robot.bind(model, contract, notes)
        self.model, self.data = self.robot.model, self.robot.data
        self.default = self.robot.default
        self.ctrl_rest = self.robot.rest_ctrl()
        self.obs_builder = ObservationBuilder(contract)
        self.clock = GaitClock(contract.phase, contract.control_dt) if contract.phase else None
        self.qadr, self.vadr = self.robot.base_qpos, self.robot.base_dof
        self.n_joints = len(contract.joint_names)
        self.n_actions = len(contract.action_joints)
        self.dt = contract.control_dt
        self.decimation = contract.decimation
        r = self.robot
        self._qpos = fast_index(r.qpos_idx)
        self._dof = fast_index(r.dof_idx)
        self._act = fast_index(r.act_idx)
        self._act_action = fast_index(r.act_idx[r.action_sel])
        self._obs_sel = fast_index(r.obs_sel)
        n = len(contract.joint_names)
        self._obs_all = isinstance(self._obs_sel, slice) and self._obs_sel == slice(0, n)  # every joint, in order
        jids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in contract.joint_names]
        limited = self.model.jnt_limited[jids].astype(bool)
        rng = self.model.jnt_range[jids]
        self._q_lo = np.where(limited, rng[:, 0], -np.inf)  # rad, per joint_names
        self._q_hi = np.where(limited, rng[:, 1], np.inf)
        hist_terms = contract.history.terms if contract.history else []
        self._needed = {t.name for t in contract.terms} | {t.name for t in hist_terms}
        self.reset()

    # ------------------------------------------------------------------ episode
    def reset(self, heading: float = 0.0, joint_offsets: np.ndarray | None = None) -> None:
        """Standing on the terrain at the origin, pelvis yawed by `heading` (rad, about world z), joints
        at the default pose plus `joint_offsets` (rad, per joint_names; clipped to the joint ranges),
        zero velocity and last action."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q = self.default if joint_offsets is None else np.clip(self.default + joint_offsets, self._q_lo, self._q_hi)
        d.qpos[self._qpos] = q
        d.qpos[self.qadr : self.qadr + 3] = 0.0
        d.qpos[self.qadr + 3 : self.qadr + 7] = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))  # w x y z
        mujoco.mj_kinematics(m, d)
        ground = self.terrain.height_at_point(0.0, 0.0)
        d.qpos[self.qadr + 2] = ground - self.robot.lowest_point() + self.cfg.spawn_clearance
        d.ctrl[self._act] = self.ctrl_rest
        mujoco.mj_forward(m, d)
        self.last_action = np.zeros(self.n_actions)
        self.obs_builder.reset()
        if self.clock:
            self.clock.reset()
        self.base = read_base(d.qpos, d.qvel, self.qadr, self.vadr)  # updated in place by step()

    # ------------------------------------------------------------------ sensing
    def sense(self, command: np.ndarray) -> dict[str, np.ndarray]:
        """Clean physical values of every observation term (frames as in `contract`)."""
        d, b, need = self.data, self.base, self._needed
        values = {
            "command": command,
            "command_lin_vel": command[:2],
            "command_ang_vel": command[2:3],
            "last_action": self.last_action,
            "base_ang_vel": b.ang_vel_body,
        }
        if "base_lin_vel" in need:
            values["base_lin_vel"] = b.lin_vel_body
        if "projected_gravity" in need:
            values["projected_gravity"] = b.projected_gravity
        if "dof_pos" in need:
            q = d.qpos[self._qpos] - self.default
            values["dof_pos"] = q if self._obs_all else q[self._obs_sel]
        if "dof_vel" in need:
            v = d.qvel[self._dof]
            values["dof_vel"] = v if self._obs_all else v[self._obs_sel]
        if self.clock:
            values["sin_phase"], values["cos_phase"] = self.clock.sin_cos(command)
        if self.scanner is not None:  # terrain heights (m, world z) under the egocentric grid
            values["height_scan"] = self.scanner.scan(self.terrain, self.base)
        return values

    def perceive(self, values: dict[str, np.ndarray], rng: np.random.Generator | None) -> dict[str, np.ndarray]:
        """A noisy copy of `values` (noise drawn from `rng`; none without it), with the height map.

        The clean and noisy terrain scans of the last call are kept in `scan_clean` / `scan_noisy`.
        """
        noisy = self.noise is not None and rng is not None
        if not noisy and self.scanner is None:
            return values
        out = dict(values)
        if noisy:
            self.noise.proprio(out, rng)
        if self.scanner is not None:
            self.scan_clean = values["height_scan"]
            self.scan_noisy = self.noise.heights(self.scan_clean, rng) if noisy else self.scan_clean
            hm = self.contract.height_map
            # height map value = pelvis height - terrain height - offset, clipped (m)
            rel = self.base.pos[2] - self.scan_noisy.ravel() - hm.offset
            out["height_map"] = np.clip(rel, hm.clip[0], hm.clip[1])
        return out

    def observe(
        self, command: np.ndarray, rng: np.random.Generator | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """The policy input for this step: sensors -> noise (drawn from `rng`) -> observation,
        written into `out` (the policy's input buffer) when given."""
        return self.obs_builder.build(self.perceive(self.sense(command), rng), out)

    # ------------------------------------------------------------------ acting
    def step(self, action: np.ndarray) -> None:
        """Apply one policy action and advance physics by one control period."""
        self.data.ctrl[self._act_action] = action  # the actuators form default + scale * clip(a)
        mujoco.mj_step(self.model, self.data, nstep=self.decimation)
        self.last_action[:] = action
        if self.clock:
            self.clock.advance()
        read_base(self.data.qpos, self.data.qvel, self.qadr, self.vadr, out=self.base)

    def joint_targets(self) -> np.ndarray:
        """PD targets (rad) of every driven joint, contract.joint_names order: default + scale *
        clip(action) for action joints, the held default for the others."""
        return self.robot.targets(self.data.ctrl[self._act])

    @property
    def joint_torque(self) -> np.ndarray:
        """Actuator torque (N m) per driven joint, contract.joint_names order."""
        return self.data.actuator_force[self._act]

    @property
    def base_qpos(self) -> np.ndarray:
        """Free-joint qpos of the base: position (m, world) and quaternion (w, x, y, z)."""
        return self.data.qpos[self.qadr : self.qadr + 7]

    @property
    def base_qvel(self) -> np.ndarray:
        """Free-joint qvel of the base: linear velocity (world frame), angular velocity (body frame)."""
        return self.data.qvel[self.vadr : self.vadr + 6]

    @property
    def joint_vel(self) -> np.ndarray:
        return self.data.qvel[self._dof]

    def record_sources(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """(base_qpos, base_qvel, joint_torque, joint_vel) as views of MuJoCo's buffers that stay
        current for the whole episode, when every joint index is a slice; None otherwise (then the
        properties give copies and must be read each step)."""
        if not all(isinstance(i, slice) for i in (self._act, self._dof)):
            return None
        return self.base_qpos, self.base_qvel, self.joint_torque, self.joint_vel

    def heading(self) -> float:
        """Yaw of the pelvis (rad, about world z, 0 along +x)."""
        return yaw_of(self.base.rot)

    def fallen(self) -> bool:
        """Pelvis below fall_height above the terrain, or roll/pitch beyond fall_tilt."""
        b: BaseState = self.base
        x, y, z = b.pos.tolist()
        if z - self.terrain.height_at_point(x, y) < self.cfg.fall_height:
            return True
        roll, pitch = roll_pitch_of(b.rot)
        return max(abs(roll), abs(pitch)) > self.cfg.fall_tilt
