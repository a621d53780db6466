"""Locked joints: welded into the model at the contract's angles (no degree of freedom), not PD-driven."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest
from support import TEACHER_TOML
from support.onnx_models import linear_policy

from cmr_deploy.core import contract as C
from cmr_deploy.core.errors import CmrError
from cmr_deploy.sim.env import G1Env, build_model
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT
from cmr_deploy.sim.terrain import make_terrain


def twelve_dof(angles: dict[str, float] | None = None) -> C.PolicyContract:
    """The 12 leg joints driven, the other 17 locked (at the teacher's default pose unless given)."""
    c = C.load_toml(TEACHER_TOML)
    legs = c.joint_names[:12]
    locked = {j: float(q) for j, q in zip(c.joint_names[12:], c.default_pos[12:])}
    locked.update(angles or {})
    raw = json.loads(c.to_json())
    for key in ("default_pos", "kp", "kd"):
        raw[key] = raw[key][:12]
    raw.update(joint_names=legs, action_joints=[], obs_joints=[], locked_joints=locked, obs_input="obs")
    if isinstance(raw["action_scale"], list):
        raw["action_scale"] = raw["action_scale"][:12]
    return C.from_dict(raw)


@pytest.mark.parametrize("robot", ["project", "reference"])
def test_locked_joints_are_welded_at_their_angles(robot, request):
    path = DEFAULT_ROBOT if robot == "project" else request.getfixturevalue("reference_g1")
    angles = {"left_shoulder_pitch_joint": 0.4, "right_elbow_joint": -0.3, "waist_yaw_joint": 0.2}
    c12 = twelve_dof(angles)
    full = C.load_toml(TEACHER_TOML)
    m12, notes = build_model(c12, path, make_terrain("flat"))
    m29, _ = build_model(full, path, make_terrain("flat"))
    assert m29.nv - m12.nv == 17 and m12.nu == 12
    assert any("17 joints locked" in n for n in notes)
    assert not any(str(path.parent) in n for n in notes)  # results keep the notes: no folder of this machine
    # the same configuration in both: legs and base equal, the 17 joints of the full model at the angles
    d12, d29 = mujoco.MjData(m12), mujoco.MjData(m29)
    rng = np.random.default_rng(1)
    legs = rng.uniform(-0.3, 0.3, 12)
    base = np.array([0.1, -0.2, 0.8, 0.9, 0.1, 0.2, 0.3]) / [1, 1, 1, *[np.linalg.norm([0.9, 0.1, 0.2, 0.3])] * 4]
    for m, d in ((m12, d12), (m29, d29)):
        d.qpos[:7] = base
        for name, q in zip(full.joint_names, [*legs, *[c12.locked_joints[j] for j in full.joint_names[12:]]]):
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid >= 0:
                d.qpos[m.jnt_qposadr[jid]] = q
        mujoco.mj_kinematics(m, d)
    for b in range(1, m29.nbody):
        name = m29.body(b).name
        b12 = mujoco.mj_name2id(m12, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(d12.xpos[b12], d29.xpos[b], atol=1e-9, err_msg=name)
        np.testing.assert_allclose(np.abs(d12.xquat[b12] @ d29.xquat[b]), 1.0, atol=1e-9, err_msg=name)


def test_a_12_dof_policy_runs_with_17_locked_joints(tmp_path):
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy

    c = twelve_dof()
    pol = OnnxPolicy(linear_policy(tmp_path / "p12.onnx", c))
    res = evaluate(pol, RunConfig(episodes=1, duration=0.5))
    assert res["episodes"][0]["episode_length"] == pytest.approx(0.5)
    assert any("17 joints locked" in n for n in res["notes"])
    env = G1Env(c, make_terrain("flat"))
    assert env.model.nv == 6 + 12


def test_joints_neither_driven_nor_locked_are_an_error():
    c = twelve_dof()
    partial = dataclasses.replace(c, locked_joints=dict(list(c.locked_joints.items())[:10]))
    with pytest.raises(
        CmrError, match="7 joints are neither driven nor locked.*add them to joint_names or locked_joints"
    ):
        build_model(partial, DEFAULT_ROBOT, make_terrain("flat"))


def test_bad_locked_joints_are_one_line_errors():
    c = twelve_dof()
    with pytest.raises(CmrError, match="no joint 'tail_joint' \\(a locked_joints entry"):
        build_model(dataclasses.replace(c, locked_joints={**c.locked_joints, "tail_joint": 0.0}), DEFAULT_ROBOT,
                    make_terrain("flat"))
    raw = json.loads(c.to_json())
    raw["locked_joints"]["waist_yaw_joint"] = float("nan")
    with pytest.raises(CmrError, match="locked_joints.waist_yaw_joint must be finite"):
        C.from_dict(raw)
    raw = json.loads(c.to_json())
    raw["locked_joints"][raw["joint_names"][0]] = 0.0
    with pytest.raises(CmrError, match="both in joint_names and in locked_joints"):
        C.from_dict(raw)


def test_locked_joints_held_by_pd_as_the_robot_holds_them():
    """locked_hold_scale > 0: the locked joints stay hinges, each held at its angle by a PD at the robot's
    hold gains (core.g1, by joint name) x the scale, clamped to the G1's effort limits; kp_scale and
    kd_scale act on them as on driven joints; they start at their angles and hold them standing."""
    from cmr_deploy.core.g1 import HOLD_KD, HOLD_KP, MOTOR_INDEX
    from cmr_deploy.sim.env import EnvConfig
    from cmr_deploy.sim.perturb import Perturbation

    angles = {"left_shoulder_pitch_joint": 0.4, "right_elbow_joint": -0.3, "waist_yaw_joint": 0.2}
    c = twelve_dof(angles)
    p = Perturbation(locked_hold_scale=2.0, kp_scale=0.5, kd_scale=1.5)
    env = G1Env(c, make_terrain("flat"), EnvConfig(perturb=p))
    m, d, r = env.model, env.data, env.robot
    assert m.nv == 6 + 29 and len(r.hold_act) == 17
    assert any("17 locked joints held by PD" in n for n in r.notes)
    names = list(c.locked_joints)
    kp = np.array([2.0 * 0.5 * HOLD_KP[MOTOR_INDEX[j]] for j in names])
    kd = np.array([2.0 * 1.5 * HOLD_KD[MOTOR_INDEX[j]] for j in names])
    ang = np.array([c.locked_joints[j] for j in names])
    np.testing.assert_allclose(d.qpos[r.hold_qpos], ang)
    # tau = kp (angle - q) - kd qdot, clamped to the effort range, on a displaced, moving configuration
    rng = np.random.default_rng(3)
    d.qpos[r.hold_qpos] = ang + rng.uniform(-0.05, 0.05, 17)
    d.qvel[r.hold_dof] = rng.uniform(-1, 1, 17)
    mujoco.mj_forward(m, d)
    want = np.clip(kp * (ang - d.qpos[r.hold_qpos]) - kd * d.qvel[r.hold_dof], *m.actuator_forcerange[r.hold_act].T)
    np.testing.assert_allclose(d.actuator_force[r.hold_act], want, rtol=1e-9, atol=1e-9)
    assert m.actuator_forcerange[r.hold_act[names.index("waist_yaw_joint")], 1] == pytest.approx(88.0)
    # standing 1 s on the legs' default targets: the held joints stay near their angles
    env = G1Env(c, make_terrain("flat"), EnvConfig(perturb=Perturbation(locked_hold_scale=1.0)))
    for _ in range(50):
        env.step(np.zeros((1, 12)) if env.n_actions else np.zeros((1, 0)))
    dev = np.abs(env.qpos[0, env.robot.hold_qpos] - ang)
    assert dev.max() < 0.05 and not env.fallen()[0], dev


def test_locked_hold_scale_is_checked():
    from cmr_deploy.sim.perturb import Perturbation

    for bad in ("-1", "11"):
        with pytest.raises(CmrError, match=f"--perturb locked_hold_scale must be in \\[0, 10\\], found {bad}"):
            Perturbation.parse([f"locked_hold_scale={bad}"])
