"""Benchmark: inference latency of an exported policy, onnxruntime (one thread) against torch.

    python tools/bench/bench_policy.py [MODEL.onnx CHECKPOINT.pt] [--iters 5000]

Without arguments it builds a freshly initialised CMR model (same architecture as the shipped one:
the cost does not depend on the weights' values) and exports it to a temporary file.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from cmr_deploy.core.robot_file import TEACHER_CONTRACT
from cmr_deploy.learn.student_contract import cmr_observation

ROOT = Path(__file__).resolve().parents[2]


def latencies(fn, x, iters: int) -> np.ndarray:
    for _ in range(200):
        fn(x)
    out = np.empty(iters)
    for i in range(iters):
        t0 = time.perf_counter()
        fn(x)
        out[i] = time.perf_counter() - t0
    return out * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", nargs="?", type=Path)
    ap.add_argument("checkpoint", nargs="?", type=Path)
    ap.add_argument("--iters", type=int, default=5000)
    args = ap.parse_args()
    from cmr_deploy.core import contract as C
    from cmr_deploy.learn.export import export_checkpoint
    from cmr_deploy.learn.nn import checkpoint
    from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig

    tmp = Path(tempfile.mkdtemp())
    if args.model is None:
        c = cmr_observation(C.load_toml(TEACHER_CONTRACT))
        torch.manual_seed(0)
        args.checkpoint = tmp / "cmr.pt"
        checkpoint.save(args.checkpoint, ActorCritic(ArchConfig.from_contract("cmr", c)), c)
        args.model = export_checkpoint(args.checkpoint, tmp / "cmr.onnx", rollout_steps=10).path
    net, contract, _ = checkpoint.load_any(args.checkpoint)
    torch.set_num_threads(1)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(args.model), opts, providers=["CPUExecutionProvider"])
    names = [o.name for o in sess.get_outputs()]
    print(f"model {args.model.name}: obs {contract.obs_dim}, outputs {names}, one thread")
    print(f"{'runtime':<14} {'batch':>5} {'median us':>10} {'p99 us':>10} {'us/sample':>10}")
    for batch in (1, 64):
        x = np.random.default_rng(0).normal(size=(batch, contract.obs_dim)).astype(np.float32)
        xt = torch.from_numpy(x)

        def run_ort(v):
            return sess.run(names, {"obs": v})

        def run_torch(v):
            with torch.inference_mode():
                return net(v)

        for label, fn, arg in (("onnxruntime", run_ort, x), ("torch", run_torch, xt)):
            lat = latencies(fn, arg, args.iters if batch == 1 else args.iters // 10)
            med, p99 = np.median(lat), np.quantile(lat, 0.99)
            print(f"{label:<14} {batch:>5} {med:>10.1f} {p99:>10.1f} {med / batch:>10.2f}")
    print("target: onnxruntime batch 1 median <= 100 us")


if __name__ == "__main__":
    main()
