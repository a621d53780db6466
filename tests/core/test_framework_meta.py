"""Contracts from other frameworks' ONNX metadata (Holosoma, mjlab), completed by a partial TOML."""

from __future__ import annotations

import json

import onnx
from support.helpers import assert_refused, contract_for_tests, invoke
from support.onnx_models import linear_policy

from cmr_deploy.cli.sim2sim import main as sim2sim
from cmr_deploy.core.contract import read_toml
from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy


def with_metadata(path, meta: dict[str, str]):
    m = onnx.load(path)
    del m.metadata_props[:]
    for k, v in meta.items():
        m.metadata_props.add(key=k, value=v)
    onnx.save(m, path)
    return path


def holosoma_policy(tmp_path):
    c = contract_for_tests()
    p = linear_policy(tmp_path / "holosoma.onnx", None, obs_dim=c.obs_dim, act_dim=29)
    meta = {"dof_names": json.dumps(c.joint_names), "kp": json.dumps(c.kp), "kd": json.dumps(c.kd)}
    meta["command_ranges"] = json.dumps({"lin_vel_x": [-1.0, 1.0]})
    return with_metadata(p, meta), c


def test_holosoma_metadata_says_what_is_missing(tmp_path):
    p, _ = holosoma_policy(tmp_path)
    assert_refused(
        invoke(sim2sim, ["--policy", p]),
        "Holosoma metadata gives joint_names, kp, kd",
        "lacks default_pos, terms, action_scale, sim_dt, decimation: give them in --contract FILE.toml",
    )


def test_holosoma_metadata_and_a_partial_toml(tmp_path):
    p, c = holosoma_policy(tmp_path)
    toml = tmp_path / "rest.toml"
    terms = ", ".join("{ name = " + json.dumps(t.name) + f", scale = {t.scale} }}" for t in c.terms)
    toml.write_text(
        f"default_pos = {json.dumps(c.default_pos)}\naction_scale = 0.25\nsim_dt = 0.005\ndecimation = 4\n"
        f'obs_input = "obs"\nterms = [{terms}]\n[phase]\nperiod = 1.0\noffsets = [0.0, 3.141592653589793]\n'
    )
    pol = OnnxPolicy(p, read_toml(toml))
    assert pol.framework == "Holosoma" and pol.contract.kp == c.kp and pol.contract.joint_names == c.joint_names
    assert evaluate(pol, RunConfig(episodes=1, duration=0.2))["episodes"][0]["episode_length"] > 0


def mjlab_policy(tmp_path, names="base_lin_vel,base_ang_vel,projected_gravity,joint_pos,joint_vel,actions,command"):
    c = contract_for_tests()
    dims = {"base_lin_vel": 3, "base_ang_vel": 3, "projected_gravity": 3, "joint_pos": 29, "joint_vel": 29}
    dims |= {"actions": 29, "command": 3, "height_scan": 187}
    obs_dim = sum(dims[n] for n in names.split(","))
    p = linear_policy(tmp_path / "mjlab.onnx", None, obs_dim=obs_dim, act_dim=29)
    csv = lambda v: ",".join(f"{x:.3f}" if isinstance(x, float) else str(x) for x in v)  # noqa: E731
    meta = {
        "run_path": "user/project/run",
        "joint_names": csv(c.joint_names),
        "joint_stiffness": csv(c.kp),
        "joint_damping": csv(c.kd),
        "default_joint_pos": csv(c.default_pos),
        "command_names": "twist",
        "observation_names": names,
        "action_scale": "0.25",
    }
    return with_metadata(p, meta)


def test_mjlab_metadata_needs_only_the_control_rate(tmp_path):
    p = mjlab_policy(tmp_path)
    assert_refused(
        invoke(sim2sim, ["--policy", p]),
        "mjlab metadata gives joint_names, kp, kd, default_pos, action_scale, terms",
        "lacks sim_dt, decimation",
    )
    toml = tmp_path / "rate.toml"
    toml.write_text('sim_dt = 0.005\ndecimation = 4\nobs_input = "obs"\n')
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", p, "--contract", toml, "--episodes", 1, "--duration", 0.2, "--metrics-out", out])
    assert r.exit_code == 0, r.output
    terms = [t["name"] for t in json.loads(out.read_text())["provenance"]["contract"]["terms"]]
    assert terms == [
        "base_lin_vel",
        "base_ang_vel",
        "projected_gravity",
        "dof_pos",
        "dof_vel",
        "last_action",
        "command",
    ]


def test_mjlab_term_without_an_equivalent_is_named(tmp_path):
    p = mjlab_policy(tmp_path, "base_ang_vel,height_scan")
    assert_refused(
        invoke(sim2sim, ["--policy", p]), "mjlab observation term 'height_scan' has no cmr-deploy equivalent"
    )


def test_real_holosoma_policy_from_its_metadata_and_the_example(teacher_onnx, tmp_path):
    """../shared's teacher: its own metadata (joint order, kp, kd) plus
    examples/contracts/holosoma_g1_29dof_rest.toml give the same episodes as its complete contract."""
    from support import ROOT, TEACHER_TOML

    from cmr_deploy.core.contract import load_toml

    rest = ROOT / "examples" / "contracts" / "holosoma_g1_29dof_rest.toml"
    merged = OnnxPolicy(teacher_onnx, read_toml(rest))
    full = OnnxPolicy(teacher_onnx, load_toml(TEACHER_TOML))
    unnamed = lambda c: {k: v for k, v in c.to_dict().items() if k != "name"}  # noqa: E731
    assert merged.framework == "Holosoma" and unnamed(merged.contract) == unnamed(full.contract)
    cfg = RunConfig(episodes=2, duration=2.0)
    assert evaluate(merged, cfg)["episodes"] == evaluate(full, cfg)["episodes"]
