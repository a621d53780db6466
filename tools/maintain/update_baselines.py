"""Regenerate tests/study/regression/baselines.json from the shipped exports and print what changed.

python tools/maintain/update_baselines.py [--check] [--workers 2]   (--check: compare only, exit 1 on a regression)

The baseline records what produced it (the pinned libraries' versions, the exports' sha256); the test
refuses a baseline whose versions or exports are not the ones installed and shipped.
"""

from __future__ import annotations

import argparse
import json
import sys

from cmr_deploy import __version__
from cmr_deploy.core.fileio import atomic_write_json, sha256_file
from cmr_deploy.core.paths import REPO as ROOT
from cmr_deploy.evaluate.provenance import PINNED, versions
from cmr_deploy.study.regression import (
    ALPHA_FALLS,
    BASELINE_FILE,
    DURATION,
    EPISODES,
    FLOORS,
    POLICIES,
    Z,
    against_baseline,
    evaluate_shipped,
    power,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    current = evaluate_shipped(workers=args.workers)
    old = json.loads(BASELINE_FILE.read_text()) if BASELINE_FILE.is_file() else {}
    old = old["metrics"] if "tests" in old else {}  # a baseline of the older format is not compared
    checks = against_baseline(current, old) if old else []
    for c in checks:
        print(c.line())
    if args.check:
        sys.exit(0 if checks and all(c.ok for c in checks) else 1)
    have = versions()
    atomic_write_json(
        BASELINE_FILE,
        {
            "about": f"tools/maintain/update_baselines.py: {EPISODES} episodes x {DURATION:g} s, seed 0, noise case I, "
            "flat and uneven; mean and std over the episodes, fall counts; tests in cmr_deploy/study/regression.py",
            "cmr_deploy_version": __version__,
            "versions": {k: have[k] for k in PINNED},
            "policies_sha256": {p: sha256_file(ROOT / "export" / f"{p}.onnx") for p in POLICIES},
            "tests": {"z": Z, "alpha_falls": ALPHA_FALLS, "floors": FLOORS},
            "metrics": current,
        },
    )
    print(f"wrote {BASELINE_FILE}" + ("" if old else " (no previous baseline)"))
    print("\n".join(power(current)))


if __name__ == "__main__":
    main()
