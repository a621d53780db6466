"""An ONNX policy run with onnxruntime: its contract, recurrent state and optional latent output."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_deploy import contract as contract_mod
from cmr_deploy.contract import PolicyContract
from cmr_deploy.errors import CmrError


def _shape(value_info) -> list:
    return [d if isinstance(d, int) else None for d in value_info.shape]


class OnnxPolicy:
    """Load an ONNX policy, read or take its contract, validate I/O shapes, run one step at a time."""

    def __init__(self, path: str | Path, contract: PolicyContract | None = None, threads: int = 1):
        import onnxruntime as ort

        path = Path(path)
        if not path.is_file():
            raise CmrError(f"policy file not found: {path}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise CmrError(f"policy file {path}: not a loadable ONNX model ({first[:200]})") from None
        self.path = path
        meta = self.session.get_modelmeta().custom_metadata_map
        if contract is None:
            if contract_mod.METADATA_KEY not in meta:
                raise CmrError(
                    f"policy file {path}: no '{contract_mod.METADATA_KEY}' metadata; "
                    "give its contract with --contract FILE.toml"
                )
            try:
                contract = contract_mod.from_json(meta[contract_mod.METADATA_KEY], where=str(path))
            except CmrError as e:
                raise CmrError(f"policy file {path}: {e}") from None
        self.contract = contract
        self.metadata = dict(meta)
        inputs = {i.name: _shape(i) for i in self.session.get_inputs()}
        outputs = {o.name: _shape(o) for o in self.session.get_outputs()}
        contract.validate_io(inputs, outputs)
        extra = set(inputs) - {contract.obs_input} - {r.input for r in contract.recurrent}
        if extra:
            raise CmrError(f"policy file {path}: input '{sorted(extra)[0]}' is not described by the contract")
        self.output_names = [contract.action_output]
        if contract.latent_output:
            self.output_names.append(contract.latent_output)
        self.output_names += [r.output for r in contract.recurrent]
        self.latent_dim = outputs[contract.latent_output][-1] if contract.latent_output else 0
        self.reset()

    def reset(self) -> None:
        """Zero the recurrent state (start of an episode)."""
        self.state = {r.input: np.zeros([1, *r.shape[1:]], dtype=np.float32) for r in self.contract.recurrent}

    def __call__(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """One step: obs (D,) float32 -> (action (A,), latent (L,) or None)."""
        feeds = {self.contract.obs_input: obs[None, :]}
        feeds.update(self.state)
        out = self.session.run(self.output_names, feeds)
        k = 1
        latent = None
        if self.contract.latent_output:
            latent = out[1][0]
            k = 2
        for r, v in zip(self.contract.recurrent, out[k:]):
            self.state[r.input] = v
        return out[0][0], latent
