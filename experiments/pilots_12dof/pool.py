"""Pool tools/reproduce/acceptance.py's 12-DOF results over seeds: the figures checkpoints/README.md quotes.

    python experiments/pilots_12dof/pool.py LABEL [BASE] --seeds 161 162 ... [--alias OTHER ...]

Reads acceptance_LABEL_seed<S>.json here (and BASE's on the same seeds); where LABEL has no file for a
seed, acceptance_OTHER_seed<S>.json of the first --alias that has one (the same weights under an earlier
name: soup4 is fair12-v8 before it shipped). Prints, per policy, falls pooled over the seeds for each
setting, the seeds on which each student (and the teacher itself) and all four together pass the issue's
rule (0 falls on flat/I and uneven/I, tracking_error_lin <= 1.25x the teacher's), the students' uneven
fall rate against the teacher's, and the chance that four students falling at the teacher's rate keep a
seed's 64 uneven episodes fall-free; with BASE the paired difference of each student's tracking ratio to
the teacher, LABEL - BASE, in standard errors of the mean over seeds.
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


def load(label: str, seeds: list[int], aliases: tuple[str, ...] = ()) -> dict[int, dict]:
    """Each seed's results of acceptance_LABEL_seed<S>.json (or the first alias's), read once."""
    runs = {}
    for s in seeds:
        files = [HERE / f"acceptance_{x}_seed{s}.json" for x in (label, *aliases)]
        found = next((f for f in files if f.is_file()), files[0])  # none: the error names LABEL's file
        runs[s] = json.loads(found.read_text())["results"]
    return runs


def rate_gap(k1: int, n1: int, k2: int, n2: int) -> float:
    """(p1 - p2) in standard errors of the pooled two-proportion test: se = sqrt(p (1 - p) (1/n1 + 1/n2)),
    p = (k1 + k2) / (n1 + n2)."""
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(p * (1.0 - p) * (1.0 / n1 + 1.0 / n2))
    return (k1 / n1 - k2 / n2) / se if se > 0 else 0.0


def ratio(res: dict, method: str, setting: str) -> float:
    """Tracking error of a student over the teacher's, on one seed (held against the teacher's flat/I)."""
    ref = "flat/I" if setting == "flat/I/held" else setting
    return res[method][setting]["tracking_error_lin"]["mean"] / res["teacher"][ref]["tracking_error_lin"]["mean"]


def passes(res: dict, method: str) -> bool:
    return all(res[method][k]["falls"] == 0 and ratio(res, method, k) <= 1.25 for k in RULE)


def summary(label: str, runs: dict[int, dict]) -> None:
    print(f"{label}: {len(runs)} seeds")
    n = 16 * len(runs)
    t = sum(r["teacher"]["uneven/I"]["falls"] for r in runs.values())
    for p in ("teacher", *STUDENTS):
        falls = {k: sum(r[p][k]["falls"] for r in runs.values()) for k in SETTINGS}
        line = ", ".join(f"{k} {v}/{n}" for k, v in falls.items())
        gap = "" if p == "teacher" else f" (uneven {rate_gap(falls['uneven/I'], n, t, n):+.1f} se from the teacher)"
        print(f"  {p:8s} falls {line}{gap}; passes on {sum(passes(r, p) for r in runs.values())}")
    both = [s for s, r in runs.items() if all(passes(r, m) for m in STUDENTS)]
    unev = sum(r[m]["uneven/I"]["falls"] for r in runs.values() for m in STUDENTS)
    print(f"  all four pass on {len(both)} {both}")
    print(
        f"  uneven/I falls: students {unev}/{4 * n} ({100 * unev / (4 * n):.2f} %), teacher {t}/{n}"
        f" ({100 * t / n:.2f} %): {rate_gap(unev, 4 * n, t, n):+.1f} se (pooled two-proportion)"
    )
    # P(a seed's 64 uneven episodes fall-free) = (1 - p)^64, p = t / n the teacher's rate per episode
    print(f"  four students at the teacher's rate: a seed's 64 uneven episodes fall-free {(1 - t / n) ** 64:.2f}")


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
    ap.add_argument("--alias", action="append", default=[], help="LABEL's policies under another name")
    a = ap.parse_args()
    runs = load(a.label, a.seeds, tuple(a.alias))
    summary(a.label, runs)
    if a.base:
        base_runs = load(a.base, a.seeds)
        summary(a.base, base_runs)
        paired(a.label, runs, a.base, base_runs)


if __name__ == "__main__":
    main()
