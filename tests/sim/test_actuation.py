"""Actuation: the actuators form the PD target from the raw action (default + scale * clip(a)),
held joints servo to their default; checked against the formula on the torques MuJoCo computes."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from support import TEACHER_TOML

from cmr_deploy.core import contract as C
from cmr_deploy.sim.env import G1Env
from cmr_deploy.sim.terrain import make_terrain


def legs_only_contract() -> C.PolicyContract:
    """The teacher's joints, but the policy drives the 12 leg joints only, scale per joint, clip 0.5."""
    c = C.load_toml(TEACHER_TOML)
    legs = c.joint_names[:12]
    return dataclasses.replace(
        c,
        action_joints=legs,
        action_scale=list(np.linspace(0.1, 0.4, 12)),
        action_clip=0.5,
        terms=[t for t in c.terms if t.name != "last_action"] + [C.Term(name="last_action")],
    )


def test_torque_is_pd_on_default_plus_scaled_clipped_action():
    c = legs_only_contract()
    env = G1Env(c, make_terrain("flat"))
    m, d, r = env.model, env.data, env.robot
    rng = np.random.default_rng(0)
    d.qpos[r.qpos_idx] = np.asarray(c.default_pos) + rng.uniform(-0.05, 0.05, len(c.joint_names))
    d.qvel[r.dof_idx] = rng.uniform(-0.5, 0.5, len(c.joint_names))
    action = rng.uniform(-1.0, 1.0, 12).astype(np.float32)  # some beyond the clip of 0.5
    d.ctrl[env._act_action] = action
    mujoco.mj_forward(m, d)
    target = np.asarray(c.default_pos, float).copy()  # held joints: their default
    target[:12] += np.asarray(c.action_scale) * np.clip(action, -0.5, 0.5)
    kp, kd = np.asarray(c.kp), np.asarray(c.kd)
    tau = kp * (target - d.qpos[r.qpos_idx]) - kd * d.qvel[r.dof_idx]
    lo, hi = m.actuator_forcerange[r.act_idx].T
    limited = m.actuator_forcelimited[r.act_idx].astype(bool)
    tau = np.where(limited, np.clip(tau, lo, hi), tau)
    np.testing.assert_allclose(d.actuator_force[r.act_idx], tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(env.joint_targets()[0], target, rtol=0, atol=1e-12)


def test_reset_holds_the_default_pose():
    env = G1Env(legs_only_contract(), make_terrain("flat"))
    np.testing.assert_allclose(env.joint_targets()[0], env.default, atol=1e-12)
    mujoco.mj_forward(env.model, env.data)
    f = env.data.actuator_force[env.robot.act_idx]
    assert np.all(np.abs(f) < 1e-6 + 1e-9 * np.abs(env.default).max())  # at the default pose, at rest


def test_joint_observations_follow_the_contracts_obs_joint_order():
    """dof_pos / dof_vel come in obs_joints order, bound by name (here reversed)."""
    c = C.load_toml(TEACHER_TOML)
    rev = dataclasses.replace(c, obs_joints=list(reversed(c.joint_names)))
    env = G1Env(rev, make_terrain("flat"))
    r, d = env.robot, env.data
    d.qpos[r.qpos_idx] = np.asarray(c.default_pos) + np.linspace(-0.1, 0.1, len(c.joint_names))
    d.qvel[r.dof_idx] = np.linspace(-1.0, 1.0, len(c.joint_names))
    env._gather(0)  # the env's state arrays from MuJoCo's (as reset and step do)
    values = {k: v[0] for k, v in env.sense(np.zeros((1, 3))).items()}
    np.testing.assert_allclose(values["dof_pos"], np.linspace(-0.1, 0.1, len(c.joint_names))[::-1], atol=1e-12)
    np.testing.assert_allclose(values["dof_vel"], np.linspace(-1.0, 1.0, len(c.joint_names))[::-1], atol=1e-12)
