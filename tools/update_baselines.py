"""Regenerate tests/study/regression/baselines.json from the shipped exports and print what changed.

python tools/update_baselines.py [--check]   (--check: compare only, exit 1 on a regression)
"""

from __future__ import annotations

import argparse
import json
import sys

from cmr_deploy import __version__
from cmr_deploy.core.fileio import atomic_write_json, sha256_file
from cmr_deploy.core.paths import REPO as ROOT
from cmr_deploy.study.regression import (
    BASELINE_FILE,
    DURATION,
    EPISODES,
    POLICIES,
    TOLERANCES,
    Z,
    compare,
    evaluate_shipped,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    current = evaluate_shipped()
    old = json.loads(BASELINE_FILE.read_text())["metrics"] if BASELINE_FILE.is_file() else {}
    checks = compare(current, old) if old else []
    for c in checks:
        print(c.line())
    if args.check:
        sys.exit(0 if checks and all(c.ok for c in checks) else 1)
    atomic_write_json(
        BASELINE_FILE,
        {
            "about": f"tools/update_baselines.py: {EPISODES} episodes x {DURATION:g} s, seed 0, noise case I, "
            "flat and uneven; mean and std over the episodes; tolerances in cmr_deploy/study/regression.py",
            "cmr_deploy_version": __version__,
            "policies_sha256": {p: sha256_file(ROOT / "export" / f"{p}.onnx") for p in POLICIES},
            "tolerances": {"z": Z, **{k: {"rtol": r, "atol": a} for k, (r, a) in TOLERANCES.items()}},
            "metrics": current,
        },
    )
    print(f"wrote {BASELINE_FILE}" + ("" if old else " (no previous baseline)"))


if __name__ == "__main__":
    main()
