"""Training throughput against the physics ceiling, on the same cores in one run.

    python tools/bench_train.py [--iterations 60] [--seconds 20]

(a) raw physics: open-loop mj_step of the project's G1 (4 substeps per policy step, the teacher's
    contract), one process per core, policy steps per second summed over the cores;
(b) collection: samples per second of cmr-train's rollout phase alone (its environments, the
    teacher acting and labelling), from cmr-train's own `collect_per_s`;
(c) end-to-end: samples per second of `cmr-train --method cmr` (16 environments, 2 workers) over
    `--iterations` iterations, wall clock of the training loop.
(d) wall-clock to a walking CMR student is not measured by this tool yet.
Needs ../shared/teachers/ppo_g1_29dof.onnx. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
TEACHER_TOML = ROOT / "tests" / "fixtures" / "teacher_g1_29dof.toml"


def raw_physics(seconds: float) -> float:
    """Policy steps per second of open-loop physics in this process."""
    import mujoco

    from cmr_deploy import contract
    from cmr_deploy.env import G1Env
    from cmr_deploy.terrain import make_terrain

    env = G1Env(contract.load_toml(TEACHER_TOML), make_terrain("flat"))
    m, d = env.model, env.data
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(100):
            mujoco.mj_step(m, d, nstep=env.decimation)
        steps += 100
        if steps % 2000 == 0:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()
    cores = os.cpu_count() or 1
    with mp.get_context("spawn").Pool(cores) as pool:
        raw = sum(pool.map(raw_physics, [a.seconds] * cores))
    print(f"(a) raw physics: {raw:.0f} policy steps/s on {cores} cores")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-c", "from cmr_deploy.cli import train; train()", "--method", "cmr",
               "--iterations", str(a.iterations), "--out", str(Path(tmp) / "bench.pt")]  # fmt: skip
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
    if r.returncode != 0:
        print(r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "cmr-train failed", file=sys.stderr)
        return 1
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("[cmr] it ")]
    collect = [float(m.group(1)) for ln in lines if (m := re.search(r"collect_per_s ([\d.e+]+)", ln))]
    samples = [int(m.group(1)) for ln in lines if (m := re.search(r" samples (\d+) ", ln))]
    end = [float(m.group(1)) for ln in lines if (m := re.search(r" samples \d+ (\d+)/s", ln))]
    coll = float(np.median(collect[1:] or collect))
    e2e = end[-1]
    print(f"(b) collection: {coll:.0f} samples/s (median of cmr-train's collect_per_s)")
    print(f"(c) end-to-end: {e2e:.0f} samples/s ({samples[-1]} samples; process wall {wall:.0f} s with start-up)")
    print("(d) wall-clock to a walking CMR student: not measured by this tool yet")
    print(f"end-to-end {e2e:.0f} samples/s; collection {coll:.0f} samples/s; raw physics {raw:.0f} steps/s; "
          f"ratio X/Z {e2e / raw:.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
