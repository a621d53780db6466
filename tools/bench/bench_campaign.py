"""Benchmark: campaign throughput (episodes per minute) with 1 and 2 worker processes.

python tools/bench/bench_campaign.py [--policy export/cmr_g1_29dof.onnx] [--episodes 8] [--duration 10]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cmr_deploy.sim.mjcf import DEFAULT_ROBOT
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.study.campaign import make_jobs, run_campaign

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=ROOT / "export" / "cmr_g1_29dof.onnx")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--duration", type=float, default=10.0)
    args = ap.parse_args()
    jobs = make_jobs(
        [args.policy],
        None,
        DEFAULT_ROBOT,
        ["flat", "uneven"],
        [NoiseConfig.from_case("I")],
        [0],
        args.episodes,
        args.duration,
        4.0,
        0.5,
    )
    rates = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        res = run_campaign(jobs, workers=workers)
        wall = time.perf_counter() - t0
        rates[workers] = len(jobs) / wall * 60
        sim = sum(e["episode_length"] for r in res["runs"] for e in r["episodes"])
        print(
            f"workers {workers}: {len(jobs)} episodes ({sim:.0f} s simulated) in {wall:.1f} s "
            f"= {rates[workers]:.1f} episodes/min"
        )
    print(f"speed-up with 2 workers: {rates[2] / rates[1]:.2f}x (target >= 1.8x; includes process start-up)")


if __name__ == "__main__":
    main()
