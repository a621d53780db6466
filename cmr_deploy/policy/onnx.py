"""An ONNX policy run with onnxruntime: its contract, recurrent state and optional latent output."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.frameworks.built import FrameworkTable


def _shape(value_info) -> list:
    return [d if isinstance(d, int) else None for d in value_info.shape]


CHECK_ROWS = (2, 5, 16)  # batch sizes at which a rewritten fixed-batch model must equal row-by-row runs


def _dynamic_batch(path: Path, opts, session, inputs: dict, outputs: dict):
    """(session, (inputs, outputs)) of the model at `path` with its fixed batch dimension of 1 made
    dynamic (models exported from a batch-1 example, as legged_gym's and many Isaac Lab exports are),
    or None where the rewritten graph does not run or differs from the original row by row: it must
    give, bit for bit, what the given model gives one observation at a time (so a batched episode's
    results stay the ones it has alone), at CHECK_ROWS rows of distinct observations."""
    import onnx
    import onnxruntime as ort

    try:
        model = onnx.load(str(path))
        for v in (*model.graph.input, *model.graph.output):
            dims = v.type.tensor_type.shape.dim
            if dims:
                dims[0].ClearField("dim_value")
                dims[0].dim_param = "batch"
        del model.graph.value_info[:]  # inferred intermediate shapes carry the batch of one
        batched = ort.InferenceSession(model.SerializeToString(), opts, providers=["CPUExecutionProvider"])
        rng = np.random.default_rng(0)
        for n in CHECK_ROWS:
            feed = {k: rng.normal(0.0, 1.0, (n, *v[1:])).astype(np.float32) for k, v in inputs.items()}
            many = batched.run(None, feed)
            rows = [session.run(None, {k: x[i : i + 1] for k, x in feed.items()}) for i in range(n)]
            for j, out in enumerate(many):
                if out.shape[0] != n or not np.array_equal(out, np.concatenate([r[j] for r in rows])):
                    return None
    except Exception:  # a graph that hard-codes its batch (a Reshape to (1, -1), ...) stays unbatched
        return None
    return batched, tuple({k: [None, *v[1:]] for k, v in io.items()} for io in (inputs, outputs))


class OnnxPolicy:
    """Load an ONNX policy, read or take its contract, validate I/O shapes, run one step at a time
    for a batch of n instances (n > 1 needs a dynamic batch dimension, or a fixed one of 1 that
    `_dynamic_batch` can make dynamic without changing a number)."""

    def __init__(
        self,
        path: str | Path,
        contract: PolicyContract | dict | None = None,
        threads: int = 1,
        contract_source: str | None = None,
        batch: int = 1,
    ):
        """`contract`: a contract, or a TOML table (complete, or the keys another framework's
        metadata lacks; `contract_source` names it in errors), or None (read the metadata)."""
        import onnxruntime as ort

        path = Path(path)
        if path.is_dir():
            raise CmrError(f"policy file {path}: is a folder, expected an ONNX model")
        if not path.is_file():
            raise CmrError(f"policy file not found: {path}")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.log_severity_level = 3
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as e:
            from cmr_deploy.core.filekind import KINDS, sniff

            kind = sniff(path)
            if kind in ("checkpoint", "torchscript"):
                raise CmrError(f"policy file {path}: is {KINDS[kind]}; export it first: cmr-export {path}") from None
            what = "an ONNX model that onnxruntime cannot load" if kind == "onnx" else KINDS[kind]
            raise CmrError(f"policy file {path}: is {what}, expected an ONNX model ({one_line(e, 160)})") from None
        self.path = path
        self.contract_source = contract_source  # the --contract file, None: the ONNX metadata alone
        meta = self.session.get_modelmeta().custom_metadata_map
        inputs = {i.name: _shape(i) for i in self.session.get_inputs()}
        outputs = {o.name: _shape(o) for o in self.session.get_outputs()}
        if isinstance(contract, FrameworkTable):  # a deploy config names no tensor: the model's names
            contract = contract.with_model_io(meta.get(contract_mod.METADATA_KEY), inputs, outputs)
        self.framework = None
        if contract is None and contract_mod.METADATA_KEY in meta:
            try:
                contract = contract_mod.from_json(meta[contract_mod.METADATA_KEY], where=str(path))
            except CmrError as e:
                raise CmrError(f"policy file {path}: {e}") from None
        elif contract is None or isinstance(contract, dict):  # another framework's metadata and/or a TOML table
            from cmr_deploy.core.framework_meta import merged_contract_fields

            raw, self.framework = merged_contract_fields(meta, contract, str(path))
            try:
                contract = contract_mod.from_dict(raw)
            except CmrError as e:
                where = contract_source or (f"{self.framework} metadata of {path}" if self.framework else str(path))
                raise CmrError(f"{where}: {e}") from None
        self.contract = contract
        self.metadata = dict(meta)
        contract.validate_io(inputs, outputs)
        extra = set(inputs) - {contract.obs_input} - {r.input for r in contract.recurrent}
        extra -= {contract.motion.time_input} if contract.motion else set()
        if extra:
            raise CmrError(f"policy file {path}: input '{sorted(extra)[0]}' is not described by the contract")
        self.latent_dim = outputs[contract.latent_output][-1] if contract.latent_output else 0
        # batchable: a dynamic first (batch) dimension on every input and output, recurrent state
        # included (cmr-export's [batch, layers, hidden]; a state whose batch axis is not the first, as
        # rsl_rl's (layers, batch, hidden), has a fixed first dimension and runs one instance at a time)
        dims0 = [v[0] if v else 1 for v in (*inputs.values(), *outputs.values())]
        self.batchable = all(not isinstance(d, int) for d in dims0)
        self._io = (inputs, outputs)
        self._single = (self.session, self._io)  # the model as given, for batches of one
        self._batched = (self.session, self._io) if self.batchable else None
        if not self.batchable and not contract.recurrent and all(d == 1 for d in dims0):
            self._batched = _dynamic_batch(path, opts, self.session, inputs, outputs)
            self.batchable = self._batched is not None
        self.set_batch(batch)

    def set_batch(self, n: int) -> None:
        """Bind buffers for n instances at a time (zeroing the recurrent state)."""
        if n != 1 and not self.batchable:
            raise CmrError(f"policy file {self.path}: has a fixed batch dimension; it runs one instance at a time")
        self.n = n
        self.session, self._io = self._single if n == 1 else self._batched
        self._bind(*self._io)
        self.reset()

    def _bind(self, inputs: dict[str, list], outputs: dict[str, list]) -> None:
        """Bind preallocated numpy buffers to the session (IOBinding): no per-step conversions."""
        import onnxruntime as ort

        def buffer(shape: list, what: str) -> np.ndarray:
            dims = [self.n, *shape[1:]]
            if any(not isinstance(d, int) for d in dims):
                raise CmrError(f"policy file {self.path}: {what} has a dynamic non-batch dimension {shape}")
            return np.zeros(dims, dtype=np.float32)

        c = self.contract
        self._obs = buffer(inputs[c.obs_input], f"input '{c.obs_input}'")
        self._action = buffer(outputs[c.action_output], f"output '{c.action_output}'")
        self._latent = buffer(outputs[c.latent_output], f"output '{c.latent_output}'") if c.latent_output else None
        self._state_in = {r.input: buffer(inputs[r.input], f"input '{r.input}'") for r in c.recurrent}
        self._state_out = {r.output: buffer(outputs[r.output], f"output '{r.output}'") for r in c.recurrent}
        self._binding = b = self.session.io_binding()
        self._keep = []  # OrtValues share memory with the numpy buffers; keep them alive

        def bind(name: str, arr: np.ndarray, out: bool) -> None:
            v = ort.OrtValue.ortvalue_from_numpy(arr)
            self._keep.append(v)
            (b.bind_ortvalue_output if out else b.bind_ortvalue_input)(name, v)

        # the session's own run_with_iobinding, without the Python wrapper's per-call checks (which
        # serve WebGPU graph capture); the public call where this onnxruntime lacks the internals
        sess, ortb = getattr(self.session, "_sess", None), getattr(b, "_iobinding", None)
        if sess is not None and ortb is not None and hasattr(sess, "run_with_iobinding"):
            run, opts = sess.run_with_iobinding, ort.RunOptions()
            self._run = lambda: run(ortb, opts)
        else:
            self._run = lambda: self.session.run_with_iobinding(b)
        bind(c.obs_input, self._obs, False)
        bind(c.action_output, self._action, True)
        if c.latent_output:
            bind(c.latent_output, self._latent, True)
        for r in c.recurrent:
            bind(r.input, self._state_in[r.input], False)
            bind(r.output, self._state_out[r.output], True)

    def reset(self, i=slice(None)) -> None:
        """Zero the recurrent state of instances `i` (all by default): the start of their episodes."""
        for v in self._state_in.values():
            v[i] = 0.0

    @property
    def input(self) -> np.ndarray:
        """The bound observation buffer (n, D) float32: write a step's observations here, then `run()`."""
        return self._obs

    def run(self) -> tuple[np.ndarray, np.ndarray | None]:
        """One step on the observations in `input`: (actions (n, A), latents (n, L) or None) as the
        bound output buffers, valid until the next run (the episode loop's path: no copies)."""
        self._run()
        for r in self.contract.recurrent:
            self._state_in[r.input][:] = self._state_out[r.output]
        return self._action, self._latent

    def __call__(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """One step: obs (n, D) float32 -> (actions (n, A), latents (n, L) or None), fresh arrays."""
        self._obs[:] = obs
        action, latent = self.run()
        return action.copy(), (latent.copy() if latent is not None else None)
