"""Metric regression for the shipped policies: a fixed evaluation compared with a committed baseline by
tests of stated power.

The evaluation: EPISODES episodes x DURATION s of random commands, seed 0, noise case I, on flat and
uneven terrain. With the pinned simulator on one machine the numbers are bit-identical; but a legged
rollout is chaotic, so a rounding-level change anywhere (another CPU, an algebraically equal formula)
gives each episode another trajectory and an episode mean moves by about its standard error. So:

- a continuous metric regresses when its mean moved by more than Z standard errors of the difference,
  |mean - base| > max(floor, Z se). The episodes are paired: episode i of both runs has the same seed,
  commands, terrain and spawn, so se = std(x_i - base_i) / sqrt(n), which leaves out the spread the
  commands cause (the unpaired sqrt(s^2 / n + s_base^2 / n_base) where the episodes are not known).
  With Z = 4 a false alarm has probability 6e-5 per check (two-sided normal), and a true shift of 5
  such standard errors is caught 84 % of the time (6 of them: 98 %);
- falls regress when the current count is higher than the baseline's by Fisher's exact test, one-sided,
  p < ALPHA_FALLS: with 32 + 32 episodes and none falling in the baseline, 7 falls flag (a policy that
  truly falls in 30 % of episodes is caught 89 % of the time, in 25 %: 72 %).

`power()` prints, per check, the shift that is caught with 84 % probability.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.paths import REPO
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.sim.noise import NoiseConfig

if TYPE_CHECKING:  # the simulator is loaded by the evaluation only: cmr-verdict reads the tests
    from cmr_deploy.policy.onnx import OnnxPolicy  # here (se_paired) and answers --help without it

BASELINE_FILE = REPO / "tests" / "study" / "regression" / "baselines.json"
POLICIES = tuple(f"{m}_g1_{d}dof" for d in (29, 12) for m in ("cmr", "him", "lcp", "naive"))  # every export
TERRAINS = ("flat", "uneven")
EPISODES, DURATION = 32, 10.0
Z = 4.0  # standard errors of the difference of two means
ALPHA_FALLS = 0.01  # one-sided Fisher exact test on the fall counts
# the smallest tolerance per continuous metric (its units): a floor where the episodes barely vary
FLOORS = {
    "tracking_error": 0.005,
    "tracking_error_lin": 0.005,
    "joint_power": 0.5,
    "dof_vel": 0.2,
    "action_rate": 0.002,
    "distance": 0.05,
}


@dataclass
class BaselineCheck:
    key: str
    metric: str
    value: float
    baseline: float
    tolerance: float  # allowed |value - baseline| (falls: the count that would flag, as a rate)
    ok: bool

    def line(self) -> str:
        mark = "ok  " if self.ok else "FAIL"
        return (f"{mark} {self.key:<24} {self.metric:<20} {self.value:12.5g} baseline {self.baseline:12.5g} "
                f"(+- {self.tolerance:.3g})")


def fixed_evaluation(policy: OnnxPolicy, episodes: int = EPISODES, seed: int = 0) -> dict[str, dict]:
    """{terrain: {"n": episodes, "falls": count, metric: {"mean", "std"}}} of the fixed evaluation (seed 0:
    the baselines'; another seed, the same evaluation on other episodes)."""

    from cmr_deploy.evaluate.episodes import evaluate

    out = {}
    for terrain in TERRAINS:
        cfg = RunConfig(episodes=episodes, duration=DURATION, seed=seed, terrain=terrain, difficulty=0.5,
                        noise=NoiseConfig.from_case("I"))
        res = evaluate(policy, cfg)
        falls = sum(e["failure"] is not None for e in res["episodes"])
        out[terrain] = {"n": episodes, "falls": falls, **{k: dict(res["summary"][k]) for k in FLOORS},
                        "values": {k: [float(e[k]) for e in res["episodes"]] for k in FLOORS}}  # per episode
    return out


def _evaluate_export(path: Path) -> dict[str, dict]:
    from cmr_deploy.policy.onnx import OnnxPolicy

    return fixed_evaluation(OnnxPolicy(path))


def evaluate_shipped(names=POLICIES, export_dir: Path = REPO / "export", workers: int = 1) -> dict[str, dict]:
    """{policy: fixed_evaluation} for the shipped exported policies, one process per policy when
    `workers` > 1 (the numbers are the same either way: each policy's episodes are its own)."""
    paths = [export_dir / f"{name}.onnx" for name in names]
    missing = [p for p in paths if not p.is_file()]
    if missing:
        raise CmrError(f"shipped policy missing: {missing[0]}")
    if workers <= 1:
        return {name: _evaluate_export(p) for name, p in zip(names, paths)}
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers) as pool:
        return dict(zip(names, pool.map(_evaluate_export, paths)))


def fisher_worse(k: int, n: int, k0: int, n0: int) -> float:
    """One-sided p of Fisher's exact test that k of n is a higher rate than k0 of n0: P(X >= k) for X
    hypergeometric (n draws from n + n0 episodes of which k + k0 fell)."""
    total, falls = n + n0, k + k0
    denom = math.comb(total, n)
    return sum(math.comb(falls, x) * math.comb(total - falls, n - x) for x in range(k, min(falls, n) + 1)) / denom


def falls_that_flag(n: int, k0: int, n0: int) -> int:
    """The smallest count of n that the fall test flags against k0 of n0 (n + 1: none does)."""
    return next((k for k in range(n + 1) if fisher_worse(k, n, k0, n0) < ALPHA_FALLS), n + 1)


def se_diff(cur: dict, base: dict, n: int, n0: int) -> float:
    """Standard error of the difference of two episode means: sqrt(s^2 / n + s0^2 / n0)."""
    return math.sqrt(cur["std"] ** 2 / n + base["std"] ** 2 / n0)


def se_paired(x: list[float], x0: list[float]) -> float:
    """Standard error of the mean paired difference: std(x_i - x0_i) / sqrt(n)."""
    d = np.subtract(x, x0)
    return float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else math.inf


def shift_se(c: dict, b: dict, metric: str) -> float:
    """The standard error of one metric's change: paired where both runs kept the same episodes."""
    x, x0 = c.get("values", {}).get(metric), b.get("values", {}).get(metric)
    if x is not None and x0 is not None and len(x) == len(x0):
        return se_paired(x, x0)
    return se_diff(c[metric], b[metric], c["n"], b["n"])


def against_baseline(current: dict, baseline: dict) -> list[BaselineCheck]:
    """Every (policy, terrain) of the baseline: its continuous metrics and its falls."""
    checks = []
    for pol, terrains in baseline.items():
        for terrain, b in terrains.items():
            key = f"{pol}/{terrain}"
            c = current.get(pol, {}).get(terrain)
            if c is None:
                checks.append(BaselineCheck(key, "missing", math.nan, math.nan, 0.0, False))
                continue
            n, n0 = c["n"], b["n"]
            for metric, floor in FLOORS.items():
                tol = max(floor, Z * shift_se(c, b, metric))
                val, ref = c[metric]["mean"], b[metric]["mean"]
                checks.append(BaselineCheck(key, metric, val, ref, tol, bool(abs(val - ref) <= tol)))
            flag = falls_that_flag(n, b["falls"], n0)
            ok = fisher_worse(c["falls"], n, b["falls"], n0) >= ALPHA_FALLS
            checks.append(BaselineCheck(key, "falls", c["falls"], b["falls"], flag, bool(ok)))
    return checks


def power(baseline: dict, other: dict | None = None) -> list[str]:
    """Per (policy, terrain, metric): the shift caught with 84 % probability ((Z + 1) standard errors of
    the change: paired against `other`, a run of the same episodes whose trajectories diverged, e.g.
    under another simulator version; else unpaired, the current spread taken as the baseline's), and
    the fall count that flags."""
    out = []
    for pol, terrains in baseline.items():
        for terrain, b in terrains.items():
            n = b["n"]
            o = (other or {}).get(pol, {}).get(terrain)
            for metric, floor in FLOORS.items():
                se = shift_se(o, b, metric) if o else se_diff(b[metric], b[metric], n, n)
                shift = max(floor, (Z + 1) * se)
                rel = shift / abs(b[metric]["mean"]) if b[metric]["mean"] else math.inf
                out.append(f"{pol}/{terrain} {metric}: {shift:.3g} ({rel:.0%} of {b[metric]['mean']:.3g})")
            out.append(f"{pol}/{terrain} falls: {falls_that_flag(n, b['falls'], n)} of {n} flag "
                       f"(baseline {b['falls']} of {n})")
    return out


def load_baseline(path: Path = BASELINE_FILE) -> dict:
    """The baseline file: its metrics and what produced them (versions, the exports' sha256)."""
    if not path.is_file():
        raise CmrError(f"no regression baseline at {path}; run tools/maintain/update_baselines.py")
    return json.loads(path.read_text())
