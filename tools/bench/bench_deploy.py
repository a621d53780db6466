"""cmr-deploy's timing beside the machine's own floor, in one run (not a test).

    python tools/bench/bench_deploy.py [--minutes 5] [--policy export/cmr_g1_29dof.onnx] \
        [--out results/bench_deploy.json]

1. The floor: a plain Python loop that sleeps to a 50 Hz deadline beside a running cmr-robot-sim (the
   emulator's real-time MuJoCo process on the same 2 cores), |period error| p50 / p99 / max, for
   `--floor-s` seconds.
2. cmr-deploy --arm on that emulator (flat ground, a command script walking forward), `--minutes` of
   policy: its own summary (the policy loop's period p50 / p99 / max and overruns; state-to-command
   latency p50 / p99, LowState receipt to LowCmd write, policy call included; the policy step's own
   time, state in hand to LowCmd written; tick gaps), read from its stderr.

The targets it reports against (issue 27): period jitter p99 <= 1 ms, latency p99 <= 2 ms. The floor
says what the machine alone allows: the runtime's own cost is the part beyond it.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def emulator(domain: int, seconds: float, truth: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.robot_sim import main; main()", "--domain", str(domain),
           "--duration", str(seconds), "--truth", str(truth)]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def floor(seconds: float, period: float = 0.02) -> dict:
    """|period error| (ms) of a sleep-to-deadline loop at 50 Hz."""
    t0 = time.monotonic()
    last, errs, k = t0, [], 0
    while time.monotonic() - t0 < seconds:
        k += 1
        wait = t0 + k * period - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        now = time.monotonic()
        errs.append(abs(now - last - period) * 1000.0)
        last = now
    e = np.asarray(errs[1:])
    return {"p50": float(np.percentile(e, 50)), "p99": float(np.percentile(e, 99)), "max": float(e.max()), "n": len(e)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--floor-s", type=float, default=60.0)
    ap.add_argument("--policy", default=str(ROOT / "export" / "cmr_g1_29dof.onnx"))
    ap.add_argument("--domain", type=int, default=77)
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_deploy" / "bench_deploy.json"))
    a = ap.parse_args()
    run_s = a.minutes * 60.0
    truth = Path(a.out).with_suffix(".truth.json")
    truth.parent.mkdir(parents=True, exist_ok=True)
    emu = emulator(a.domain, a.floor_s + run_s + 30.0, truth)
    time.sleep(2.0)
    fl = floor(a.floor_s)
    print(f"floor (50 Hz sleep loop beside the emulator, {a.floor_s:g} s): |period error| ms p50 {fl['p50']:.3f} "
          f"p99 {fl['p99']:.3f} max {fl['max']:.2f}", flush=True)  # fmt: skip
    script = Path(a.out).with_suffix(".commands.json")
    script.parent.mkdir(parents=True, exist_ok=True)
    script.write_text(json.dumps([{"t": 0, "vx": 0.4}, {"t": 30, "vx": 0.2, "yaw": 0.2}, {"t": 60, "vx": 0.5}]))
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(a.domain),
           "--policy", a.policy, "--arm", "--duration", str(run_s), "--height-map", "flat", "--commands", str(script),
           "--log", str(Path(a.out).with_suffix(".mcap")), "--release-motion-control"]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=run_s + 120)
    emu.terminate()
    _, emu_err = emu.communicate(timeout=20)
    line = next((ln for ln in r.stderr.splitlines() if ln.startswith("loop period ms")), "")
    pe_line = next((ln for ln in r.stderr.splitlines() if ln.startswith("|period error|")), "")
    labels = {"p50": r"ms p50 (\S+)", "p99": r"ms p50 \S+ p99 (\S+)", "max": r" max ([\d.nan]+)",
              "overruns": r"overruns (\d+)", "lat_p50": r"state-to-command ms p50 (\S+)",
              "lat_p99": r"state-to-command ms p50 \S+ p99 ([\d.nan]+)", "received": r"received (\d+)",
              "gaps": r"tick gaps (\d+)", "repeats": r"repeats (\d+)", "sent": r"LowCmd sent (\d+)"}  # fmt: skip
    nums = {k: float(m.group(1)) for k, rx in labels.items() if (m := re.search(rx, line))}
    pe = {
        k: float(m.group(1)) for k, rx in labels.items() if k in ("p50", "p99", "max") and (m := re.search(rx, pe_line))
    }
    m = re.search(r"policy step .* ms p50 (\S+) p99 (\S+) max ([\d.]+)", pe_line)
    own = dict(zip(("p50", "p99", "max"), map(float, m.groups()))) if m else {}
    # the flat-ground height map's error: it assumes the pelvis at 0.78 m above flat ground
    tr = json.loads(truth.read_text()) if truth.is_file() else {"t": [], "height": []}
    t_emu, h = np.asarray(tr["t"]), np.asarray(tr["height"])
    walking = t_emu > a.floor_s + 2.0 + 6.0  # after the emulator's start, the floor and damping/ramp/hold
    err = (0.78 - h[walking]) if walking.any() else np.array([np.nan])
    hm = {
        "mean_m": float(np.mean(err)),
        "mean_abs_m": float(np.mean(np.abs(err))),
        "max_abs_m": float(np.max(np.abs(err))),
    }
    out = {
        "flat_height_map_error": hm,
        "floor_ms": fl,
        "deploy": nums,
        "deploy_period_error_ms": pe,
        "deploy_policy_step_ms": own,
        "deploy_stderr_tail": r.stderr.splitlines()[-6:],
        "returncode": r.returncode,
        "emulator": emu_err.strip().splitlines()[-1:],
        "minutes": a.minutes,
    }
    Path(a.out).write_text(json.dumps(out, indent=2))
    print(line)
    print(pe_line)
    print(f"|period error| p99 {pe.get('p99', float('nan')):.3f} ms (target <= 1; floor {fl['p99']:.3f}); "
          f"latency p99 {nums.get('lat_p99', float('nan')):.2f} ms (target <= 2)")  # fmt: skip
    print(emu_err.strip().splitlines()[-1:] if emu_err else "")
    print(f"flat height map: the assumed 0.78 m pelvis height - the true one, mean {hm['mean_m']:+.3f} m, "
          f"mean |.| {hm['mean_abs_m']:.3f} m, max |.| {hm['max_abs_m']:.3f} m (every cell off by this)")  # fmt: skip


if __name__ == "__main__":
    main()
