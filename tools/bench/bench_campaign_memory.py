"""Benchmark: a campaign worker's peak memory (RSS) over many environments, with its caches bounded
(campaign.Lru, the shipped sizes) and unbounded (as before issue #61: every policy and environment kept).

Each case runs in a process of its own (its peak RSS its own): one worker, JOBS episodes of DURATION s,
each on an environment of its own (a seed of its own on uneven ground, so nothing is reused).

nice -n 10 python tools/bench/bench_campaign_memory.py [--jobs 200] [--duration 0.1] [--out FILE.json]
(default results/bench_campaign/memory.json)
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

from cmr_deploy.core.fileio import atomic_write_json

ROOT = Path(__file__).resolve().parents[2]
UNBOUNDED = 10**9


def child(jobs: int, duration: float, policy: Path, size: int | None) -> dict:
    """One case, in this process: the campaign, then its peak RSS and what stayed cached."""
    from cmr_deploy.sim.noise import NoiseConfig
    from cmr_deploy.study import campaign
    from cmr_deploy.study.campaign import jobs as worker  # the caches' module

    if size is not None:
        worker._POLICIES.size = worker._ENVS.size = size
    todo = campaign.make_jobs([policy], None, None, ["uneven"], [NoiseConfig()], range(jobs), 1, duration, 4.0, [0.5])
    rss, now, trimmed = [], [], []
    page = os.sysconf("SC_PAGE_SIZE") / 2**20
    current = lambda: round(int(Path("/proc/self/statm").read_text().split()[1]) * page, 1)  # noqa: E731
    t0 = time.perf_counter()
    for k in range(0, len(todo), 50):  # RSS after every 50 jobs: how it grows
        campaign.run_campaign(todo[k : k + 50])
        rss.append(round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1))
        now.append(current())
        ctypes.CDLL("libc.so.6").malloc_trim(0)  # glibc's free heap back to the system: what is still held
        trimmed.append(current())
    sizes = f"policies {worker._POLICIES.size}, envs {worker._ENVS.size}"
    return {
        "cache": "unbounded" if size == UNBOUNDED else sizes,
        "jobs": len(todo),
        "peak_rss_mib": rss[-1],
        "peak_rss_mib_every_50_jobs": rss,
        "rss_mib_every_50_jobs": now,  # the current RSS, which holds glibc's free heap too
        "rss_after_malloc_trim_mib_every_50_jobs": trimmed,  # what the process still holds
        "environments_cached_at_end": len(worker._ENVS),
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=ROOT / "export" / "cmr_g1_29dof.onnx")
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--duration", type=float, default=0.1)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench_campaign" / "memory.json")
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)  # a cache size, or 0: shipped
    a = ap.parse_args()
    if a.child is not None:
        print(json.dumps(child(a.jobs, a.duration, a.policy, a.child or None)))
        return
    cases = []
    for size in (0, UNBOUNDED):
        cmd = [sys.executable, __file__, "--child", str(size), "--jobs", str(a.jobs), "--duration", str(a.duration),
               "--policy", str(a.policy)]
        r = subprocess.run(cmd, capture_output=True, text=True, check=True)
        cases.append(json.loads(r.stdout.strip().splitlines()[-1]))
        print(cases[-1])
    out = {
        "what": __doc__.splitlines()[0],
        "policy": a.policy.name,
        "duration_s": a.duration,
        "cases": cases,
        "bounded_saves_mib": round(cases[1]["peak_rss_mib"] - cases[0]["peak_rss_mib"], 1),
        "run": f"nice -n 10 python tools/bench/bench_campaign_memory.py --jobs {a.jobs} --duration {a.duration:g}",
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
    }
    atomic_write_json(a.out, out)  # strict JSON: a NaN as null with its reason
    print(f"peak RSS bounded {cases[0]['peak_rss_mib']} MiB, unbounded {cases[1]['peak_rss_mib']} MiB -> {a.out}")


if __name__ == "__main__":
    main()
