"""Contracts from the frameworks' deploy configs: configs written the way each framework writes them give
back the contract they were written from; the real unitree_rl_gym config gives the hand-written one;
every unknown key, bad length or bad map is one line."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
from support import ROOT, SHARED, need
from support.helpers import assert_refused, deploy_yaml, invoke, write_yaml
from support.onnx_models import linear_policy

from cmr_deploy.cli.contract import main as contract_cli
from cmr_deploy.cli.sim2sim import main as sim2sim
from cmr_deploy.core import contract as C
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks.source import contract_text, load_contract_file
from cmr_deploy.core.g1 import G1_MOTORS

EXAMPLES = ROOT / "examples" / "contracts"
def same(a: C.PolicyContract, b: C.PolicyContract, ignore=("name", "commands")) -> None:
    da, db = a.to_dict(), b.to_dict()
    for k in ignore:
        da.pop(k), db.pop(k)
    assert da == db


def test_deploy_yaml_round_trip(tmp_path):
    """A deploy.yaml written from the Isaac Lab example contract (29 joints in the articulation's order,
    gains in SDK order, a 5-frame term-major history) gives that contract back."""
    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    path = write_yaml(tmp_path / "deploy.yaml", deploy_yaml(known))
    text = path.read_text()
    assert "!!python/object/apply:builtins.slice" in text  # as unitree_rl_lab writes joint_ids
    built = load_contract_file(path)
    same(built, known, ignore=("name", "commands", "action_output"))
    assert built.action_output == "actions"  # as Isaac Lab's ONNX exporter names it (cmr-export renames it)
    assert built.commands == {"vx": [-0.5, 1.0], "vy": [-0.3, 0.3], "yaw": [-0.2, 0.2]}
    assert built.history.layout == "term_major" and built.history.newest_first is False


def test_deploy_yaml_offset_and_clip(tmp_path):
    """An offset that is not the default pose becomes action_offset (the servo's target follows it); a
    per-joint target clip symmetric in action units becomes action_clip; any other clip is refused."""
    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    cfg = deploy_yaml(known)
    a = cfg["actions"]["JointPositionAction"]
    a["offset"] = [d + 0.1 for d in known.default_pos]
    a["clip"] = [[o - 0.25 * 4.0, o + 0.25 * 4.0] for o in a["offset"]]
    built = load_contract_file(write_yaml(tmp_path / "d.yaml", cfg))
    assert built.action_clip == pytest.approx(4.0)
    assert built.action_offset == pytest.approx(a["offset"])
    a["clip"][3] = [a["offset"][3] - 0.5, a["offset"][3] + 1.0]
    with pytest.raises(CmrError, match="clip bounds the target"):
        load_contract_file(write_yaml(tmp_path / "d.yaml", cfg))


def test_action_offset_moves_the_servo_target(tmp_path):
    """The simulated servo's target is offset + scale * action, and the rest pose is still the default."""
    from cmr_deploy.sim.env import build_model
    from cmr_deploy.sim.mjcf import DEFAULT_ROBOT, Robot
    from cmr_deploy.sim.terrain import make_terrain

    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    off = dataclasses.replace(known, action_offset=[d + 0.1 for d in known.default_pos])
    robot = Robot.bind(build_model(off, DEFAULT_ROBOT, make_terrain("flat"))[0], off)
    a = np.full(len(off.action_joints), 0.5)  # every joint is an action joint here
    t = robot.targets(a)
    assert t == pytest.approx(np.asarray(off.action_offset) + 0.25 * 0.5)
    assert robot.targets(robot.rest_ctrl()) == pytest.approx(known.default_pos)


@pytest.mark.parametrize("real", [False, True])
def test_unitree_rl_gym_round_trip(tmp_path, real):
    """unitree_rl_gym's G1 configs (deploy_mujoco, deploy_real) written from the 12-DOF example contract
    give it back: legs bound through the motor table, the family's 47-value layout; deploy_mujoco locks
    the upper body (the family's model has none), deploy_real holds it by PD as the robot does."""
    known = C.load_toml(EXAMPLES / "unitree_rl_gym_g1_12dof_lstm.toml")
    cfg = {
        "kps": known.kp, "kds": known.kd, "default_angles": known.default_pos, "ang_vel_scale": 0.25,
        "dof_pos_scale": 1.0, "dof_vel_scale": 0.05, "action_scale": 0.25, "cmd_scale": [2.0, 2.0, 0.25],
        "num_actions": 12, "num_obs": 47,
    }
    if real:
        cfg.update(control_dt=0.02, msg_type="hg", imu_type="pelvis", leg_joint2motor_idx=list(range(12)),
                   arm_waist_joint2motor_idx=list(range(12, 29)), arm_waist_kps=[200.0] * 17,
                   arm_waist_kds=[5.0] * 17, arm_waist_target=[0.0] * 17, max_cmd=[0.8, 0.5, 1.57])
    else:
        cfg.update(simulation_dt=0.002, control_decimation=10, simulation_duration=60.0, cmd_init=[0.5, 0, 0])
    built = load_contract_file(write_yaml(tmp_path / "g1.yaml", cfg))
    if not real:
        same(built, known)
        return
    assert built.joint_names[:12] == known.joint_names and built.joint_names[12:] == list(G1_MOTORS[12:])
    assert built.action_joints == built.obs_joints == known.joint_names
    assert built.kp[12:] == [200.0] * 17 and not built.locked_joints
    assert built.commands == {"vx": [-0.8, 0.8], "vy": [-0.5, 0.5], "yaw": [-1.57, 1.57]}
    assert built.control_dt == pytest.approx(0.02) and built.obs_dim == 47


def test_the_real_unitree_rl_gym_config_gives_the_hand_written_contract():
    path = SHARED / "teachers" / "unitree_rl_gym_g1.yaml"
    need(path.is_file(), "../shared/teachers/unitree_rl_gym_g1.yaml is absent")
    same(load_contract_file(path), C.load_toml(EXAMPLES / "unitree_rl_gym_g1_12dof_lstm.toml"))


def test_cmr_contract_writes_a_commented_contract_that_reads_back(tmp_path):
    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    src = write_yaml(tmp_path / "deploy.yaml", deploy_yaml(known))
    out = tmp_path / "c.toml"
    r = invoke(contract_cli, [src, "-o", out])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert "# deploy.yaml stiffness (SDK order), through joint_ids_map" in text
    assert C.from_dict(tomllib.loads(text)).to_dict() == load_contract_file(src).to_dict()
    assert contract_text(src) == text
    r = invoke(contract_cli, [src])  # without -o: printed
    assert r.exit_code == 0 and r.stdout == text


def test_sim2sim_takes_a_deploy_yaml_and_its_command_ranges(tmp_path):
    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    src = write_yaml(tmp_path / "deploy.yaml", deploy_yaml(known))
    pol = linear_policy(tmp_path / "zero.onnx", None, obs_dim=known.obs_dim, act_dim=29, output="actions")
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", pol, "--contract", src, "--episodes", 1, "--duration", 0.2, "--metrics-out", out])
    assert r.exit_code == 0, r.output
    import json

    cfg = json.loads(out.read_text())["provenance"]["config"]
    assert cfg["commands"] == {"vx": [-0.5, 1.0], "vy": [-0.3, 0.3], "yaw": [-0.2, 0.2]}  # the contract's ranges
    r = invoke(sim2sim, ["--policy", pol, "--contract", src, "--episodes", 1, "--duration", 0.2, "--metrics-out", out,
                         "--vx", 0, 0.5])
    assert r.exit_code == 0, r.output
    assert json.loads(out.read_text())["provenance"]["config"]["commands"]["vx"] == [0.0, 0.5]


def _bad(tmp_path, edit, *needles, kind="lab"):
    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    cfg = deploy_yaml(known)
    edit(cfg)
    src = write_yaml(tmp_path / "bad.yaml", cfg)
    out = tmp_path / "c.toml"
    assert_refused(invoke(contract_cli, [src, "-o", out]), *needles)
    assert not out.exists()


BAD = {
    "unknown top key": (lambda c: c.update(extra=1), "unknown key 'extra'"),
    "unknown term": (
        lambda c: c["observations"].update(height_scan={"params": {}, "scale": [1.0]}),
        "unknown observation term 'height_scan'",
    ),
    "unknown term key": (lambda c: c["observations"]["last_action"].update(noise=None), "unknown key 'noise'"),
    "short stiffness": (lambda c: c.update(stiffness=c["stiffness"][:28]), "stiffness", "29"),
    "not a permutation": (lambda c: c["joint_ids_map"].__setitem__(1, 0), "not a permutation", "motor 0 twice"),
    "out of range": (lambda c: c["joint_ids_map"].__setitem__(1, 40), "not a permutation", "motor index 40"),
    "missing key": (lambda c: c.pop("default_joint_pos"), "missing key 'default_joint_pos'"),
    "mixed history": (lambda c: c["observations"]["last_action"].update(history_length=1), "different history"),
    "scale length": (
        lambda c: c["observations"]["base_ang_vel"].update(scale=[0.2, 0.2]),
        "base_ang_vel",
        "expected 3",
    ),
    "asymmetric clip": (lambda c: c["observations"]["base_ang_vel"].update(clip=[-1.0, 2.0]), "not symmetric"),
    "heading": (lambda c: c["commands"]["base_velocity"]["ranges"].update(heading=[-3.14, 3.14]), "heading"),
    "two action terms": (lambda c: c["actions"].update(Other={}), "exactly one term"),
    "bad param": (lambda c: c["observations"]["base_ang_vel"].update(params={"asset_cfg": 1}), "params.asset_cfg"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_deploy_yaml_is_one_line(tmp_path, case):
    edit, *needles = BAD[case]
    _bad(tmp_path, edit, *needles)


def test_env_yaml_and_object_tags_and_unknown_files_are_refused(tmp_path):
    env = tmp_path / "env.yaml"
    env.write_text("scene: {}\nobservations: {}\nactions: {}\nsim: {dt: 0.005}\ndecimation: 4\n")
    assert_refused(invoke(contract_cli, [env]), "env.yaml does not hold the order")
    evil = tmp_path / "evil.yaml"
    evil.write_text("joint_ids_map: !!python/object/apply:os.system ['echo pwned']\n")
    assert_refused(invoke(contract_cli, [evil]), "a tag that builds objects")
    other = tmp_path / "other.yaml"
    other.write_text("foo: 1\nbar: 2\n")
    assert_refused(invoke(contract_cli, [other]), "found keys foo, bar")
    assert_refused(invoke(contract_cli, [tmp_path / "missing.yaml"]), "contract file not found")
    g = tmp_path / "h1.yaml"
    g.write_text("kps: [1]\nkds: [1]\ndefault_angles: [0]\nnum_actions: 10\nnum_obs: 41\n")
    assert_refused(invoke(contract_cli, [g]), "num_actions 10", "not supported")


def test_a_deploy_yaml_takes_a_models_only_output_name(tmp_path):
    """A deploy.yaml names no tensor (issue #61): a model without cmr-deploy's metadata whose one output is
    not Isaac Lab's `actions` runs with it under its own name; a model with two outputs, neither named as
    the config's framework names it, is still refused in one line naming both."""
    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    src = write_yaml(tmp_path / "deploy.yaml", deploy_yaml(known))
    pol = linear_policy(tmp_path / "mu.onnx", None, obs_dim=known.obs_dim, act_dim=29, output="mu")
    r = invoke(sim2sim, ["--policy", pol, "--contract", src, "--episodes", 1, "--duration", 0.2])
    assert r.exit_code == 0, r.output
    two = linear_policy(tmp_path / "two.onnx", None, obs_dim=known.obs_dim, act_dim=29, output="mu", latent_dim=4)
    assert_refused(invoke(sim2sim, ["--policy", two, "--contract", src, "--episodes", 1]), "'actions'", "'mu'")


def test_a_deploy_yaml_runs_the_export_it_made(tmp_path):
    """Issue #61: a model carrying what cmr-export writes for a deploy.yaml's contract (its tensors named obs
    and action, Isaac Lab's exporter's actions renamed) runs in cmr-sim2sim with that deploy.yaml, and the
    contract it runs under is the deploy.yaml's with the model's names (the export itself: test_export.py)."""
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy

    known = C.load_toml(EXAMPLES / "isaaclab_g1_29dof_history.toml")
    src = write_yaml(tmp_path / "deploy.yaml", deploy_yaml(known))
    exported = dataclasses.replace(load_contract_file(src), action_output="action")  # as export_checkpoint does
    pol = linear_policy(tmp_path / "url.onnx", exported)
    r = invoke(sim2sim, ["--policy", pol, "--contract", src, "--episodes", 1, "--duration", 0.2])
    assert r.exit_code == 0, r.output
    run = OnnxPolicy(pol, read_contract_file(src)).contract
    assert (run.obs_input, run.action_output) == ("obs", "action")
    assert run.kp == known.kp and run.commands == {"vx": [-0.5, 1.0], "vy": [-0.3, 0.3], "yaw": [-0.2, 0.2]}
