"""Issue #59 diagnosis: cmr-deploy's LowCmd gaps from its own log (20 s of the shipped CMR on cmr-robot-sim),
split by whether the frame closing a gap came from a policy tick.

    python experiments/loop_timing/gaps_by_tick.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
from support.dds import deploy, domain, emulator, read_log, stop  # noqa: E402

from cmr_deploy.real.log.writer import POLICY_TOPIC  # noqa: E402


def main() -> None:
    d, log = domain(), Path(tempfile.mkdtemp()) / "run.mcap"
    p = emulator(d, "--terrain", "flat", duration=60)
    try:
        r = deploy(d, "--policy", "export/cmr_g1_29dof.onnx", "--arm", "--duration", 20, "--height-map", "flat",
                   "--log", log, timeout=120)
    finally:
        stop(p)
    rec = read_log(log)
    t = np.array([ts for ts, _ in rec["rt/lowcmd"]], np.int64)
    steps = np.array([ts for ts, _ in rec[POLICY_TOPIC]], np.int64)
    k = np.searchsorted(t, steps)  # the frame sent after each policy step
    policy = np.zeros(len(t), bool)
    policy[k[k < len(t)]] = True
    g = np.diff(t) / 1e6
    print("exit", r.returncode)
    for name, x in (("policy-tick frames", g[policy[1:]]), ("other frames", g[~policy[1:]]), ("all", g)):
        q = {p: np.percentile(x, p) for p in (50, 99, 99.9)}
        print(f"{name}: n {x.size} p50 {q[50]:.2f} p99 {q[99]:.2f} p99.9 {q[99.9]:.2f} max {x.max():.2f} ms")
    print("\n".join(r.stderr.splitlines()[-3:]))


if __name__ == "__main__":
    main()
