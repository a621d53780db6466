"""The example contracts of examples/contracts/: each parses, sizes the observation as its framework
does, and carries a policy of that shape (scripted as that framework exports it) through cmr-export
and cmr-sim2sim on the project's model."""

from __future__ import annotations

import pytest
from support import ROOT
from test_foreign import EmpiricalNormalization, IsaacLabExporter, PolicyExporterLSTM, export_ok, mlp

from cmr_deploy.core import contract as C
from cmr_deploy.evaluate.episodes import evaluate, make_env
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy

torch = pytest.importorskip("torch")
EXAMPLES = ROOT / "examples" / "contracts"


def test_unitree_rl_gym_12dof_lstm(tmp_path):
    toml = EXAMPLES / "unitree_rl_gym_g1_12dof_lstm.toml"
    c = C.load_toml(toml)
    assert c.obs_dim == 47 and len(c.action_joints) == 12 and len(c.locked_joints) == 17
    torch.manual_seed(0)
    src = tmp_path / "policy_lstm_1.pt"
    torch.jit.script(PolicyExporterLSTM(mlp(64, 12, (32,)), torch.nn.LSTM(47, 64))).save(str(src))
    out = tmp_path / "g1_lstm.onnx"
    export_ok(src, out, toml)
    pol = OnnxPolicy(out)
    assert [r.input for r in pol.contract.recurrent] == ["h_in", "c_in"]
    cfg = RunConfig(episodes=1, duration=0.4)
    assert make_env(pol.contract, cfg).model.nv == 6 + 12
    assert evaluate(pol, cfg)["episodes"][0]["episode_length"] > 0


def test_isaaclab_29dof_history(tmp_path):
    toml = EXAMPLES / "isaaclab_g1_29dof_history.toml"
    c = C.load_toml(toml)
    assert c.obs_dim == 5 * (3 + 3 + 3 + 29 + 29 + 29) and c.history.layout == "term_major"
    src = tmp_path / "policy.pt"
    torch.jit.script(IsaacLabExporter(mlp(c.obs_dim, 29), EmpiricalNormalization(c.obs_dim))).save(str(src))
    out = tmp_path / "g1_lab.onnx"
    export_ok(src, out, toml)
    assert evaluate(OnnxPolicy(out), RunConfig(episodes=1, duration=0.4))["episodes"][0]["episode_length"] > 0
