"""Benchmark: cmr-sim2sim with a Rerun .rrd recording against the same run without, in one process.

    python tools/bench/bench_record.py [--policy FILE.onnx --contract FILE.toml] [--episodes 3] [--duration 20]

Prints wall times, their ratio (target <= 1.3) and the .rrd size per simulated minute.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.record import RerunRecorder
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.noise import NoiseConfig

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_POLICY = ROOT / "export" / "cmr_g1_29dof.onnx"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=DEFAULT_POLICY)
    ap.add_argument("--contract", type=Path)
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    contract = contract_mod.load_toml(args.contract) if args.contract else None
    policy = OnnxPolicy(args.policy, contract)
    cfg = RunConfig(episodes=args.episodes, duration=args.duration, terrain="uneven", noise=NoiseConfig.from_case("I"))
    plain, recorded, size, sim_s = [], [], 0, 0.0
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        res = evaluate(policy, cfg)
        plain.append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as d:
            rrd = Path(d) / "run.rrd"
            t0 = time.perf_counter()
            rec = RerunRecorder(rrd=rrd)
            evaluate(policy, cfg, recorder=rec)
            rec.close()
            recorded.append(time.perf_counter() - t0)
            size = rrd.stat().st_size
        sim_s = sum(e["episode_length"] for e in res["episodes"])
    tp, tr = min(plain), min(recorded)
    print(f"policy {args.policy.name}, {args.episodes} episodes x {args.duration:g} s, uneven, noise case I")
    print(f"without recording   {tp:7.2f} s")
    print(f"with .rrd           {tr:7.2f} s")
    print(f"ratio               {tr / tp:7.2f}   (target <= 1.3)")
    print(
        f"rrd size            {size / 1e6:7.2f} MB for {sim_s:.0f} s simulated = {size / 1e6 / (sim_s / 60):.2f} MB/min"
    )


if __name__ == "__main__":
    main()
