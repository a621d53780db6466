"""Tiny ONNX policies built with onnx.helper, so tests need no trained model."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from cmr_deploy.core.contract import METADATA_KEY, PolicyContract


def linear_policy(
    path: Path,
    contract: PolicyContract | None,
    weight: np.ndarray | None = None,
    latent_dim: int = 0,
    obs_dim: int | None = None,
    act_dim: int | None = None,
    latent_weight: np.ndarray | None = None,
    batch: int | str = "batch",
    pin_batch: bool = False,
    output: str = "action",
) -> Path:
    """action = obs @ weight (zeros by default); optional latent = tanh(obs @ W2); contract in metadata.
    `batch`: the first dimension of inputs and outputs (1: fixed, as a batch-1 export declares it);
    `pin_batch`: the action passes a Reshape to (1, A), a graph that hard-codes its batch of one;
    `output`: the action output's name (Isaac Lab's exporter calls it actions)."""
    obs_dim = obs_dim or contract.obs_dim
    act_dim = act_dim or len(contract.action_joints)
    w = np.zeros((obs_dim, act_dim), np.float32) if weight is None else weight.astype(np.float32)
    inits = [numpy_helper.from_array(w, "W")]
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["a0" if pin_batch else output])]
    if pin_batch:
        inits.append(numpy_helper.from_array(np.array([1, act_dim], np.int64), "pinned"))
        nodes.append(helper.make_node("Reshape", ["a0", "pinned"], [output]))
    outputs = [helper.make_tensor_value_info(output, TensorProto.FLOAT, [batch, act_dim])]
    if latent_weight is not None:  # a linear latent: latent = obs @ latent_weight
        latent_dim = latent_weight.shape[1]
        inits.append(numpy_helper.from_array(latent_weight.astype(np.float32), "W2"))
        nodes.append(helper.make_node("MatMul", ["obs", "W2"], ["latent"]))
    elif latent_dim:
        w2 = np.random.default_rng(0).normal(0, 0.1, (obs_dim, latent_dim)).astype(np.float32)
        inits.append(numpy_helper.from_array(w2, "W2"))
        nodes += [helper.make_node("MatMul", ["obs", "W2"], ["z"]), helper.make_node("Tanh", ["z"], ["latent"])]
    if latent_dim:
        outputs.append(helper.make_tensor_value_info("latent", TensorProto.FLOAT, [batch, latent_dim]))
    graph = helper.make_graph(
        nodes,
        "linear_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [batch, obs_dim])],
        outputs,
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if contract is not None:
        if latent_dim:
            contract = dataclasses.replace(contract, latent_output="latent")
        helper.set_model_props(model, {METADATA_KEY: contract.to_json()})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def nan_on_command_policy(path: Path, contract: PolicyContract, vx_above: float) -> Path:
    """action = 0 until the commanded vx in the observation exceeds `vx_above`, NaN from then on
    (0 * log(vx_above - vx)): a policy that goes non-finite mid-run, on the cue of a command script."""
    a, _ = contract.term_slices()["command_lin_vel"]
    scale = float(np.atleast_1d(next(t.scale for t in contract.terms if t.name == "command_lin_vel"))[0])
    obs_dim, act_dim = contract.obs_dim, len(contract.action_joints)
    inits = [
        numpy_helper.from_array(np.zeros((obs_dim, act_dim), np.float32), "W"),
        numpy_helper.from_array(np.array([a], np.int64), "start"),
        numpy_helper.from_array(np.array([a + 1], np.int64), "end"),
        numpy_helper.from_array(np.array([1], np.int64), "axis"),
        numpy_helper.from_array(np.array(vx_above * scale, np.float32), "edge"),
        numpy_helper.from_array(np.array(0.0, np.float32), "zero"),
    ]
    nodes = [
        helper.make_node("MatMul", ["obs", "W"], ["a0"]),
        helper.make_node("Slice", ["obs", "start", "end", "axis"], ["vx"]),
        helper.make_node("Sub", ["edge", "vx"], ["room"]),
        helper.make_node("Log", ["room"], ["lg"]),  # NaN once room < 0 (-inf at 0: 0 * -inf is NaN)
        helper.make_node("Mul", ["lg", "zero"], ["poison"]),
        helper.make_node("Add", ["a0", "poison"], ["action"]),
    ]
    graph = helper.make_graph(nodes, "nan_on_command", [helper.make_tensor_value_info("obs", TensorProto.FLOAT,
                              ["batch", obs_dim])], [helper.make_tensor_value_info("action", TensorProto.FLOAT,
                              ["batch", act_dim])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, {METADATA_KEY: contract.to_json()})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path
