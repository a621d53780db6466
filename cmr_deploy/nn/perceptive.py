"""The perceptive teacher's starting point: the blind teacher exactly, plus a height-map branch that
starts at zero.

`mlp_from_onnx` reads an MLP exported as a chain of Gemm (+ Elu / Relu / Tanh) nodes, as the teacher
in ../shared is, back into torch with the same weights (checked against onnxruntime by the tests).
`PerceptiveActor` adds to the first layer's pre-activation a branch over the height map whose output
layer is zero-initialized: at initialization its action equals the blind teacher's bit for bit
(it adds exact zeros; tested), and PPO fine-tuning can then learn to use the map.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from cmr_deploy.errors import CmrError

ONNX_ACTIVATIONS = {"Elu": nn.ELU, "Relu": nn.ReLU, "Tanh": nn.Tanh}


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
