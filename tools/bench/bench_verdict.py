"""Benchmark of cmr-verdict: (1) the battery's wall time, default and --quick, on shipped exports, against
its stated budgets (10 and 2 minutes on 2 cores); (2) the edge search against a dense grid on the same
axes: every level of the grid run with a fixed number of episodes and judged by the envelope's rule
(falls <= 1 in 16 of them, tracking <= 1.25x the unperturbed run, every level from nominal passing),
and the search's edge and episodes beside it.

    python tools/bench/bench_verdict.py [--policies cmr_g1_29dof,cmr_g1_12dof] [--dense-episodes 32]

Writes results/bench_verdict.json. Do not run it beside other CPU work: the timings are the point.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cmr_deploy.core.fileio import atomic_write_json
from cmr_deploy.evaluate.provenance import git_commit, versions
from cmr_deploy.policy.commands import ranges_for
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.study.verdict import rule
from cmr_deploy.study.verdict.battery import Plan, battery
from cmr_deploy.study.verdict.run import Runner, grid_edge, run_battery

REPO = Path(__file__).resolve().parents[2]
DENSE_AXES = (("action_latency_ms", "high"), ("obs_delay_ms", "high"), ("kp_scale", "low"), ("push_mps", "high"))


def runner_for(path: Path, plan: Plan) -> Runner:
    return Runner(path, None, None, ranges_for({}, [OnnxPolicy(path).contract]), plan)


def timed_battery(path: Path, quick: bool) -> dict:
    plan = Plan.quick() if quick else Plan()
    t = time.monotonic()
    out = run_battery(runner_for(path, plan), battery(quick=quick))
    wall = time.monotonic() - t
    counts = {k: sum(1 for c in out["checks"] if c["verdict"] == k) for k in (rule.PASS, rule.FAIL, rule.OPEN)}
    return {"quick": quick, "wall_s": round(wall, 1), "budget_s": plan.budget_s, "episodes": out["episodes"],
            "budget_spent": out["budget_spent"], "checks": len(out["checks"]), **counts}


def dense_edge(path: Path, axis: str, side: str, n: int) -> dict:
    check = _check(axis, side)
    k = grid_edge(runner_for(path, Plan()), check, n)
    return {"fails_from_index": k, "fails_from": check.levels[k] if k < len(check.levels) else None,
            "episodes": n * len(check.levels)}


def _check(axis: str, side: str):
    return next(c for c in battery() if c.kind == "axis" and c.axis == axis and c.side == side)


def searched_edge(path: Path, axis: str, side: str) -> dict:
    check = _check(axis, side)
    plan = Plan()
    out = run_battery(runner_for(path, plan), [check])["checks"][0]
    m = out["margin"]
    idx = check.levels.index(m["fails_from"]) if m["fails_from"] is not None else len(check.levels)
    return {"fails_from_index": idx, "fails_from": m["fails_from"], "passes_to": m["passes_to"],
            "episodes": out["episodes"], "open_levels": m["open_levels"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policies", default="cmr_g1_29dof,cmr_g1_12dof")
    ap.add_argument("--dense-episodes", type=int, default=32)
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench_verdict.json")
    a = ap.parse_args()
    res = {"batteries": [], "search_vs_dense": [], "versions": versions(), "git_commit": git_commit(),
           "machine": "the 2-core development machine"}
    for name in a.policies.split(","):
        path = REPO / "export" / f"{name}.onnx"
        for quick in (True, False):
            row = {"policy": name, **timed_battery(path, quick)}
            print(row, flush=True)
            res["batteries"].append(row)
        for axis, side in DENSE_AXES:
            d, s = dense_edge(path, axis, side, a.dense_episodes), searched_edge(path, axis, side)
            row = {"policy": name, "axis": axis, "side": side, "dense": d, "search": s,
                   "within_one_step": abs(d["fails_from_index"] - s["fails_from_index"]) <= 1}
            print(row, flush=True)
            res["search_vs_dense"].append(row)
    atomic_write_json(a.out, res)


if __name__ == "__main__":
    main()
