"""Is a newer MuJoCo (or onnxruntime) statistically the same simulator for the shipped exports? Run the CI
regression's fixed evaluation (every export, 32 episodes x 10 s, flat and uneven, noise case I) in each
environment, then compare the two with the regression's tests, both ways (docs/simulator.md).

    python tools/maintain/check_simulator.py --out candidate.json --against tests/study/regression/baselines.json

(the CI baseline is that evaluation in the pinned environment; `--out pinned.json` makes another).

Exit 0 when no check differs (the pin may move: then regenerate the baselines and re-run the acceptance),
1 when one does, listing them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from cmr_deploy.core.fileio import atomic_write_json
from cmr_deploy.evaluate.provenance import versions
from cmr_deploy.study.regression import against_baseline, evaluate_shipped, power


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="this environment's evaluation (JSON)")
    ap.add_argument("--against", type=Path, help="another environment's --out file to compare with")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--power", action="store_true", help="print each check's detectable shift, paired")
    args = ap.parse_args()
    metrics = evaluate_shipped(workers=args.workers)
    here = {"versions": versions(), "metrics": metrics}
    atomic_write_json(args.out, here)
    print(f"wrote {args.out} (mujoco {here['versions']['mujoco']}, onnxruntime {here['versions']['onnxruntime']})")
    if args.against is None:
        return
    other = json.loads(args.against.read_text())
    # continuous metrics are two-sided already; falls are one-sided, so both directions
    back = [c for c in against_baseline(other["metrics"], metrics) if c.metric == "falls"]
    checks = against_baseline(metrics, other["metrics"]) + back
    bad = [c for c in checks if not c.ok]
    v0, v1 = other["versions"], here["versions"]
    print(f"{len(checks)} checks, mujoco {v0['mujoco']} -> {v1['mujoco']}, onnxruntime {v0['onnxruntime']} -> "
          f"{v1['onnxruntime']}: {len(bad)} differ")
    for c in bad:
        print(c.line())
    if args.power:  # the shift each check catches 84 % of the time, given this divergence between the two
        print("\n".join(power(other["metrics"], metrics)))
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
