"""Policies from other frameworks, rebuilt as plain torch modules that export to ONNX with explicit state.

Read here (layer sizes from tensor shapes, never from names alone):
- TorchScript archives as legged_gym / unitree_rl_gym and Isaac Lab export them: `torch.jit.script`
  of an MLP (`Sequential` of Linear and activations), or a module with `actor` (that MLP), an
  optional `normalizer` / `obs_normalizer` (rsl_rl's EmpiricalNormalization: buffers `_mean`,
  `_std`, attribute `eps`; or Identity) and an optional `memory` / `rnn` (LSTM or GRU) whose state
  lives in the buffers `hidden_state` (and `cell_state`), updated in place by `forward`;
- rsl_rl `ActorCriticRecurrent` checkpoints: `memory_a.rnn.weight_ih_l<k>` ... beside `actor.<i>.*`.

A recurrent policy becomes `RecurrentActor`: obs, h (, c) -> action, h' (, c'), the state batch-first
([batch, layers, hidden]) so that the runtime feeds it back like any recurrent contract entry.
Loading a TorchScript file runs its TorchScript code in torch's interpreter (not Python: it cannot
import modules), so only load files you trust; cmr-export reads the structure, rebuilds the network
from its tensors and checks the rebuild against the archive's own forward before exporting.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import torch
from torch import nn

from cmr_deploy.core.errors import CmrError, one_line

SCRIPT_ACTIVATIONS = {"ELU": nn.ELU, "ReLU": nn.ReLU, "Tanh": nn.Tanh, "LeakyReLU": nn.LeakyReLU, "SELU": nn.SELU}
STATE_BUFFERS = ("hidden_state", "cell_state")


class Normalizer(nn.Module):
    """rsl-rl's EmpiricalNormalization at inference: (x - mean) / (std + eps), eps = 0.01."""

    def __init__(self, mean: torch.Tensor, std: torch.Tensor, eps: float = 1e-2):
        super().__init__()
        self.register_buffer("mean", mean.reshape(1, -1).float())
        self.register_buffer("std", std.reshape(1, -1).float())
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / (self.std + self.eps)


class RecurrentActor(nn.Module):
    """normalizer -> LSTM/GRU (one step) -> MLP actor, with the recurrent state explicit and batch-first."""

    def __init__(self, rnn: nn.LSTM | nn.GRU, actor: nn.Module, normalizer: nn.Module | None = None):
        super().__init__()
        self.rnn, self.actor = rnn, actor
        self.normalizer = normalizer or nn.Identity()
        self.is_lstm = isinstance(rnn, nn.LSTM)

    @property
    def state_names(self) -> list[str]:
        return ["h", "c"] if self.is_lstm else ["h"]

    @property
    def state_shape(self) -> list[int]:
        """[batch, layers, hidden] of each state tensor (batch 1)."""
        return [1, self.rnn.num_layers, self.rnn.hidden_size]

    def forward(self, obs: torch.Tensor, h: torch.Tensor, c: torch.Tensor | None = None):
        x = self.normalizer(obs).unsqueeze(0)  # (seq 1, batch, features), as rsl_rl's Memory
        h0 = h.transpose(0, 1).contiguous()  # batch-first state -> (layers, batch, hidden)
        if self.is_lstm:
            out, (h1, c1) = self.rnn(x, (h0, c.transpose(0, 1).contiguous()))
            return self.actor(out.squeeze(0)), h1.transpose(0, 1), c1.transpose(0, 1)
        out, h1 = self.rnn(x, h0)
        return self.actor(out.squeeze(0)), h1.transpose(0, 1)


# ------------------------------------------------------------------------------------------ rsl_rl
def rnn_from_state(state: dict, prefix: str, where: str) -> nn.LSTM | nn.GRU:
    """LSTM or GRU from `prefix`weight_ih_l<k> ... tensors: 4 gates (LSTM) or 3 (GRU) per layer."""
    layers = sorted({int(m.group(1)) for k in state if (m := re.match(rf"^{re.escape(prefix)}weight_ih_l(\d+)$", k))})
    if not layers or layers != list(range(len(layers))):
        raise CmrError(f"{where}: no '{prefix}weight_ih_l0' (expected an LSTM or GRU under '{prefix}')")
    w_ih, w_hh = state[f"{prefix}weight_ih_l0"], state.get(f"{prefix}weight_hh_l0")
    if w_hh is None or w_hh.ndim != 2 or w_ih.ndim != 2:
        raise CmrError(f"{where}: '{prefix}weight_hh_l0' missing or not a matrix")
    hidden = w_hh.shape[1]
    gates = w_ih.shape[0] // hidden
    if gates not in (3, 4) or w_ih.shape[0] != gates * hidden:
        raise CmrError(f"{where}: '{prefix}weight_ih_l0' has {w_ih.shape[0]} rows for hidden size {hidden}: "
                       "expected 4 x hidden (LSTM) or 3 x hidden (GRU)")
    cls = nn.LSTM if gates == 4 else nn.GRU
    rnn = cls(w_ih.shape[1], hidden, num_layers=len(layers))
    own = rnn.state_dict()
    try:
        rnn.load_state_dict({k: state[prefix + k] for k in own})
    except KeyError as e:
        raise CmrError(f"{where}: missing key '{prefix}{e.args[0]}' of the {cls.__name__}") from None
    except RuntimeError as e:
        raise CmrError(f"{where}: the {cls.__name__} tensors do not fit ({one_line(e, 160)})") from None
    return rnn.eval()


# ------------------------------------------------------------------------------------------ TorchScript
def _children(m) -> dict:
    return dict(m.named_children())


def _kind(m) -> str:
    return getattr(m, "original_name", type(m).__name__)


def _mlp_from_script(seq, where: str) -> nn.Sequential:
    """A scripted Sequential of Linear and known activations, rebuilt with the same tensors."""
    layers: list[nn.Module] = []
    for name, child in _children(seq).items():
        kind = _kind(child)
        if kind == "Linear":
            w, b = child.weight.detach(), child.bias.detach() if child.bias is not None else None
            lin = nn.Linear(w.shape[1], w.shape[0], bias=b is not None)
            with torch.no_grad():
                lin.weight.copy_(w)
                if b is not None:
                    lin.bias.copy_(b)
            layers.append(lin)
        elif kind in SCRIPT_ACTIVATIONS:
            act = SCRIPT_ACTIVATIONS[kind]()
            for attr in ("alpha", "negative_slope"):
                if hasattr(act, attr) and hasattr(child, attr):
                    setattr(act, attr, float(getattr(child, attr)))
            layers.append(act)
        elif kind in ("Identity", "Dropout"):
            continue
        else:
            raise CmrError(f"{where}: TorchScript layer '{name}' is a {kind}; cmr-export reads Linear and "
                           f"{', '.join(SCRIPT_ACTIVATIONS)} layers")
    if not any(isinstance(x, nn.Linear) for x in layers):
        raise CmrError(f"{where}: the TorchScript actor has no Linear layer")
    return nn.Sequential(*layers).eval()


def _normalizer_from_script(m, where: str) -> nn.Module | None:
    if m is None or _kind(m) == "Identity":
        return None
    bufs = dict(m.named_buffers())
    for mean_key, std_key in (("_mean", "_std"), ("mean", "std")):
        if mean_key in bufs and std_key in bufs:
            eps = float(getattr(m, "eps", 1e-2))
            return Normalizer(bufs[mean_key].detach(), bufs[std_key].detach(), eps)
    raise CmrError(f"{where}: TorchScript normalizer ({_kind(m)}) has buffers {sorted(bufs)}; "
                   "expected '_mean' and '_std' (rsl_rl's EmpiricalNormalization)")


def load_torchscript(path: str | Path, where: str) -> tuple[nn.Module, torch.jit.ScriptModule, str]:
    """(rebuilt module, the archive's own module, kind)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            script = torch.jit.load(str(path), map_location="cpu")
    except Exception as e:
        raise CmrError(f"{where}: TorchScript archive does not load ({one_line(e, 160)})") from None
    script.eval()
    kids = _children(script)
    if _kind(script) == "Sequential":
        return _mlp_from_script(script, where), script, "TorchScript MLP"
    actor = kids.get("actor")
    if actor is None or _kind(actor) != "Sequential":
        found = ", ".join(f"{k} ({_kind(v)})" for k, v in kids.items()) or "none"
        raise CmrError(f"{where}: TorchScript structure not understood: submodules {found}; cmr-export reads "
                       "a scripted Sequential, or 'actor' (Sequential) with optional 'normalizer' and "
                       "'memory' / 'rnn' (LSTM, GRU)")
    mlp = _mlp_from_script(actor, where)
    norm = _normalizer_from_script(kids.get("normalizer", kids.get("obs_normalizer")), where)
    rnn_script = kids.get("memory", kids.get("rnn"))
    if rnn_script is None:
        net = nn.Sequential(norm, mlp).eval() if norm is not None else mlp
        return net, script, "TorchScript actor" + (" with normalizer" if norm is not None else "")
    if _kind(rnn_script) not in ("LSTM", "GRU"):
        raise CmrError(f"{where}: TorchScript memory is a {_kind(rnn_script)}; expected LSTM or GRU")
    state = {k: v.detach() for k, v in rnn_script.named_parameters()}
    rnn = rnn_from_state(state, "", where)
    bufs = dict(script.named_buffers())
    need = STATE_BUFFERS if isinstance(rnn, nn.LSTM) else STATE_BUFFERS[:1]
    missing = [b for b in need if b not in bufs]
    if missing:
        raise CmrError(f"{where}: recurrent TorchScript without a '{missing[0]}' buffer (its state); found "
                       f"{sorted(bufs) or 'no buffers'}")
    kind = f"TorchScript {type(rnn).__name__} ({rnn.num_layers} x {rnn.hidden_size})"
    return RecurrentActor(rnn, mlp, norm).eval(), script, kind


def reset_script_state(script: torch.jit.ScriptModule) -> None:
    """Zero the archive's in-place state buffers (its own reset methods are named differently per project)."""
    for name, buf in script.named_buffers():
        if name in STATE_BUFFERS:
            buf.zero_()
