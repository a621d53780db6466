"""Issue #53's acceptance of the standing students, by the rule in this folder's README (written before
any acceptance seed was run): per policy, standing at a zero command on flat ground (32 x 20 s, seed
301), stopping from the range's fastest forward command (32 x 20 s, seed 302: 10 s at 1 m/s, then
zero), and the regression's fixed random-command evaluation (32 x 10 s on flat and uneven, noise case I,
seed 0) against tests/study/regression/baselines.json, paired by episode.

    python experiments/standing/accept.py --out OUT.json [--seeds 301 302 0] POLICY_stand.onnx [...]

A random seed other than 0 compares with today's export (export/<name>.onnx) on those episodes, paired.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.commands import CommandRanges
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.study.regression import ALPHA_FALLS, fisher_worse, fixed_evaluation, load_baseline, shift_se

STAND_SEED, STOP_SEED, EPISODES, DURATION = 301, 302, 32, 20.0
EXPORTS = Path(__file__).resolve().parents[2] / "export"  # today's exports: the random commands' reference
DRIFT_MAX = 0.05  # m/s: the base's net planar displacement over the episode / its length
SE_BOUND = 2.0  # random commands: no metric worse than the baseline by more than 2 standard errors
# v1: the paired standard error of the change; v3: the standard error of today's mean (the words)
RULES = ("v1", "v3")


def _mode(policy: OnnxPolicy, mode: str, seed: int) -> dict:
    cfg = RunConfig(episodes=EPISODES, duration=DURATION, seed=seed, terrain="flat", mode=mode,
                    commands=CommandRanges())
    eps = evaluate(policy, cfg)["episodes"]
    drift = [e["distance"] / e["episode_length"] for e in eps]  # m/s: net planar displacement per second
    return {"falls": sum(e["failure"] is not None for e in eps), "n": len(eps), "drift": float(np.mean(drift)),
            "drift_max": float(np.max(drift)),
            **{k: float(np.mean([e[k] for e in eps])) for k in ("tracking_error_lin", "joint_power")}}


def _ratio(d: float, se: float) -> float:
    return d / se if se > 0 else math.copysign(math.inf, d)


def _random(policy: OnnxPolicy, name: str, baseline: dict, seed: int = 0) -> dict:
    cur = fixed_evaluation(policy, seed=seed)
    out = {}
    for terrain, b in baseline[name].items():
        c = cur[terrain]
        worse = {}
        for metric in ("tracking_error", "tracking_error_lin", "joint_power", "action_rate"):
            d, se = c[metric]["mean"] - b[metric]["mean"], shift_se(c, b, metric)
            se_today = b[metric]["std"] / math.sqrt(b["n"])  # the standard error of today's mean
            worse[metric] = {"value": c[metric]["mean"], "baseline": b[metric]["mean"],
                             "shift_se": _ratio(d, se), "shift_today_se": _ratio(d, se_today)}
        out[terrain] = {"falls": c["falls"], "baseline_falls": b["falls"], "n": c["n"], "metrics": worse}
    return out


def accept(path: Path, baseline: dict, seeds: tuple[int, int, int], rule: str = "v1") -> dict:
    pol = OnnxPolicy(path)
    name = path.stem.removesuffix("_stand")
    stand, stop = _mode(pol, "stand", seeds[0]), _mode(pol, "stop", seeds[1])
    if seeds[2] != 0:  # other episodes than the baselines': today's export on them, paired
        baseline = {name: fixed_evaluation(OnnxPolicy(EXPORTS / f"{name}.onnx"), seed=seeds[2])}
    rnd = _random(pol, name, baseline, seeds[2])
    key = "shift_se" if rule == "v1" else "shift_today_se"
    ok_random = all(fisher_worse(t["falls"], t["n"], t["baseline_falls"], t["n"]) >= ALPHA_FALLS
                    and all(m[key] <= SE_BOUND for m in t["metrics"].values())
                    for t in rnd.values())
    return {"policy": name, "candidate": str(path.name), "rule": rule, "stand": stand, "stop": stop, "random": rnd,
            "pass": {"stand": stand["falls"] == 0 and stand["drift"] <= DRIFT_MAX, "stop": stop["falls"] == 0,
                     "random": ok_random}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", type=int, nargs=3, default=(STAND_SEED, STOP_SEED, 0),
                    help="stand, stop and random-command seeds (random 0: against the regression baselines)")
    ap.add_argument("--rule", choices=RULES, default="v1", help="which standard error bounds the random commands")
    a = ap.parse_args()
    base = load_baseline()["metrics"]
    rows = []
    for p in a.policies:
        r = accept(p, base, tuple(a.seeds), a.rule)
        rows.append(r)
        a.out.write_text(json.dumps({"seeds": list(a.seeds), "rule": a.rule, "rows": rows}, indent=1) + "\n")
        s, t = r["stand"], r["stop"]
        print(f"{r['policy']:<16} stand falls {s['falls']}/{s['n']} drift {s['drift']:.4f} m/s speed "
              f"{s['tracking_error_lin']:.3f} power {s['joint_power']:.1f} W | stop falls {t['falls']}/{t['n']} | "
              f"random ok {r['pass']['random']} | pass {r['pass']}", flush=True)


if __name__ == "__main__":
    main()
