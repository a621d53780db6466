"""Checkpoints: the project's format and the rsl_rl ones users already have.

Project format (rsl_rl-style, one file is enough):
    {"model_state_dict", "optimizer_state_dict", "iter", "infos",
     "cmr": {"format": 1, "arch": ArchConfig dict, "contract": contract dict}}

Also read, given a contract TOML:
- legged_gym / HIMLoco rsl_rl: "model_state_dict" with "actor.0.weight", "actor.0.bias", ... and "std";
- rsl-rl-lib 5.x: "actor_state_dict" with "mlp.0.weight", ... and "obs_normalizer._mean" / "._std".
Layer sizes come from the tensor shapes; an activation sits between consecutive Linear layers (their
Sequential indices skip one), of the type given by `activation` (rsl_rl's default is ELU).

Every checkpoint is untrusted input: torch.load(weights_only=True), so a pickle cannot run code.
"""

from __future__ import annotations

import pickle
import re
import warnings
import zipfile
from pathlib import Path

import torch
from torch import nn

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.filekind import KINDS, sniff
from cmr_deploy.learn.nn.foreign import Normalizer, RecurrentActor, load_torchscript, rnn_from_state
from cmr_deploy.learn.nn.models import ACTIVATIONS, ActorCritic, ArchConfig, RecurrentStudent
from cmr_deploy.learn.nn.perceptive import load_perceptive

FORMAT = 1


def read(path: str | Path) -> dict:
    """torch.load(weights_only=True) with one-line errors for missing, truncated or unsafe files."""
    path = Path(path)
    kind = sniff(path)
    if kind == "missing":
        raise CmrError(f"checkpoint not found: {path}")
    if kind == "onnx":
        raise CmrError(f"{path}: is an ONNX model, not a checkpoint (run it with cmr-sim2sim --policy {path})")
    if kind == "torchscript":
        raise CmrError(f"{path}: is a TorchScript archive; cmr-export reads torch checkpoints (state dicts)")
    if kind == "pickle":
        raise CmrError(
            f"{path}: is {KINDS[kind]}, not a torch zip checkpoint; refused without unpickling "
            "(re-save it with torch.save from a current torch)"
        )
    if kind != "checkpoint":
        raise CmrError(f"checkpoint {path}: is {KINDS[kind]}, expected a torch checkpoint (.pt)")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obj = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", str(e))
        what = f"it references {found.group(1)}" if found else one_line(e, 120)
        raise CmrError(
            f"checkpoint {path}: refused to unpickle, it holds more than tensors and plain containers ({what})"
        ) from None
    except (RuntimeError, EOFError, zipfile.BadZipFile, ValueError, OSError) as e:
        raise CmrError(f"checkpoint {path}: not a readable torch checkpoint ({one_line(e, 160)})") from None
    if not isinstance(obj, dict):
        raise CmrError(f"checkpoint {path}: expected a dict at the top level, found {type(obj).__name__}")
    return obj


def save(
    path: str | Path,
    model: nn.Module,
    contract: PolicyContract,
    optimizer=None,
    it: int = 0,
    infos=None,
    arch: dict | None = None,
):
    """Write a project checkpoint atomically (every trainer's one writer). `arch`: the architecture's
    description when the model is not an ActorCritic (the perceptive teacher's layers)."""
    import io

    from cmr_deploy.core.fileio import atomic_write_bytes

    buf = io.BytesIO()
    torch.save(
        {
            "model_state_dict": model.state_dict(),
            "optimizer_state_dict": optimizer.state_dict() if optimizer is not None else {},
            "iter": it,
            "infos": infos or {},
            "cmr": {"format": FORMAT, "arch": arch or model.cfg.to_dict(), "contract": contract.to_dict()},
        },
        buf,
    )
    atomic_write_bytes(path, buf.getvalue())


def _load_state(module: nn.Module, state: dict, where: str) -> None:
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as e:
        msg = one_line(e, 400).replace("Error(s) in loading state_dict for ", "")
        raise CmrError(f"{where}: weights do not fit the architecture ({msg})") from None


def load_project(obj: dict, where: str, contract: PolicyContract | None = None) -> tuple[ActorCritic, PolicyContract]:
    """Rebuild an ActorCritic from a project checkpoint dict."""
    meta = obj["cmr"]
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CmrError(
            f"{where}: 'cmr' entry has format {meta.get('format') if isinstance(meta, dict) else meta!r}, "
            f"expected {FORMAT}"
        )
    for key in ("arch", "contract"):
        if key not in meta:
            raise CmrError(f"{where}: missing key 'cmr.{key}'")
    if "model_state_dict" not in obj:
        raise CmrError(f"{where}: missing key 'model_state_dict'")
    try:
        cfg = contract_mod.from_table(ArchConfig, meta["arch"], "'cmr.arch'")
    except CmrError as e:
        raise CmrError(f"{where}: {e}") from None
    if contract is None:
        try:
            contract = contract_mod.from_dict(meta["contract"])
        except CmrError as e:
            raise CmrError(f"{where}: {e}") from None
    _check_sizes(cfg.obs_dim, cfg.act_dim, contract, where)
    model = ActorCritic(cfg)
    _load_state(model, obj["model_state_dict"], where)
    return model.eval(), contract


def _check_sizes(obs_dim: int, act_dim: int, contract: PolicyContract, where: str) -> None:
    if obs_dim != contract.obs_dim:
        parts = ", ".join(f"{t.name} {contract.term_dim(t.name)}" for t in contract.terms)
        raise CmrError(
            f"{where}: network takes {obs_dim} observations, contract terms sum to {contract.obs_dim} ({parts})"
        )
    if act_dim != len(contract.action_joints):
        raise CmrError(
            f"{where}: network outputs {act_dim} actions, contract has {len(contract.action_joints)} action joints"
        )


def mlp_from_state(state: dict, prefix: str, activation: str, where: str) -> nn.Sequential:
    """Rebuild an nn.Sequential of Linear + activation from `prefix{i}.weight/bias` tensors."""
    if activation not in ACTIVATIONS:
        raise CmrError(f"unknown activation '{activation}' (known: {', '.join(ACTIVATIONS)})")
    pat = re.compile(rf"^{re.escape(prefix)}(\d+)\.weight$")
    idx = sorted(int(m.group(1)) for k in state if (m := pat.match(k)))
    if not idx:
        raise CmrError(f"{where}: no '{prefix}0.weight' (expected an MLP under '{prefix}')")
    layers: list[nn.Module] = []
    prev_out = None
    for n, i in enumerate(idx):
        w = state[f"{prefix}{i}.weight"]
        b = state.get(f"{prefix}{i}.bias")
        if w.ndim != 2 or b is None or b.shape != (w.shape[0],):
            raise CmrError(
                f"{where}: '{prefix}{i}' has weight {tuple(w.shape)} and bias "
                f"{None if b is None else tuple(b.shape)}, expected [out, in] and [out]"
            )
        if prev_out is not None and w.shape[1] != prev_out:
            raise CmrError(
                f"{where}: '{prefix}{i}.weight' takes {w.shape[1]} inputs, the layer before gives {prev_out}"
            )
        lin = nn.Linear(w.shape[1], w.shape[0])
        with torch.no_grad():
            lin.weight.copy_(w)
            lin.bias.copy_(b)
        if n > 0:
            if i - idx[n - 1] < 2:
                raise CmrError(f"{where}: '{prefix}{idx[n - 1]}' and '{prefix}{i}' have no activation between them")
            layers.append(ACTIVATIONS[activation]())
        layers.append(lin)
        prev_out = w.shape[0]
    return nn.Sequential(*layers)


def load_any(path: str | Path, contract: PolicyContract | None = None, activation: str = "elu"):
    """(module, contract, kind): module(obs) -> action or (action, latent)."""
    where = str(path)
    obj = read(path)
    meta = obj.get("cmr")
    if (
        isinstance(meta, dict)
        and isinstance(meta.get("arch"), dict)
        and meta["arch"].get("method") == "perceptive-teacher"
    ):
        model, contract = load_perceptive(obj, where)
        return model, contract, "cmr-deploy perceptive teacher"
    if "cmr" in obj:
        model, contract = load_project(obj, where, contract)
        return model, contract, f"cmr-deploy {model.cfg.method}"
    if contract is None:
        raise CmrError(f"{where}: not a cmr-deploy checkpoint (no 'cmr' entry); give its contract with --contract")
    if "actor_state_dict" in obj:  # rsl-rl-lib 5.x
        state = obj["actor_state_dict"]
        net = mlp_from_state(state, "mlp.", activation, where)
        if "obs_normalizer._mean" in state:
            if "obs_normalizer._std" not in state:
                raise CmrError(f"{where}: missing key 'obs_normalizer._std'")
            net = nn.Sequential(Normalizer(state["obs_normalizer._mean"], state["obs_normalizer._std"]), net)
        kind = "rsl-rl-lib actor"
    elif "model_state_dict" in obj:  # legged_gym / HIMLoco, and rsl_rl's ActorCriticRecurrent
        state = obj["model_state_dict"]
        net = mlp_from_state(state, "actor.", activation, where)
        kind = "rsl_rl actor-critic"
        if any(k.startswith("memory_a.rnn.") for k in state):
            rnn = rnn_from_state(state, "memory_a.rnn.", where)
            if io_sizes(net)[0] != rnn.hidden_size:
                raise CmrError(f"{where}: the actor takes {io_sizes(net)[0]} inputs, the {type(rnn).__name__} "
                               f"gives {rnn.hidden_size}")
            net = RecurrentActor(rnn, net).eval()
            _check_sizes(*io_sizes(net), contract, where)
            return net, contract, f"rsl_rl ActorCriticRecurrent ({type(rnn).__name__})"
    else:
        raise CmrError(f"{where}: missing key 'model_state_dict' (or 'actor_state_dict', or 'cmr')")
    _check_sizes(*io_sizes(net), contract, where)
    return net.eval(), contract, kind


def io_sizes(net: nn.Module) -> tuple[int, int]:
    """(observations in, actions out) of a rebuilt actor: its RNN's input (a RecurrentActor) or its
    first Linear's, and its last Linear's output."""
    lins = [m for m in net.modules() if isinstance(m, nn.Linear)]
    rnn = getattr(net, "rnn", None)
    return (rnn.input_size if rnn is not None else lins[0].in_features), lins[-1].out_features


def load_for_export(path: str | Path, contract: PolicyContract | None = None, activation: str = "elu"):
    """(module, contract, kind, reference): `reference` is what parity compares with - the
    TorchScript archive itself for TorchScript files, else the rebuilt module."""
    where = str(path)
    if sniff(path) != "torchscript":
        net, contract, kind = load_any(path, contract, activation)
        if isinstance(net, ActorCritic) and net.cfg.memory:  # a student with memory exports with its state
            net = RecurrentStudent(net).eval()
        return net, contract, kind, net
    if contract is None:
        raise CmrError(f"{where}: a TorchScript archive holds no contract; give it with --contract FILE.toml")
    net, script, kind = load_torchscript(path, where)
    _check_sizes(*io_sizes(net), contract, where)
    return net, contract, kind, script
