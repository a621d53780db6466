"""The reality-gap axes inside the one environment: latency is the same trajectory with the actions
delayed, scales reach the model, draws are seeded (bit-identical on rerun), bad values are one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support import ROOT
from support.helpers import assert_refused, contract_for_tests, invoke
from support.onnx_models import linear_policy

from cmr_deploy.cli.sim2sim import main as sim2sim
from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig, G1Env
from cmr_deploy.sim.perturb import Perturbation
from cmr_deploy.sim.terrain import make_terrain

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


def _rollout(perturb: Perturbation, actions: np.ndarray) -> np.ndarray:
    env = G1Env(contract_for_tests(), make_terrain("flat"), EnvConfig(perturb=perturb))
    out = []
    for a in actions:
        env.step(a[None])
        out.append(env.qpos[0].copy())
    return np.array(out)


@pytest.mark.parametrize("ms, shift", [(20.0, 1), (40.0, 2)])
def test_latency_of_whole_steps_is_the_actions_delayed(ms, shift):
    """20 ms at 50 Hz (4 substeps of 5 ms): the motors see action t-1; the same trajectory as the
    unperturbed environment given the actions one step late (zeros first)."""
    rng = np.random.default_rng(0)
    a = rng.uniform(-0.3, 0.3, (12, 29))
    late = np.concatenate([np.zeros((shift, 29)), a[:-shift]])
    np.testing.assert_array_equal(_rollout(Perturbation(action_latency_ms=ms), a), _rollout(Perturbation(), late))


def test_latency_within_a_step_splits_its_substeps():
    a = np.random.default_rng(1).uniform(-0.3, 0.3, (6, 29))
    ten = _rollout(Perturbation(action_latency_ms=10.0), a)  # 2 of 4 substeps with the previous action
    assert not np.array_equal(ten, _rollout(Perturbation(), a))
    assert not np.array_equal(ten, _rollout(Perturbation(action_latency_ms=20.0), a))


def test_model_axes_reach_the_model():
    c = contract_for_tests()
    base = G1Env(c, make_terrain("flat"))
    p = Perturbation(kp_scale=0.5, kd_scale=2.0, effort_scale=0.8, damping_scale=3.0, foot_friction=0.4,
                     added_mass_kg=5.0, com_offset_x_m=0.02)
    env = G1Env(c, make_terrain("flat"), EnvConfig(perturb=p))
    act = env.robot.act_idx
    np.testing.assert_allclose(env.model.actuator_biasprm[act, 1], 0.5 * base.model.actuator_biasprm[act, 1])
    np.testing.assert_allclose(env.model.actuator_biasprm[act, 2], 2.0 * base.model.actuator_biasprm[act, 2])
    np.testing.assert_allclose(env.model.actuator_forcerange[act], 0.8 * base.model.actuator_forcerange[act])
    torso = env.model.body("torso_link").id
    assert env.model.body_mass[torso] == pytest.approx(base.model.body_mass[torso] + 5.0)
    assert np.all(env.model.geom_friction[:, 0] == 0.4)


def test_absolute_joint_damping_and_friction_reach_the_driven_joints():
    """The project's G1 has no joint damping or friction loss (so their scales perturb nothing there);
    joint_damping / joint_frictionloss add to every driven joint's, by name, after the scales."""
    import mujoco

    c = contract_for_tests()
    base = G1Env(c, make_terrain("flat"))
    env = G1Env(c, make_terrain("flat"), EnvConfig(perturb=Perturbation(joint_damping=0.7, joint_frictionloss=0.3,
                                                                        damping_scale=5.0)))
    for name in c.joint_names:
        m0, m1 = base.model, env.model
        j = mujoco.mj_name2id(m1, mujoco.mjtObj.mjOBJ_JOINT, name)
        d = m1.jnt_dofadr[j]
        assert m0.dof_damping[d] == 0.0 and m0.dof_frictionloss[d] == 0.0  # the model's own: none
        assert m1.dof_damping[d] == pytest.approx(0.7) and m1.dof_frictionloss[d] == pytest.approx(0.3)
    free = env.model.jnt_dofadr[0]
    assert np.all(env.model.dof_damping[free : free + 6] == 0.0)  # the floating base is not a driven joint


def test_joint_damping_slows_a_swinging_joint():
    """Behaviour, not only the model's numbers: with no actuation the damped knee falls more slowly."""
    import mujoco

    c = contract_for_tests()
    speeds = []
    for p in (Perturbation(), Perturbation(joint_damping=20.0)):
        env = G1Env(c, make_terrain("flat"), EnvConfig(perturb=p))
        m, d = env.model, env.data
        m.actuator_gainprm[env.robot.act_idx, 0] = 0.0  # every motor off
        m.actuator_biasprm[env.robot.act_idx, :3] = 0.0
        d.ctrl[:] = 0.0
        m.opt.gravity[:] = (0.0, 0.0, -9.81)
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "left_knee_joint")
        for _ in range(50):
            mujoco.mj_step(m, d)
        speeds.append(abs(d.qvel[m.jnt_dofadr[j]]))
    assert speeds[1] < 0.5 * speeds[0], speeds


def test_drawn_axes_are_seeded_and_recorded():
    p = Perturbation(push_mps=0.8, push_interval_s=2.0, gyro_bias_rad_s=0.2, orientation_bias_rad=0.05)
    cfg = RunConfig(episodes=2, duration=3.0, seed=3, perturb=p)
    pol = OnnxPolicy(CMR)
    a, b = evaluate(pol, cfg), evaluate(pol, cfg)
    assert a["episodes"] == b["episodes"]
    plain = evaluate(pol, RunConfig(episodes=2, duration=3.0, seed=3))
    assert a["episodes"] != plain["episodes"]
    assert a["provenance"]["config"]["perturb"]["push_mps"] == 0.8


def test_a_neutral_perturbation_changes_nothing():
    pol = OnnxPolicy(CMR)
    cfg = RunConfig(episodes=2, duration=2.0, seed=2)
    assert evaluate(pol, cfg)["episodes"] == evaluate(pol, RunConfig(episodes=2, duration=2.0, seed=2,
                                                                     perturb=Perturbation()))["episodes"]


@pytest.mark.parametrize("item, needle", [("mass=1", "NAME one of"), ("kp_scale=-1", "kp_scale"),
                                          ("action_latency_ms=200", "action_latency_ms"),
                                          ("push_mps=0.5", "push_interval_s"), ("added_mass_kg=-2", "added_mass_kg"),
                                          ("kd_scale=abc", "not a number")])
def test_bad_axes_are_one_line_and_write_nothing(tmp_path, item, needle):
    pol = linear_policy(tmp_path / "zero.onnx", contract_for_tests())
    out = tmp_path / "m.json"
    assert_refused(invoke(sim2sim, ["--policy", pol, "--perturb", item, "--metrics-out", out]), needle)
    assert not out.exists()
    with pytest.raises(CmrError):
        Perturbation.parse([item])


def test_campaign_runs_carry_their_axes(tmp_path):
    pol = linear_policy(tmp_path / "zero.onnx", contract_for_tests())
    out = tmp_path / "c.json"
    r = invoke(sim2sim, ["--policy", pol, "--episodes", 1, "--duration", 0.2, "--seeds", 2, "--perturb",
                         "kp_scale=0.8", "--metrics-out", out])
    assert r.exit_code == 0, r.output
    res = json.loads(out.read_text())
    assert res["runs"][0]["perturb"] == {"kp_scale": 0.8}
    from cmr_deploy.evaluate.schema import validate

    validate(res, "c.json")


def test_a_sweep_runs_each_level_on_its_own_environment(tmp_path):
    """--sweep AXIS=v1,v2: one run per level, each its own physics (a cached environment of another
    level would give the same numbers: the bug this guards)."""
    pol = linear_policy(tmp_path / "zero.onnx", contract_for_tests())
    out = tmp_path / "s.json"
    r = invoke(sim2sim, ["--policy", pol, "--episodes", 2, "--duration", 1.0, "--sweep", "kp_scale=1,0.3",
                         "--sweep", "added_mass_kg=10", "--metrics-out", out])
    assert r.exit_code == 0, r.output
    runs = json.loads(out.read_text())["runs"]
    assert [run.get("perturb") for run in runs] == [None, {"kp_scale": 0.3}, {"added_mass_kg": 10.0}]
    powers = [run["summary"]["joint_power"]["mean"] for run in runs]
    assert len(set(powers)) == 3
    assert_refused(invoke(sim2sim, ["--policy", pol, "--sweep", "kp_scale=1,-2"]), "kp_scale")
    assert_refused(invoke(sim2sim, ["--policy", pol, "--sweep", "kp_scale=1", "--sweep", "kp_scale=2"]), "twice")


def test_observation_delay_is_the_state_one_step_old():
    c = contract_for_tests()
    plain, late = (
        G1Env(c, make_terrain("flat")),
        G1Env(c, make_terrain("flat"), EnvConfig(perturb=Perturbation(obs_delay_ms=20.0))),
    )
    a = np.random.default_rng(2).uniform(-0.3, 0.3, (5, 29))
    cmd = np.zeros((1, 3))
    seen_plain, seen_late = [], []
    for k in range(5):
        seen_plain.append(plain.sense(cmd)["dof_pos"].copy())
        seen_late.append(late.sense(cmd)["dof_pos"].copy())
        plain.step(a[k][None])
        late.step(a[k][None])
    np.testing.assert_array_equal(seen_late[0], seen_plain[0])  # at reset: the current state in every slot
    for k in range(1, 5):
        np.testing.assert_array_equal(seen_late[k], seen_plain[k - 1])
