"""The teacher DAgger imitates, acting on a whole batch of environments at once.

- A feed-forward ONNX MLP (the 29-DOF Holosoma teacher): its Gemm weights read into torch (batched,
  as before; `nn.perceptive.mlp_from_onnx`).
- A recurrent ONNX policy (unitree_rl_gym's 12-DOF LSTM, exported by cmr-export): onnxruntime through
  `OnnxPolicy`, the same runner cmr-sim2sim uses, with one LSTM state per environment, zeroed when that
  environment's episode restarts (`reset(i)`).

Its contract: `teacher_contract` when given (a TOML contract or a deploy config), else the ONNX's own
metadata (a cmr-export export carries it, recurrent state included).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from cmr_deploy.core.contract import METADATA_KEY, PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks.source import load_contract_file
from cmr_deploy.learn.nn.perceptive import mlp_from_onnx
from cmr_deploy.policy.onnx import OnnxPolicy


def teacher_contract(teacher: str, contract_path: str) -> PolicyContract:
    """The teacher's contract: the file given, else its ONNX metadata (one line when it has none)."""
    for p in (teacher, contract_path):
        if p and Path(p).is_dir():
            raise CmrError(f"{p}: is a folder, expected a file")
        if p and not Path(p).is_file():
            raise CmrError(f"file not found: {p}")
    if contract_path:
        return load_contract_file(contract_path)
    pol = OnnxPolicy(teacher)
    if pol.framework is not None:
        raise CmrError(f"teacher {teacher}: its metadata is not a complete contract; give --teacher-contract FILE")
    return pol.contract


def carries_contract(teacher: str) -> bool:
    """Whether the teacher ONNX holds a cmr-deploy contract in its metadata (a cmr-export export does)."""
    import onnx

    try:
        model = onnx.load(str(teacher), load_external_data=False)
    except Exception:  # not readable as ONNX: OnnxPolicy says so in one line later
        return False
    return any(p.key == METADATA_KEY for p in model.metadata_props)


class Teacher:
    """teacher(obs (E, D) float32) -> actions (E, A) float32; reset(i) at environment i's episode start."""

    def __init__(self, path: str, contract: PolicyContract, n_envs: int):
        self.contract = contract
        self.recurrent = bool(contract.recurrent)
        if self.recurrent:
            self._policy = OnnxPolicy(path, contract, batch=n_envs)
        else:
            self._mlp = mlp_from_onnx(path).eval()  # the ONNX teacher's weights, batched in torch

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self.recurrent:
            return self._policy(obs)[0]
        with torch.inference_mode():
            return self._mlp(torch.from_numpy(obs)).numpy()

    def reset(self, i) -> None:
        """Zero environment(s) i's recurrent state (nothing to do for a feed-forward teacher)."""
        if self.recurrent:
            self._policy.reset(i)
