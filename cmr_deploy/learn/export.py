"""cmr-export: a checkpoint becomes one self-contained ONNX file with its contract, checked for parity.

Inputs and outputs: `obs` [batch, obs_dim] -> `action` [batch, act_dim] (the deterministic action),
plus `latent` [batch, latent_dim] for CMR (phi(s)) and HIM (z). Metadata: `cmr_contract` (JSON),
`cmr_checkpoint_sha256`, `cmr_export_time` (UTC, ISO 8601), `cmr_deploy_version`, `cmr_source`.
Parity: max |torch - onnxruntime| / max(1, max |torch|) (absolute for outputs of order one, relative
for larger ones, since fp32 rounding grows with magnitude and differs between CPUs' kernels) over 1000
random observations and over observations recorded from a short MuJoCo rollout, for every output;
above the tolerance nothing is written.
"""

from __future__ import annotations

import datetime
import json
import logging
import os
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import onnx
import torch
from torch import nn

from cmr_deploy import __version__
from cmr_deploy.core.contract import METADATA_KEY, PolicyContract, Recurrent
from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import atomic_write_bytes, sha256_file
from cmr_deploy.learn.nn.checkpoint import load_for_export

OPSET = 18
TOLERANCE = 1e-5


def parity_error(ref: np.ndarray, got: np.ndarray) -> float:
    """The parity figure of one output over a set of observations."""
    # e = max |ref - got| / max(1, max |ref|)
    return float(np.max(np.abs(ref - got)) / max(1.0, float(np.max(np.abs(ref)))))


class _Exported(nn.Module):
    """obs -> action (, latent): the deterministic policy."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor):
        return self.net(obs)


@dataclass
class ExportReport:
    path: Path
    kind: str
    outputs: list[str]
    parity: dict[str, dict[str, float]]  # {"random": {"action": err, ...}, "rollout": {...}}


def _export(module: nn.Module, args: tuple, inputs: list[str], outputs: list[str]) -> onnx.ModelProto:
    """Export in memory with torch's exporter (weights embedded, no side .data file); every input's
    first axis is the dynamic batch (the forward's argument names are keys of `dynamic_shapes`)."""
    import inspect

    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    os.environ.setdefault("TORCH_LOGS", "-all")
    batch = torch.export.Dim("batch", min=1, max=4096)
    params = list(inspect.signature(module.forward).parameters)[: len(args)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prog = torch.onnx.export(
            module.eval(),
            args,
            dynamo=True,
            external_data=False,
            input_names=inputs,
            output_names=outputs,
            opset_version=OPSET,
            dynamic_shapes={p: {0: batch} for p in params},
            verbose=False,
        )
    return _without_stack_traces(prog.model_proto)


def _without_stack_traces(model: onnx.ModelProto) -> onnx.ModelProto:
    """Drop the exporter's per-node Python stack traces (`pkg.torch.onnx.stack_trace`): they hold the
    exporting machine's source paths. Module names and scopes stay."""

    def graphs(g: onnx.GraphProto):
        yield g
        for n in g.node:
            for a in n.attribute:
                for sub in ([a.g] if a.HasField("g") else []) + list(a.graphs):
                    yield from graphs(sub)

    for g in graphs(model.graph):
        for n in g.node:
            keep = [(p.key, p.value) for p in n.metadata_props if not p.key.endswith("stack_trace")]
            del n.metadata_props[:]
            for k, v in keep:
                n.metadata_props.add(key=k, value=v)
    return model


def _to_onnx(net: nn.Module, obs_dim: int, outputs: list[str]) -> onnx.ModelProto:
    """obs -> action (, latent)."""
    return _export(_Exported(net), (torch.zeros(2, obs_dim),), ["obs"], outputs)


def _to_onnx_recurrent(net: nn.Module, obs_dim: int) -> onnx.ModelProto:
    """A RecurrentActor: inputs obs and <state>_in, outputs action and <state>_out (state batch-first)."""
    _, layers, hidden = net.state_shape
    states = net.state_names
    args = (torch.zeros(2, obs_dim), *[torch.zeros(2, layers, hidden) for _ in states])
    return _export(net, args, ["obs", *[f"{s}_in" for s in states]], ["action", *[f"{s}_out" for s in states]])


def stateful_parity(reference, net: nn.Module, sess, obs_seq: np.ndarray) -> float:
    """The parity figure (`parity_error`) of the action over a sequence, both from zero state: the reference
    (a TorchScript archive with its state buffers zeroed first, or the rebuilt module with explicit
    state) and onnxruntime feeding its state outputs back."""
    from cmr_deploy.learn.nn.foreign import reset_script_state

    _, layers, hidden = net.state_shape
    states = net.state_names
    if isinstance(reference, torch.jit.ScriptModule):
        reset_script_state(reference)
    torch_state = [torch.zeros(1, layers, hidden) for _ in states]
    ort_state = {f"{s}_in": np.zeros((1, layers, hidden), np.float32) for s in states}
    refs, gots = [], []
    with torch.no_grad():
        for obs in obs_seq:
            x = torch.from_numpy(obs[None].astype(np.float32))
            if isinstance(reference, torch.jit.ScriptModule):
                ref = reference(x)
            else:
                ref, *torch_state = reference(x, *torch_state)
            out = sess.run(
                ["action", *[f"{s}_out" for s in states]], {"obs": obs[None].astype(np.float32), **ort_state}
            )
            ort_state = {f"{s}_in": o for s, o in zip(states, out[1:])}
            refs.append(ref.numpy())
            gots.append(out[0])
    return parity_error(np.concatenate(refs), np.concatenate(gots))


def _torch_outputs(net: nn.Module, obs: np.ndarray) -> list[np.ndarray]:
    with torch.no_grad():
        out = net(torch.from_numpy(obs))
    out = out if isinstance(out, tuple) else (out,)
    return [o.numpy() for o in out]


def rollout_observations(model_bytes: bytes, contract: PolicyContract, steps: int = 150, seed: int = 0) -> np.ndarray:
    """Observations visited when the exported model drives the G1 (flat, noise case I) for `steps`."""
    import onnxruntime as ort

    from cmr_deploy.policy.commands import CommandRanges, sample_schedule
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.noise import NoiseConfig
    from cmr_deploy.sim.terrain import make_terrain

    sess = ort.InferenceSession(model_bytes, providers=["CPUExecutionProvider"])
    env = G1Env(contract, make_terrain("uneven", 0.3, seed), noise=NoiseConfig.from_case("I"))
    rng = np.random.default_rng(seed)
    cmds = sample_schedule(rng, steps, 50, CommandRanges())
    state = {r.input: np.zeros(r.shape, np.float32) for r in contract.recurrent}
    outs = ["action", *[r.output for r in contract.recurrent]]
    obs_log = []
    for t in range(steps):
        obs = env.observe(cmds[t : t + 1], [rng])  # (1, D): one instance
        obs_log.append(obs[0])
        got = sess.run(outs, {"obs": obs, **state})
        state = {r.input: o for r, o in zip(contract.recurrent, got[1:])}
        env.step(got[0])
        if env.fallen()[0]:
            env.reset()
    return np.asarray(obs_log, dtype=np.float32)


def export_checkpoint(
    ckpt: str | Path,
    out: str | Path | None = None,
    contract: PolicyContract | None = None,
    activation: str = "elu",
    tolerance: float = TOLERANCE,
    rollout_steps: int = 150,
) -> ExportReport:
    """Checkpoint -> ONNX with embedded contract; raises CmrError (and writes nothing) on any failure."""
    ckpt = Path(ckpt)
    net, contract, kind, reference = load_for_export(ckpt, contract, activation)
    out = Path(out) if out else Path("export") / f"{ckpt.stem}.onnx"
    if hasattr(net, "state_names"):
        return _export_recurrent(ckpt, out, net, reference, contract, kind, tolerance, rollout_steps)
    probe = _torch_outputs(net, np.zeros((1, contract.obs_dim), np.float32))
    outputs = ["action", "latent"][: len(probe)]
    contract = replace(
        contract,
        obs_input="obs",
        action_output="action",
        latent_output="latent" if len(probe) > 1 else None,
        recurrent=[],
    )
    contract.validate_io({"obs": [None, contract.obs_dim]}, {n: [None, p.shape[-1]] for n, p in zip(outputs, probe)})
    try:
        model = _to_onnx(net, contract.obs_dim, outputs)
    except Exception as e:  # the exporter's own failures, reported in one line
        raise CmrError(f"{ckpt}: ONNX export failed ({one_line(e, 200)})") from None
    doc = (
        f"cmr-deploy export of {ckpt.name} ({kind}). Input 'obs' [batch, {contract.obs_dim}] float32, "
        f"terms in the order of metadata '{METADATA_KEY}'. Output 'action' [batch, {len(contract.action_joints)}]: "
        "joint target = default + action_scale * clip(action)"
        + (f"; 'latent' [batch, {probe[1].shape[-1]}]: the policy's embedding." if len(probe) > 1 else ".")
    )
    data = _finish(model, ckpt, contract, kind, doc)

    import onnxruntime as ort

    sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    sets = {
        "random": rng.normal(0.0, 1.0, (1000, contract.obs_dim)).astype(np.float32),
        "rollout": rollout_observations(data, contract, rollout_steps),
    }
    parity: dict[str, dict[str, float]] = {}
    for name, obs in sets.items():
        ref = _torch_outputs(reference, obs)
        got = sess.run(outputs, {"obs": obs})
        parity[name] = {o: parity_error(r, g) for o, r, g in zip(outputs, ref, got)}
    _write_if_parity(ckpt, out, data, parity, tolerance, "parity")
    return ExportReport(path=out, kind=kind, outputs=outputs, parity=parity)


def _write_if_parity(ckpt: Path, out: Path, data: bytes, parity: dict, tolerance: float, what: str) -> None:
    """Write the model atomically when every parity figure is within tolerance; else write nothing."""
    worst = max(v for d in parity.values() for v in d.values())
    if not worst <= tolerance:
        raise CmrError(
            f"{ckpt}: {what} check failed, max |torch - onnxruntime| / max(1, max |torch|) = {worst:.3g} "
            f"> {tolerance:g} "
            f"({json.dumps(parity)}); nothing written"
        )
    atomic_write_bytes(out, data)


def _finish(model: onnx.ModelProto, ckpt: Path, contract: PolicyContract, kind: str, doc: str) -> bytes:
    """Metadata, doc string, full check; the serialized model."""
    meta = {
        METADATA_KEY: contract.to_json(),
        "cmr_checkpoint_sha256": sha256_file(ckpt),
        "cmr_export_time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "cmr_deploy_version": __version__,
        "cmr_source": kind,
    }
    del model.metadata_props[:]
    for k, v in meta.items():
        model.metadata_props.add(key=k, value=v)
    model.doc_string = doc
    onnx.checker.check_model(model, full_check=True)
    return model.SerializeToString()


def _export_recurrent(ckpt, out, net, reference, contract, kind, tolerance, rollout_steps) -> ExportReport:
    """A recurrent policy: its state explicit in the ONNX graph and in the contract's `recurrent`
    list; parity statefully over a 60-step random sequence and over a MuJoCo rollout."""
    import onnxruntime as ort

    _, layers, hidden = net.state_shape
    contract = replace(
        contract,
        obs_input="obs",
        action_output="action",
        latent_output=None,
        recurrent=[Recurrent(input=f"{s}_in", output=f"{s}_out", shape=[1, layers, hidden]) for s in net.state_names],
    )
    shapes = {f"{s}_{io}": [None, layers, hidden] for s in net.state_names for io in ("in", "out")}
    contract.validate_io(
        {"obs": [None, contract.obs_dim], **{k: v for k, v in shapes.items() if k.endswith("_in")}},
        {"action": [None, len(contract.action_joints)], **{k: v for k, v in shapes.items() if k.endswith("_out")}},
    )
    try:
        model = _to_onnx_recurrent(net, contract.obs_dim)
    except Exception as e:
        raise CmrError(f"{ckpt}: ONNX export failed ({one_line(e, 200)})") from None
    doc = (
        f"cmr-deploy export of {ckpt.name} ({kind}). Input 'obs' [batch, {contract.obs_dim}] float32 and the "
        f"recurrent state {', '.join(f'{s}_in' for s in net.state_names)} [batch, {layers}, {hidden}] (zeros at "
        f"reset); outputs 'action' [batch, {len(contract.action_joints)}] and the next state "
        f"{', '.join(f'{s}_out' for s in net.state_names)}, to feed back."
    )
    data = _finish(model, ckpt, contract, kind, doc)
    sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    parity = {
        "sequence": {"action": stateful_parity(reference, net, sess, rng.normal(0, 1, (60, contract.obs_dim)))},
        "rollout": {
            "action": stateful_parity(reference, net, sess, rollout_observations(data, contract, rollout_steps))
        },
    }
    _write_if_parity(ckpt, out, data, parity, tolerance, "stateful parity")
    return ExportReport(path=out, kind=kind, outputs=["action"], parity=parity)
