"""One G1 environment: model and scene, sensing, observation, actuation and fall checks.

The only simulation path: evaluation (`sim2sim`) and training use it alike. One policy step is
`observe(command)` -> policy -> `step(action)`: the joint targets default + scale * clip(action)
go to the position servos, then `decimation` physics substeps run in MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.contract import PolicyContract
from cmr_deploy.observation import GaitClock, ObservationBuilder
from cmr_deploy.robot import DEFAULT_ROBOT, Robot, load_spec, prepare_spec
from cmr_deploy.sensors import BaseState, read_base, roll_pitch_of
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
    from cmr_deploy.errors import CmrError

    spec = load_spec(robot_path)
    notes = prepare_spec(spec, contract, str(robot_path))
    terrain.add_to(spec)
    try:
        model = spec.compile()
    except Exception as e:
        raise CmrError(f"robot file {robot_path}: does not compile ({str(e).strip().splitlines()[0]})") from None
    return model, notes


class G1Env:
    """A G1 on a terrain, driven through a policy contract."""

    def __init__(self, contract: PolicyContract, terrain: Terrain, cfg: EnvConfig | None = None):
        self.cfg = cfg or EnvConfig()
        self.contract = contract
        self.terrain = terrain
        model, notes = build_model(contract, Path(self.cfg.robot), terrain)
        self.robot = Robot.bind(model, contract, notes)
        self.model, self.data = self.robot.model, self.robot.data
        self.default = np.asarray(contract.default_pos, dtype=float)
        self.default_action_joints = self.default[self.robot.action_sel]
        self.action_scale = np.broadcast_to(np.asarray(contract.action_scale, float), (len(contract.action_joints),))
        clip = contract.action_clip
        self.action_clip = np.inf if clip is None else float(clip)
        self.obs_builder = ObservationBuilder(contract)
        self.clock = GaitClock(contract.phase, contract.control_dt) if contract.phase else None
        self.qadr, self.vadr = self.robot.base_qpos, self.robot.base_dof
        self.n_joints = len(contract.joint_names)
        self.n_actions = len(contract.action_joints)
        self.dt = contract.control_dt
        self.reset()

    # ------------------------------------------------------------------ episode
    def reset(self) -> None:
        """Default pose, standing on the terrain at the origin, zero velocity and last action."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.robot.qpos_idx] = self.default
        d.qpos[self.qadr : self.qadr + 3] = 0.0
        d.qpos[self.qadr + 3 : self.qadr + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(m, d)
        ground = float(self.terrain.height_at(np.zeros(1), np.zeros(1))[0])
        d.qpos[self.qadr + 2] = ground - self.robot.lowest_point() + self.cfg.spawn_clearance
        d.ctrl[self.robot.act_idx] = self.default
        mujoco.mj_forward(m, d)
        self.last_action = np.zeros(self.n_actions)
        self.obs_builder.reset()
        if self.clock:
            self.clock.reset()
        self.base = read_base(d.qpos, d.qvel, self.qadr, self.vadr)

    # ------------------------------------------------------------------ sensing
    def sense(self, command: np.ndarray) -> dict[str, np.ndarray]:
        """Clean physical values of every observation term (frames as in `contract`)."""
        d, b = self.data, self.base
        q = d.qpos[self.robot.qpos_idx] - self.default
        qd = d.qvel[self.robot.dof_idx]
        sel = self.robot.obs_sel
        values = {
            "command": command,
            "command_lin_vel": command[:2],
            "command_ang_vel": command[2:3],
            "base_lin_vel": b.lin_vel_body,
            "base_ang_vel": b.ang_vel_body,
            "projected_gravity": b.projected_gravity,
            "dof_pos": q[sel],
            "dof_vel": qd[sel],
            "last_action": self.last_action,
        }
        if self.clock:
            phase = self.clock.observe(command)
            values["sin_phase"] = np.sin(phase)
            values["cos_phase"] = np.cos(phase)
        return values

    def observe(self, command: np.ndarray) -> np.ndarray:
        """The policy input for this step."""
        return self.obs_builder.build(self.sense(command))

    # ------------------------------------------------------------------ acting
    def step(self, action: np.ndarray) -> None:
        """Apply one policy action and advance physics by one control period."""
        a = np.clip(action, -self.action_clip, self.action_clip)
        target = self.default_action_joints + self.action_scale * a
        self.data.ctrl[self.robot.act_idx[self.robot.action_sel]] = target
        mujoco.mj_step(self.model, self.data, nstep=self.contract.decimation)
        self.last_action = np.array(action, dtype=float)
        if self.clock:
            self.clock.advance()
        self.base = read_base(self.data.qpos, self.data.qvel, self.qadr, self.vadr)

    @property
    def joint_torque(self) -> np.ndarray:
        """Actuator torque (N m) per driven joint, contract.joint_names order."""
        return self.data.actuator_force[self.robot.act_idx]

    @property
    def joint_vel(self) -> np.ndarray:
        return self.data.qvel[self.robot.dof_idx]

    def fallen(self) -> bool:
        """Pelvis below fall_height above the terrain, or roll/pitch beyond fall_tilt."""
        b: BaseState = self.base
        ground = float(self.terrain.height_at(b.pos[:1], b.pos[1:2])[0])
        roll, pitch = roll_pitch_of(b.rot)
        return bool(
            b.pos[2] - ground < self.cfg.fall_height
            or abs(roll) > self.cfg.fall_tilt
            or abs(pitch) > self.cfg.fall_tilt
        )
