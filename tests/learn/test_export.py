"""cmr-export: project and rsl_rl checkpoints to ONNX, parity, and one-line errors that write nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnxscript")

from support import TEACHER_TOML  # noqa: E402

from cmr_deploy.core import contract as C  # noqa: E402
from cmr_deploy.learn.nn import checkpoint  # noqa: E402
from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig  # noqa: E402
from cmr_deploy.learn.student_contract import cmr_observation  # noqa: E402


@pytest.fixture(scope="module")
def cmr_contract():
    return cmr_observation(C.load_toml(TEACHER_TOML))


@pytest.fixture(scope="module")
def cmr_ckpt(tmp_path_factory, cmr_contract):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ck") / "cmr_test.pt"
    checkpoint.save(path, ActorCritic(ArchConfig.from_contract("cmr", cmr_contract)), cmr_contract, it=3)
    return path


def run_export(*args):
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.export import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def one_line_error(r, *needles):
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.mark.process
def test_cmr_export_runs_in_sim2sim(cmr_ckpt, tmp_path):
    import onnx

    from cmr_deploy.evaluate.episodes import run_episode
    from cmr_deploy.policy.onnx import OnnxPolicy

    out = tmp_path / "cmr.onnx"
    r = run_export(cmr_ckpt, "-o", out)
    assert r.returncode == 0, r.stderr
    assert "parity random" in r.stdout and "parity rollout" in r.stdout
    errs = [float(x) for x in r.stdout.split() if x[0].isdigit() and "e-" in x]
    assert errs and max(errs) <= 1e-5
    model = onnx.load(str(out))
    assert not list(tmp_path.glob("*.data")), "weights must be embedded"
    assert model.opset_import[0].version >= 17
    meta = {p.key: p.value for p in model.metadata_props}
    assert set(meta) >= {"cmr_contract", "cmr_checkpoint_sha256", "cmr_export_time"}
    assert [i.name for i in model.graph.input] == ["obs"]
    assert [o.name for o in model.graph.output] == ["action", "latent"]
    assert model.graph.input[0].type.tensor_type.shape.dim[0].dim_param  # dynamic batch
    import cmr_deploy

    src = str(Path(cmr_deploy.__file__).resolve().parent)  # no stack trace names this machine's sources
    assert src.encode() not in out.read_bytes()
    assert not [p.key for n in model.graph.node for p in n.metadata_props if "stack_trace" in p.key]
    pol = OnnxPolicy(out)  # no sidecar: the contract travels in the file
    assert pol.latent_dim == 32
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    seen = []
    env = G1Env(pol.contract, make_terrain("flat"))
    run_episode(env, pol, RunConfig(duration=0.3), 0, on_step=lambda e, o, a, z: seen.append(z.copy()))
    assert len(seen) > 0 and all(z is not None and z.shape == (32,) for z in seen)


def test_torch_matches_onnxruntime_for_every_method(tmp_path, cmr_contract):
    from cmr_deploy.learn.export import export_checkpoint

    for method in ("him", "naive"):
        path = tmp_path / f"{method}.pt"
        checkpoint.save(path, ActorCritic(ArchConfig.from_contract(method, cmr_contract)), cmr_contract)
        rep = export_checkpoint(path, tmp_path / f"{method}.onnx", rollout_steps=20)
        assert rep.outputs == (["action", "latent"] if method == "him" else ["action"])
        assert max(v for d in rep.parity.values() for v in d.values()) <= 1e-5


def _rsl_rl_state(obs_dim, act_dim, sizes=(64, 32)):
    torch.manual_seed(1)
    dims = [obs_dim, *sizes, act_dim]
    state = {}
    for k, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        state[f"actor.{2 * k}.weight"] = torch.randn(b, a) * 0.1
        state[f"actor.{2 * k}.bias"] = torch.randn(b) * 0.1
    state["std"] = torch.ones(act_dim)
    return state


def test_legged_gym_checkpoint(tmp_path):
    from cmr_deploy.learn.export import export_checkpoint
    from cmr_deploy.policy.onnx import OnnxPolicy

    teacher = C.load_toml(TEACHER_TOML)
    path = tmp_path / "model_1500.pt"
    torch.save(
        {"model_state_dict": _rsl_rl_state(100, 29), "optimizer_state_dict": {}, "iter": 1500, "infos": None}, path
    )
    rep = export_checkpoint(path, tmp_path / "lg.onnx", teacher, rollout_steps=20)
    assert rep.kind == "rsl_rl actor-critic"
    pol = OnnxPolicy(tmp_path / "lg.onnx")
    assert pol.contract.obs_input == "obs" and pol.contract.joint_names == teacher.joint_names


def test_rsl_rl_lib_checkpoint_bakes_normalizer(tmp_path):
    import onnxruntime as ort

    from cmr_deploy.learn.export import export_checkpoint

    teacher = C.load_toml(TEACHER_TOML)
    st = {k.replace("actor.", "mlp."): v for k, v in _rsl_rl_state(100, 29).items() if k != "std"}
    mean, std = torch.randn(1, 100), torch.rand(1, 100) + 0.5
    st.update(
        {
            "obs_normalizer._mean": mean,
            "obs_normalizer._var": std**2,
            "obs_normalizer._std": std,
            "obs_normalizer.count": torch.tensor(10),
        }
    )
    path = tmp_path / "rsl5.pt"
    torch.save({"actor_state_dict": st, "critic_state_dict": {}, "iter": 1}, path)
    export_checkpoint(path, tmp_path / "rsl5.onnx", teacher, rollout_steps=20)
    x = np.random.default_rng(0).normal(size=(4, 100)).astype(np.float32)
    sess = ort.InferenceSession(str(tmp_path / "rsl5.onnx"))
    # by hand: the MLP on (x - mean) / (std + 0.01)
    h = (torch.from_numpy(x) - mean) / (std + 0.01)
    for k in (0, 2, 4):
        h = h @ st[f"mlp.{k}.weight"].T + st[f"mlp.{k}.bias"]
        if k < 4:
            h = torch.nn.functional.elu(h)
    np.testing.assert_allclose(sess.run(["action"], {"obs": x})[0], h.numpy(), atol=1e-5)


# ---------------------------------------------------------------- bad input: one line, nothing written
@pytest.mark.process
def test_truncated_file(cmr_ckpt, tmp_path):
    bad = tmp_path / "trunc.pt"
    bad.write_bytes(cmr_ckpt.read_bytes()[:5000])
    r = run_export(bad, "-o", tmp_path / "x.onnx")
    one_line_error(r, "trunc.pt", "truncated or corrupt zip archive")
    assert not (tmp_path / "x.onnx").exists()


@pytest.mark.process
def test_pickle_that_would_run_code_does_not_run(tmp_path):
    import pickle

    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    bad = tmp_path / "evil.pt"
    torch.save({"model_state_dict": {}, "x": Evil()}, bad, pickle_protocol=pickle.DEFAULT_PROTOCOL)
    r = run_export(bad, "-o", tmp_path / "x.onnx")
    one_line_error(r, "evil.pt", "refused to unpickle")
    assert not marker.exists(), "the pickle ran code"
    assert not (tmp_path / "x.onnx").exists()


@pytest.mark.process
def test_missing_keys(tmp_path, cmr_contract):
    bad = tmp_path / "nokeys.pt"
    torch.save({"iter": 3, "cmr": {"format": 1, "arch": {}, "contract": cmr_contract.to_dict()}}, bad)
    one_line_error(run_export(bad, "-o", tmp_path / "x.onnx"), "missing key 'model_state_dict'")
    bad2 = tmp_path / "plain.pt"
    torch.save({"weights": {}}, bad2)
    one_line_error(run_export(bad2, "--contract", TEACHER_TOML, "-o", tmp_path / "x.onnx"), "missing key")
    one_line_error(run_export(bad2, "-o", tmp_path / "x.onnx"), "give its contract with --contract")
    assert not (tmp_path / "x.onnx").exists()


@pytest.mark.process
def test_wrong_tensor_shapes(tmp_path, cmr_contract, cmr_ckpt):
    obj = torch.load(cmr_ckpt, weights_only=True)
    obj["model_state_dict"]["actor.0.weight"] = torch.zeros(512, 10)
    bad = tmp_path / "shapes.pt"
    torch.save(obj, bad)
    one_line_error(run_export(bad, "-o", tmp_path / "x.onnx"), "weights do not fit the architecture", "actor.0.weight")
    st = _rsl_rl_state(100, 29)
    st["actor.2.weight"] = torch.zeros(32, 7)
    torch.save({"model_state_dict": st}, bad)
    one_line_error(run_export(bad, "--contract", TEACHER_TOML, "-o", tmp_path / "x.onnx"), "'actor.2.weight' takes 7")
    assert not (tmp_path / "x.onnx").exists()


@pytest.mark.process
def test_contract_disagrees_with_network(tmp_path):
    path = tmp_path / "lg.pt"
    torch.save({"model_state_dict": _rsl_rl_state(90, 29)}, path)
    r = run_export(path, "--contract", TEACHER_TOML, "-o", tmp_path / "x.onnx")
    one_line_error(r, "network takes 90 observations, contract terms sum to 100")
    torch.save({"model_state_dict": _rsl_rl_state(100, 12)}, path)
    one_line_error(run_export(path, "--contract", TEACHER_TOML, "-o", tmp_path / "x.onnx"), "outputs 12 actions")
    assert not (tmp_path / "x.onnx").exists()


def test_parity_failure_writes_nothing(cmr_ckpt, tmp_path):
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.learn.export import export_checkpoint

    out = tmp_path / "never.onnx"
    with pytest.raises(CmrError, match="parity check failed"):
        export_checkpoint(cmr_ckpt, out, tolerance=0.0, rollout_steps=5)
    assert not out.exists()
    assert not list(tmp_path.iterdir()), "a failed export left a file behind"


@pytest.mark.slow  # an ONNX export: 12-25 s here (the same metadata without the export: test_frameworks.py)
def test_the_deploy_yaml_that_made_an_export_runs_it(tmp_path):
    """Issue #61: an rsl_rl checkpoint exported with unitree_rl_lab's deploy.yaml (`cmr-export url_g1_policy.pt
    --contract deploy.yaml -o url.onnx`) runs in cmr-sim2sim with that same deploy.yaml: the config names no
    tensor, so the export's own names (obs, action) replace Isaac Lab's (obs, actions)."""
    from support import ROOT
    from support.helpers import deploy_yaml, invoke, write_yaml

    from cmr_deploy.cli.sim2sim import main as sim2sim
    from cmr_deploy.core.frameworks.source import load_contract_file, read_contract_file
    from cmr_deploy.learn.export import export_checkpoint
    from cmr_deploy.policy.onnx import OnnxPolicy

    known = C.load_toml(ROOT / "examples" / "contracts" / "isaaclab_g1_29dof_history.toml")
    src = write_yaml(tmp_path / "deploy.yaml", deploy_yaml(known))
    ckpt = tmp_path / "url_g1_policy.pt"
    torch.save({"model_state_dict": _rsl_rl_state(known.obs_dim, 29), "iter": 1}, ckpt)
    export_checkpoint(ckpt, tmp_path / "url.onnx", load_contract_file(src), rollout_steps=5)  # cmr-export's call
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", tmp_path / "url.onnx", "--contract", src, "--episodes", 1, "--duration", 0.2,
                         "--metrics-out", out])
    assert r.exit_code == 0, r.output
    assert out.is_file()
    pol = OnnxPolicy(tmp_path / "url.onnx", read_contract_file(src))
    assert (pol.contract.obs_input, pol.contract.action_output) == ("obs", "action")
    assert pol.contract.kp == known.kp and pol.contract.history.length == known.history.length


@pytest.mark.slow  # an ONNX export through the command: 10-25 s here
def test_export_without_o_writes_export_name_onnx(cmr_ckpt, tmp_path, monkeypatch):
    """Issue #61: cmr-export CHECKPOINT with no -o writes export/<checkpoint's name>.onnx in the folder it runs
    in (made when absent), a policy that loads with its contract; the line it prints names that file."""
    from click.testing import CliRunner

    from cmr_deploy.cli.export import main as export
    from cmr_deploy.policy.onnx import OnnxPolicy

    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(export, [str(cmr_ckpt)])
    assert r.exit_code == 0, r.output
    out = tmp_path / "export" / "cmr_test.onnx"
    assert out.is_file() and [p.name for p in (tmp_path / "export").iterdir()] == ["cmr_test.onnx"]
    assert f"-> {Path('export') / 'cmr_test.onnx'}" in r.output
    assert OnnxPolicy(out).contract.obs_dim > 0
