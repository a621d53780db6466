"""cmr-identify's fit time and recovery error, over random draws of the emulator's perturbation (not a test).

    python tools/bench/bench_identify.py [--draws 10] [--first-seed 0] [--out results/bench_identify.json]
                                   [--figure docs/identify_recovery.png]

Per draw (seed s: `numpy.random.default_rng([s, 0x1D])`): a perturbation `real.emulator.rehearse.draw_gap` draws
(latency 0-60 ms, kp and kd x 0.7-1.2, armature x 0.5-3, joint damping 0-1 N m s/rad, friction loss
0-0.5 N m, attitude bias 0-0.05 rad), the whole excitation (all four groups) run on the emulator
in-process (`real.emulator.rehearse`, as test_identify does), then
`cmr-identify` on its log, timed (wall clock, the fit alone; 2 cores here: target <= 2 minutes).
Reports per axis the recovery error |identified - true| (max and median over the draws) and whether
the stated interval held the true value; the figure plots identified against true per axis.
identify.TOLERANCE was set from this run's maxima (seeds 0-9), rounded up; the tests draw other seeds.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cmr_deploy.core.fileio import atomic_write_json
from cmr_deploy.real.emulator.config import EmulatorConfig
from cmr_deploy.real.emulator.rehearse import draw_gap, excitation_log
from cmr_deploy.real.identification import identify

ROOT = Path(__file__).resolve().parents[2]

AXES = (*identify.AXES, "orientation_bias_rad")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench_identify.json")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "identify_recovery.png")
    a = ap.parse_args()
    rows = []
    for s in range(a.first_seed, a.first_seed + a.draws):
        p = draw_gap(np.random.default_rng([s, 0x1D]))
        with tempfile.TemporaryDirectory() as d:
            log = Path(d) / "run.mcap"
            excitation_log(log, EmulatorConfig(hang_m=0.2, height_map=None, perturb=p))
            t0 = time.monotonic()
            r = subprocess.run([sys.executable, "-c", "from cmr_deploy.cli.identify import main; main()", str(log),
                                "-o", str(Path(d) / "out"), "--no-report"], capture_output=True, text=True)
            fit_s = time.monotonic() - t0
            if r.returncode != 0:
                raise SystemExit(f"seed {s}: cmr-identify failed: {r.stderr.strip().splitlines()[-1]}")
            out = json.loads((Path(d) / "out" / "identified.json").read_text())
        row = {"seed": s, "fit_s": fit_s, "true": {k: getattr(p, k) for k in AXES},
               "identified": {k: out["axes"][k] for k in AXES},
               "residual_after_max_rad": max(out["fit"]["residual_after"].values())}
        rows.append(row)
        err = {k: abs(row["identified"][k]["value"] - row["true"][k]) for k in AXES}
        print(f"seed {s}: fit {fit_s:.0f} s; " + ", ".join(f"{k} {v:.3g}" for k, v in err.items()), flush=True)
    summary = {}
    for k in AXES:
        e = np.array([abs(r["identified"][k]["value"] - r["true"][k]) for r in rows])
        held = sum(r["identified"][k]["low"] <= r["true"][k] <= r["identified"][k]["high"] for r in rows)
        summary[k] = {"max_error": float(e.max()), "median_error": float(np.median(e)), "interval_held": held,
                      "draws": len(rows), "tolerance": identify.TOLERANCE[k]}
    fit = np.array([r["fit_s"] for r in rows])
    result = {"draws": rows, "summary": summary, "fit_s": {"median": float(np.median(fit)), "max": float(fit.max())}}
    atomic_write_json(a.out, result)  # strict JSON: a NaN as null with its reason
    print(f"fit s median {np.median(fit):.0f} max {fit.max():.0f}")
    for k, v in summary.items():
        print(f"{k:22s} max error {v['max_error']:.3g} median {v['median_error']:.3g}; interval held "
              f"{v['interval_held']}/{v['draws']} (tolerance {v['tolerance']:g})")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(AXES), figsize=(3 * len(AXES), 3))
    for ax, k in zip(axes, AXES, strict=True):
        t = [r["true"][k] for r in rows]
        v = np.array([[r["identified"][k][x] for x in ("value", "low", "high")] for r in rows])
        ax.errorbar(t, v[:, 0], yerr=[v[:, 0] - v[:, 1], v[:, 2] - v[:, 0]], fmt="o", ms=3, capsize=2)
        lo, hi = min(t + list(v[:, 1])), max(t + list(v[:, 2]))
        ax.plot([lo, hi], [lo, hi], "k:", lw=0.8)
        ax.set_title(k, fontsize=8)
        ax.set_xlabel("true", fontsize=7)
    axes[0].set_ylabel("identified (interval)", fontsize=7)
    fig.suptitle(f"cmr-identify on the emulator, {len(rows)} draws (seeds {rows[0]['seed']}-{rows[-1]['seed']})",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(a.figure, dpi=90)
    print(a.figure)


if __name__ == "__main__":
    main()
