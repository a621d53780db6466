"""cmr-sim2sim end to end on tiny generated policies: outputs, determinism and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from support import TEACHER_TOML
from support.helpers import contract_for_tests, perceptive_contract, run_cli
from support.onnx_models import linear_policy


@pytest.fixture
def zero_policy(tmp_path):
    return linear_policy(tmp_path / "zero.onnx", contract_for_tests())


@pytest.mark.process
def test_runs_and_writes_metrics(zero_policy, tmp_path):
    out = tmp_path / "m.json"
    r = run_cli("--policy", zero_policy, "--episodes", 2, "--duration", 1.0, "--seed", 3, "--metrics-out", out)
    assert r.returncode == 0, r.stderr
    assert "tracking_error_lin" in r.stdout
    res = json.loads(out.read_text())
    assert set(res) >= {"summary", "episodes", "provenance"}
    assert len(res["episodes"]) == 2 and res["provenance"]["seed"] == 3
    assert len(res["provenance"]["policy_sha256"]) == 64
    assert res["summary"]["episode_length"]["mean"] > 0


def test_same_seed_same_numbers_other_seed_differs(zero_policy, tmp_path):
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy

    pol = OnnxPolicy(zero_policy)
    a = evaluate(pol, RunConfig(episodes=2, duration=0.5, seed=1))["episodes"]
    b = evaluate(pol, RunConfig(episodes=2, duration=0.5, seed=1))["episodes"]
    c = evaluate(pol, RunConfig(episodes=2, duration=0.5, seed=2))["episodes"]
    assert a == b
    assert a != c


def _assert_one_line_error(r, *needles):
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln]
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.mark.process
def test_missing_policy_file(tmp_path):
    _assert_one_line_error(run_cli("--policy", tmp_path / "nope.onnx"), "policy file not found", "nope.onnx")


@pytest.mark.process
def test_not_onnx(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_text("definitely not protobuf")
    _assert_one_line_error(run_cli("--policy", bad), "expected an ONNX model", "bad.onnx")


@pytest.mark.process
def test_no_contract_anywhere(tmp_path):
    p = linear_policy(tmp_path / "bare.onnx", None, obs_dim=100, act_dim=29)
    _assert_one_line_error(run_cli("--policy", p), "no 'cmr_contract' metadata", "--contract")


@pytest.mark.process
def test_contract_mismatch(tmp_path):
    p = linear_policy(tmp_path / "small.onnx", None, obs_dim=99, act_dim=29)
    toml = tmp_path / "c.toml"
    toml.write_text(TEACHER_TOML.read_text().replace('obs_input = "actor_obs"', 'obs_input = "obs"'))
    _assert_one_line_error(run_cli("--policy", p, "--contract", toml), "sum to 100", "has 99")


@pytest.mark.process
def test_robot_missing_a_joint(zero_policy, tmp_path):
    from cmr_deploy.sim.mjcf import DEFAULT_ROBOT

    text = DEFAULT_ROBOT.read_text().replace('name="left_knee_joint"', 'name="left_knee_renamed"')
    robot = tmp_path / "g1_broken.xml"
    robot.write_text(text.replace('joint="left_knee_joint"', 'joint="left_knee_renamed"'))
    _assert_one_line_error(run_cli("--policy", zero_policy, "--robot", robot), "no joint 'left_knee_joint'")


@pytest.mark.process
def test_bad_robot_xml(zero_policy, tmp_path):
    robot = tmp_path / "broken.xml"
    robot.write_text("<mujoco><worldbody><body></mujoco>")
    _assert_one_line_error(run_cli("--policy", zero_policy, "--robot", robot), "broken.xml")


@pytest.mark.process
@pytest.mark.parametrize("flag, value", [("--duration", 0), ("--duration", -1), ("--episodes", 0), ("--resample", 0)])
def test_bad_numbers(zero_policy, flag, value):
    _assert_one_line_error(run_cli("--policy", zero_policy, flag, value), flag)


@pytest.mark.process
def test_metrics_out_not_written_on_error(tmp_path):
    out = tmp_path / "m.json"
    run_cli("--policy", tmp_path / "nope.onnx", "--metrics-out", out)
    assert not out.exists()


@pytest.mark.process
def test_runtime_does_not_import_torch(zero_policy):
    code = (
        "import sys\n"
        "from cmr_deploy.policy.onnx import OnnxPolicy\n"
        "from cmr_deploy.evaluate.episodes import evaluate\n"
        "from cmr_deploy.evaluate.run_config import RunConfig\n"
        f"evaluate(OnnxPolicy(r'{zero_policy}'), RunConfig(episodes=1, duration=0.1))\n"
        "import cmr_deploy.cli.sim2sim, cmr_deploy.study.sim2sim_run\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize(
    "terrain", ["flat", "uneven", "slope", "stairs_up", "stairs_down", "stepping_stones", "balance_beam"]
)
def test_every_terrain_and_noise_case(tmp_path, terrain):
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.noise import NoiseConfig

    pol = OnnxPolicy(linear_policy(tmp_path / "p.onnx", perceptive_contract()))
    for case in ("I", "II", "III", "IV", "V"):
        cfg = RunConfig(episodes=1, duration=0.2, terrain=terrain, noise=NoiseConfig.from_case(case))
        res = evaluate(pol, cfg)
        assert res["provenance"]["terrain"]["name"] == terrain
        assert res["provenance"]["noise"]["case"] == case
        assert np.isfinite(res["summary"]["tracking_error"]["mean"])


def test_noise_changes_numbers_seed_fixes_them(tmp_path):
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.noise import NoiseConfig

    w = np.random.default_rng(0).normal(0, 0.05, (perceptive_contract().obs_dim, 29))
    pol = OnnxPolicy(linear_policy(tmp_path / "p.onnx", perceptive_contract(), weight=w))

    def run(case, seed=0):
        noise = NoiseConfig.from_case(case) if case else NoiseConfig()
        return evaluate(pol, RunConfig(episodes=1, duration=0.5, seed=seed, noise=noise))["episodes"]

    assert run("IV") == run("IV")
    assert run("IV") != run(None)


@pytest.mark.process
def test_cli_terrain_noise_flags(zero_policy, tmp_path):
    out = tmp_path / "m.json"
    r = run_cli(
        "--policy",
        zero_policy,
        "--episodes",
        1,
        "--duration",
        0.3,
        "--terrain",
        "II",
        "--noise-case",
        "III",
        "--metrics-out",
        out,
    )
    assert r.returncode == 0, r.stderr
    prov = json.loads(out.read_text())["provenance"]
    assert prov["terrain"]["name"] == "slope" and prov["noise"]["alpha_proprio"] == 1.0
    assert "terrain slope" in r.stdout and "noise III" in r.stdout
    _assert_one_line_error(run_cli("--policy", zero_policy, "--noise-case", "I", "--noise-alpha", 1), "not both")
    _assert_one_line_error(run_cli("--policy", zero_policy, "--terrain", "lava"), "unknown terrain 'lava'")
    _assert_one_line_error(run_cli("--policy", zero_policy, "--difficulty", 2), "--difficulty")


def test_the_logs_default_has_one_source():
    """Issue #61: cmr-deploy's --log default and DeployConfig's are one declaration (config.LOG); before,
    DeployConfig said None while the command wrote ./cmr-deploy.mcap."""
    import dataclasses

    from cmr_deploy.cli.deploy import main
    from cmr_deploy.real.runtime.config import LOG, DeployConfig

    option = next(p for p in main.params if p.name == "log")
    field = next(f for f in dataclasses.fields(DeployConfig) if f.name == "log")
    assert option.default is LOG and field.default is LOG


@pytest.mark.process
@pytest.mark.parametrize("cli", ["sim2sim", "verdict", "identify", "deploy", "export", "report", "train", "soup",
                                 "robot_sim", "contract"])
def test_a_commands_help_does_not_load_the_simulator(cli):
    """Importing a command (what --help runs) loads neither MuJoCo nor torch nor ONNX Runtime: each loads
    where the run needs it (cmr-verdict and cmr-identify loaded MuJoCo through RunConfig's module, 0.4-0.7
    s for --help; cmr-robot-sim through EmulatorConfig's)."""
    code = (f"import sys, cmr_deploy.cli.{cli}\n"
            "print(sorted(m for m in ('mujoco', 'torch', 'onnxruntime') if m in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
