"""Issue #59: does Python's cyclic garbage collector make the loop's long gaps? B: cmr-deploy as shipped (the
start-up's objects frozen out of the collector, which runs as it will in the loop); G: the collector off
for the loop (gc.disable() after the freeze; reference counting still frees everything without a cycle).
Alternating runs of 20 s of the shipped CMR on cmr-robot-sim (nice -10), cmr-deploy at FIFO 50 with memory
locked, the machine otherwise idle; the gaps between LowCmd send times from cmr-deploy's own log; for G,
the objects the collector tracks at the loop's end beyond those at its start (what cycles would pile up).

    python experiments/loop_timing/gc_variant.py [RUNS]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


def child(variant: str, args: list[str]) -> None:
    import atexit
    import gc

    from cmr_deploy.cli.deploy import main

    if variant == "G":
        freeze, seen = gc.freeze, {}

        def freeze_and_disable() -> None:  # session.run: gc.collect(); gc.freeze(); then the loop
            freeze()
            gc.disable()
            seen["start"] = len(gc.get_objects())

        gc.freeze = freeze_and_disable
        atexit.register(lambda: print("GC " + json.dumps({"tracked_growth": len(gc.get_objects()) - seen["start"]}),
                                      file=sys.stderr))
    sys.argv = ["cmr-deploy", *args]
    main()


def once(variant: str) -> dict:
    from support.dds import domain, emulator, read_log, stop

    d, log = domain(), Path(tempfile.mkdtemp()) / "run.mcap"
    p = emulator(d, "--terrain", "flat", duration=60)
    try:
        args = ["--domain", str(d), "--wait", "30", "--release-motion-control", "--policy", "export/cmr_g1_29dof.onnx",
                "--arm", "--duration", "20", "--height-map", "flat", "--log", str(log)]
        r = subprocess.run([sys.executable, __file__, "--child", variant, *args], capture_output=True, text=True,
                           timeout=120, cwd=ROOT)
    finally:
        stop(p)
    t = np.array([ts for ts, _ in read_log(log)["rt/lowcmd"]], np.int64)
    g = np.diff(t) / 1e6
    stalls = next((x for x in r.stderr.splitlines() if "missed ticks" in x), "")
    growth = next((json.loads(x[3:]) for x in r.stderr.splitlines() if x.startswith("GC ")), {})
    return {"variant": variant, "exit": r.returncode, "p50": float(np.percentile(g, 50)),
            "p99.9": float(np.percentile(g, 99.9)), "max": float(g.max()), "stalls": stalls.split(";")[-1].strip(),
            **growth}


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    rows = [once(v) for _ in range(runs) for v in ("B", "G")]
    for r in rows:
        print(json.dumps(r))
    for v in ("B", "G"):
        x = [r for r in rows if r["variant"] == v]
        p999, top = np.mean([r["p99.9"] for r in x]), np.mean([r["max"] for r in x])
        print(f"{v}: gap p99.9 mean {p999:.2f} ms, max mean {top:.2f} ms over {len(x)} runs")


if __name__ == "__main__":
    child(sys.argv[2], sys.argv[3:]) if sys.argv[1:2] == ["--child"] else main()
