"""Pool tools/acceptance.py's 12-DOF results over seeds: the figures checkpoints/README.md quotes.

    python results/pilots_12dof/pool.py LABEL [BASE] --seeds 161 162 ...

Reads acceptance_LABEL_seed<S>.json here (and BASE's on the same seeds). Prints, per policy, falls
pooled over the seeds for each setting, the seeds on which each student and all four together pass the
issue's rule (0 falls on flat/I and uneven/I, tracking_error_lin <= 1.25x the teacher's), and with BASE
the paired difference of each student's tracking ratio to the teacher, LABEL - BASE, in standard errors
of the mean over seeds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
STUDENTS = ("cmr", "him", "lcp", "naive")
SETTINGS = ("flat/I", "uneven/I", "flat/I/held", "flat/IV")
RULE = ("flat/I", "uneven/I")


def load(label: str, seeds: list[int]) -> dict[int, dict]:
    """Each seed's results of acceptance_LABEL_seed<S>.json, read once."""
    return {s: json.loads((HERE / f"acceptance_{label}_seed{s}.json").read_text())["results"] for s in seeds}


def ratio(res: dict, method: str, setting: str) -> float:
    """Tracking error of a student over the teacher's, on one seed (held against the teacher's flat/I)."""
    ref = "flat/I" if setting == "flat/I/held" else setting
    return res[method][setting]["tracking_error_lin"]["mean"] / res["teacher"][ref]["tracking_error_lin"]["mean"]


def passes(res: dict, method: str) -> bool:
    return all(res[method][k]["falls"] == 0 and ratio(res, method, k) <= 1.25 for k in RULE)


def summary(label: str, runs: dict[int, dict]) -> None:
    print(f"{label}: {len(runs)} seeds")
    for p in ("teacher", *STUDENTS):
        falls = {k: sum(r[p][k]["falls"] for r in runs.values()) for k in SETTINGS}
        n = 16 * len(runs)
        line = ", ".join(f"{k} {v}/{n}" for k, v in falls.items())
        ok = "" if p == "teacher" else f"; passes on {sum(passes(r, p) for r in runs.values())}"
        print(f"  {p:8s} falls {line}{ok}")
    both = [s for s, r in runs.items() if all(passes(r, m) for m in STUDENTS)]
    unev = sum(r[m]["uneven/I"]["falls"] for r in runs.values() for m in STUDENTS)
    print(f"  all four pass on {len(both)} {both}; students' uneven falls {unev}/{64 * len(runs)}")


def paired(label: str, runs: dict[int, dict], base: str, base_runs: dict[int, dict]) -> None:
    print(f"tracking ratio to the teacher, {label} - {base}, mean over seeds (se of the paired mean):")
    for m in STUDENTS:
        cells = []
        for k in ("flat/I", "uneven/I", "flat/I/held"):
            a = [ratio(r, m, k) for r in runs.values()]
            b = [ratio(base_runs[s], m, k) for s in runs]
            d = [x - y for x, y in zip(a, b, strict=True)]
            mean = sum(d) / len(d)
            se = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1) / len(d)) if len(d) > 1 else 0.0
            z = f"{mean / se:+.1f} se" if se > 0 else "se n/a"  # one seed, or identical differences
            cells.append(f"{k} {sum(a) / len(a):.3f} vs {sum(b) / len(b):.3f} ({z})")
        print(f"  {m:6s} " + "; ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("label")
    ap.add_argument("base", nargs="?")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    a = ap.parse_args()
    runs = load(a.label, a.seeds)
    summary(a.label, runs)
    if a.base:
        base_runs = load(a.base, a.seeds)
        summary(a.base, base_runs)
        paired(a.label, runs, a.base, base_runs)


if __name__ == "__main__":
    main()
