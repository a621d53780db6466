"""Policies from other frameworks: TorchScript archives scripted the way legged_gym / unitree_rl_gym
and Isaac Lab export them (an MLP with a normalizer; an LSTM with in-place state buffers) and an
rsl_rl ActorCriticRecurrent (GRU) checkpoint, each exported to ONNX with parity, statefully for the
recurrent ones, and run by cmr-sim2sim."""

from __future__ import annotations

import copy

import numpy as np
import onnx
import pytest
from support.helpers import assert_refused, contract_for_tests, invoke, write_contract

torch = pytest.importorskip("torch")
from torch import nn  # noqa: E402

from cmr_deploy.cli.export import main as export  # noqa: E402
from cmr_deploy.evaluate.episodes import evaluate  # noqa: E402
from cmr_deploy.evaluate.run_config import RunConfig  # noqa: E402
from cmr_deploy.policy.onnx import OnnxPolicy  # noqa: E402


class EmpiricalNormalization(nn.Module):
    """rsl_rl's observation normalizer at inference."""

    def __init__(self, n: int):
        super().__init__()
        self.eps = 1e-2
        self.register_buffer("_mean", torch.randn(1, n) * 0.1)
        self.register_buffer("_var", torch.rand(1, n) + 0.5)
        self.register_buffer("_std", torch.sqrt(self._var))
        self.register_buffer("count", torch.tensor(100))

    def forward(self, x):
        return (x - self._mean) / (self._std + self.eps)


class IsaacLabExporter(nn.Module):
    """Isaac Lab's _TorchPolicyExporter for a feed-forward policy: normalizer then actor."""

    def __init__(self, actor, normalizer):
        super().__init__()
        self.actor = copy.deepcopy(actor)
        self.normalizer = copy.deepcopy(normalizer)

    def forward(self, x):
        return self.actor(self.normalizer(x))

    @torch.jit.export
    def reset(self):
        pass


class PolicyExporterLSTM(nn.Module):
    """legged_gym's exporter: the LSTM's state in buffers that forward updates in place."""

    def __init__(self, actor, memory):
        super().__init__()
        self.actor = copy.deepcopy(actor)
        self.memory = copy.deepcopy(memory)
        self.register_buffer("hidden_state", torch.zeros(memory.num_layers, 1, memory.hidden_size))
        self.register_buffer("cell_state", torch.zeros(memory.num_layers, 1, memory.hidden_size))

    def forward(self, x):
        out, (h, c) = self.memory(x.unsqueeze(0), (self.hidden_state, self.cell_state))
        self.hidden_state[:] = h
        self.cell_state[:] = c
        return self.actor(out.squeeze(0))

    @torch.jit.export
    def reset_memory(self):
        self.hidden_state[:] = 0.0
        self.cell_state[:] = 0.0


def mlp(n_in: int, n_out: int, hidden=(32, 16)) -> nn.Sequential:
    torch.manual_seed(0)
    layers, prev = [], n_in
    for h in hidden:
        layers += [nn.Linear(prev, h), nn.ELU()]
        prev = h
    layers.append(nn.Linear(prev, n_out))
    with torch.no_grad():
        layers[-1].weight.mul_(0.05)
    return nn.Sequential(*layers)


@pytest.fixture(scope="module")
def contract_toml(tmp_path_factory):
    import json

    c = contract_for_tests()
    return write_contract(tmp_path_factory.mktemp("c") / "c.toml", json.loads(c.to_json())), c


def export_ok(src, out, toml):
    r = invoke(export, [src, "-o", out, "--contract", toml])
    assert r.exit_code == 0, (r.output, r.exception)
    return r.stdout


def test_isaac_lab_torchscript_with_normalizer(contract_toml, tmp_path):
    toml, c = contract_toml
    src = tmp_path / "policy.pt"
    torch.jit.script(IsaacLabExporter(mlp(c.obs_dim, 29), EmpiricalNormalization(c.obs_dim))).save(str(src))
    out = tmp_path / "policy.onnx"
    text = export_ok(src, out, toml)
    assert "TorchScript actor with normalizer" in text and "parity random" in text
    pol = OnnxPolicy(out)
    assert pol.contract.recurrent == []
    res = evaluate(pol, RunConfig(episodes=1, duration=0.3))
    assert res["episodes"][0]["episode_length"] > 0


@pytest.mark.parametrize("layers", [1, 2])
def test_legged_gym_lstm_torchscript_exports_its_state(contract_toml, tmp_path, layers):
    toml, c = contract_toml
    torch.manual_seed(1)
    lstm = nn.LSTM(c.obs_dim, 16, num_layers=layers)
    src = tmp_path / "policy_lstm_1.pt"
    torch.jit.script(PolicyExporterLSTM(mlp(16, 29, (16,)), lstm)).save(str(src))
    out = tmp_path / "lstm.onnx"
    text = export_ok(src, out, toml)
    assert f"TorchScript LSTM ({layers} x 16)" in text and "parity sequence" in text and "parity rollout" in text
    m = onnx.load(out)
    assert [i.name for i in m.graph.input] == ["obs", "h_in", "c_in"]
    assert [o.name for o in m.graph.output] == ["action", "h_out", "c_out"]
    pol = OnnxPolicy(out)
    assert [(r.input, r.output, r.shape) for r in pol.contract.recurrent] == [
        ("h_in", "h_out", [1, layers, 16]),
        ("c_in", "c_out", [1, layers, 16]),
    ]
    # the runtime feeds the state back: the same 50 observations give the archive's own actions
    script = torch.jit.load(str(src))
    script.reset_memory()
    rng = np.random.default_rng(3)
    pol.reset()
    worst = 0.0
    for _ in range(50):
        obs = rng.normal(0, 1, c.obs_dim).astype(np.float32)
        ref = script(torch.from_numpy(obs[None])).detach().numpy()[0]
        pol.input[:] = obs
        got, _ = pol.run()
        worst = max(worst, float(np.abs(ref - got).max()))
    assert worst <= 1e-5
    assert evaluate(pol, RunConfig(episodes=1, duration=0.3))["episodes"][0]["episode_length"] > 0


def test_rsl_rl_recurrent_gru_checkpoint(contract_toml, tmp_path):
    toml, c = contract_toml
    torch.manual_seed(2)
    gru = nn.GRU(c.obs_dim, 24, num_layers=1)
    actor = mlp(24, 29)
    state = {f"actor.{k}": v for k, v in actor.state_dict().items()}
    state |= {f"memory_a.rnn.{k}": v for k, v in gru.state_dict().items()}
    state |= {"critic.0.weight": torch.zeros(1, 24), "std": torch.ones(29)}
    src = tmp_path / "model_1000.pt"
    torch.save({"model_state_dict": state, "optimizer_state_dict": {}, "iter": 1000, "infos": None}, src)
    out = tmp_path / "gru.onnx"
    text = export_ok(src, out, toml)
    assert "rsl_rl ActorCriticRecurrent (GRU)" in text
    pol = OnnxPolicy(out)
    assert [(r.input, r.shape) for r in pol.contract.recurrent] == [("h_in", [1, 1, 24])]
    assert evaluate(pol, RunConfig(episodes=1, duration=0.3))["episodes"][0]["episode_length"] > 0


def test_torchscript_of_an_unknown_structure_is_one_line(contract_toml, tmp_path):
    toml, c = contract_toml

    class Conv(nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder = nn.Conv1d(1, 2, 3)

        def forward(self, x):
            return self.encoder(x.unsqueeze(1)).flatten(1)

    src = tmp_path / "weird.pt"
    torch.jit.script(Conv()).save(str(src))
    assert_refused(invoke(export, [src, "--contract", toml, "-o", tmp_path / "w.onnx"]),
                   "TorchScript structure not understood", "encoder (Conv1d)")
    seq = tmp_path / "seq.pt"
    torch.jit.script(nn.Sequential(nn.Linear(c.obs_dim, 8), nn.Softplus(), nn.Linear(8, 29))).save(str(seq))
    assert_refused(invoke(export, [seq, "--contract", toml]), "layer '1' is a Softplus")
    assert_refused(invoke(export, [seq]), "holds no contract; give it with --contract")
    assert not (tmp_path / "w.onnx").exists()
