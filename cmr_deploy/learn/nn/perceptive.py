"""The perceptive teacher's starting point: the blind teacher exactly, plus a height-map branch that
starts at zero.

`mlp_from_onnx` reads an MLP exported as a chain of Gemm (+ Elu / Relu / Tanh) nodes, as the teacher
in ../shared is, back into torch with the same weights (checked against onnxruntime by the tests).
`PerceptiveActor` adds to the first layer's pre-activation a branch over the height map whose output
layer is zero-initialized: at initialization its action equals the blind teacher's bit for bit
(it adds exact zeros; tested), and PPO fine-tuning can then learn to use the map.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from torch import nn

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError

ONNX_ACTIVATIONS = {"Elu": nn.ELU, "Relu": nn.ReLU, "Tanh": nn.Tanh}
PRIVILEGED = 3 + 1 + 2 + 2  # the critic's extras: base linear velocity (body), base height, foot contacts, foot heights


def mlp_from_onnx(path: str | Path) -> nn.Sequential:
    """The Linear/activation chain of an ONNX MLP (Gemm nodes with their initializers)."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(path))
    inits = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    layers: list[nn.Module] = []
    for node in model.graph.node:
        if node.op_type == "Gemm":
            attrs = {a.name: onnx.helper.get_attribute_value(a) for a in node.attribute}
            if attrs.get("transA", 0) or attrs.get("alpha", 1.0) != 1.0 or attrs.get("beta", 1.0) != 1.0:
                raise CmrError(f"{path}: Gemm '{node.name}' with transA/alpha/beta is not a plain Linear")
            w = inits.get(node.input[1])
            b = inits.get(node.input[2]) if len(node.input) > 2 else None
            if w is None:
                raise CmrError(f"{path}: Gemm '{node.name}' has no weight initializer")
            w = torch.from_numpy(w.copy()).float()
            w = w if attrs.get("transB", 0) else w.T  # Linear keeps [out, in]
            lin = nn.Linear(w.shape[1], w.shape[0], bias=b is not None)
            with torch.no_grad():
                lin.weight.copy_(w)
                if b is not None:
                    lin.bias.copy_(torch.from_numpy(b.copy()).float())
            layers.append(lin)
        elif node.op_type in ONNX_ACTIVATIONS:
            act = ONNX_ACTIVATIONS[node.op_type]()
            alpha = [onnx.helper.get_attribute_value(a) for a in node.attribute if a.name == "alpha"]
            if alpha and isinstance(act, nn.ELU):
                act.alpha = float(alpha[0])
            layers.append(act)
        else:
            raise CmrError(f"{path}: node {node.op_type} '{node.name}' is not part of a Gemm MLP")
    if not layers or not isinstance(layers[0], nn.Linear):
        raise CmrError(f"{path}: no Gemm MLP found")
    return nn.Sequential(*layers)


class PerceptiveActor(nn.Module):
    """action = teacher(obs) with the first layer's pre-activation plus branch(height_map); the
    branch's last Linear starts at zero, so at initialization the action is the teacher's."""

    def __init__(self, teacher: nn.Sequential, map_dim: int, hidden: tuple[int, ...] = (128, 64)):
        super().__init__()
        self.first, self.rest = teacher[0], teacher[1:]
        layers, prev = [], map_dim
        for h in hidden:
            layers += [nn.Linear(prev, h), nn.ELU()]
            prev = h
        out = nn.Linear(prev, self.first.out_features)
        nn.init.zeros_(out.weight)
        nn.init.zeros_(out.bias)
        self.branch = nn.Sequential(*layers, out)

    def forward(self, obs: torch.Tensor, height_map: torch.Tensor) -> torch.Tensor:
        return self.rest(self.first(obs) + self.branch(height_map))


class PerceptivePolicy(nn.Module):
    """Actor (teacher + height-map branch) on obs = [teacher obs, height map]; critic on privileged inputs."""

    def __init__(self, teacher: nn.Sequential, blind_dim: int, map_dim: int, init_std: float):
        super().__init__()
        self.blind_dim = blind_dim
        self.actor = PerceptiveActor(teacher, map_dim)
        act_dim = teacher[-1].out_features
        self.log_std = nn.Parameter(torch.full((act_dim,), math.log(init_std)))
        dims, layers = [blind_dim + map_dim + PRIVILEGED, 512, 256, 128], []
        for a, b in zip(dims[:-1], dims[1:]):
            layers += [nn.Linear(a, b), nn.ELU()]
        self.critic = nn.Sequential(*layers, nn.Linear(dims[-1], 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action (what exports)."""
        return self.actor(obs[..., : self.blind_dim], obs[..., self.blind_dim :])

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        mu = self(obs)
        return torch.distributions.Normal(mu, self.log_std.exp().expand_as(mu))

    def value(self, privileged: torch.Tensor) -> torch.Tensor:
        return self.critic(privileged).squeeze(-1)


def layer_spec(net: nn.Sequential) -> list[list]:
    """The teacher MLP's layers as plain data: ["Linear", in, out] or [activation, alpha or None]."""
    spec = []
    for m in net:
        if isinstance(m, nn.Linear):
            spec.append(["Linear", m.in_features, m.out_features])
        else:
            spec.append([type(m).__name__, float(m.alpha) if isinstance(m, nn.ELU) else None])
    return spec


def mlp_from_spec(spec: list[list], where: str) -> nn.Sequential:
    layers: list[nn.Module] = []
    for entry in spec:
        name = entry[0] if isinstance(entry, list) and entry else None
        if name == "Linear" and len(entry) == 3:
            layers.append(nn.Linear(int(entry[1]), int(entry[2])))
        elif name in ("ELU", "ReLU", "Tanh"):
            layers.append(nn.ELU(alpha=entry[1]) if name == "ELU" and entry[1] is not None else getattr(nn, name)())
        else:
            raise CmrError(f"{where}: 'cmr.arch.layers' entry {entry!r} is not a Linear or an activation")
    return nn.Sequential(*layers)


def load_perceptive(obj: dict, where: str) -> tuple[PerceptivePolicy, PolicyContract]:
    """Rebuild a perceptive teacher from its checkpoint dict (`finetune`'s format)."""
    meta = obj["cmr"]
    arch = meta.get("arch") or {}
    for key in ("layers", "map_dim", "blind_dim"):
        if key not in arch:
            raise CmrError(f"{where}: missing key 'cmr.arch.{key}'")
    contract = contract_mod.from_dict(meta["contract"])
    net = mlp_from_spec(arch["layers"], where)
    policy = PerceptivePolicy(net, int(arch["blind_dim"]), int(arch["map_dim"]), 0.1)
    try:
        policy.load_state_dict(obj["model_state_dict"])
    except (KeyError, RuntimeError) as e:
        raise CmrError(f"{where}: weights do not fit the perceptive teacher ({str(e).splitlines()[0]})") from None
    return policy.eval(), contract
