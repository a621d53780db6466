"""cmr-deploy's timing on the wire beside the machine's own floor, in one run (not a test).

    python tools/bench/bench_deploy.py [--seconds 20] [--policy export/cmr_g1_29dof.onnx] \
        [--out results/bench_deploy/bench_deploy.json]

`--repeats` times (3) over every configuration, interleaved (the medians, and every run, are written). For each of
idle, 2 and 4 busy processes (a Python spin loop each), with and without the priority
(`--rt-priority 50`, SCHED_FIFO, and `--rt-priority 0`):
1. the floor: a 500 Hz sleep-to-deadline loop at the same priority, its |period error| p50 / p99.9 / max;
2. cmr-deploy --arm on cmr-robot-sim (flat ground, the shipped CMR walking forward), `--seconds` of
   policy: the gap between LowCmd arrivals at an outside receiver of this script's own (cyclonedds, a
   process at SCHED_FIFO 60, above cmr-deploy's 50; the emulator at FIFO 40, as a robot's own computer is not
   loaded by the busy processes), p50 / p99.9 / max over the stiff frames, and
   cmr-deploy's own state-to-command p99 (LowState receipt to LowCmd write, policy call included).
Then, with the priority and 2 busy processes, cmr-deploy stopped for 0.4 s (SIGSTOP) and for 30 ms in its
policy: the closest two frames in the second after resuming (source timestamps), the frames until damping,
the run's exit code, its stall count.

Targets (issue #59, 2 cores, FIFO granted, 2 busy): LowCmd gap p99.9 <= 3 ms, max <= 6 ms, state-to-command
p99 <= 1.5 ms; after 0.4 s: no two frames closer than 0.5 ms in the next second, damping within one frame
of resuming; after 30 ms: one counted miss, no burst, exit 0.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cmr_deploy.core.fileio import atomic_write_json

ROOT = Path(__file__).resolve().parents[2]
RECEIVER = r"""
import os, sys, time, json
import numpy as np
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(60))  # above cmr-deploy's: its stamps are the wire's
from cyclonedds._clayer import ddspy_take
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cmr_deploy.real.dds import idl, wire
from cmr_deploy.real.dds.endpoints import Bus
bus = Bus("lo", int(sys.argv[1]))
r = DataReader(bus.participant, Topic(bus.participant, wire.CMD_TOPIC, idl.LowCmd_), qos=Qos(Policy.History.KeepAll))
out, t_end = [], time.monotonic() + float(sys.argv[2])
while time.monotonic() < t_end:
    ret = ddspy_take(r._ref, 0, 64)
    if not isinstance(ret, int) and ret:
        t = time.monotonic_ns()
        for data, info in ret:
            if info.valid_data:
                kp = wire.CMD_LAYOUT.from_cdr(data)["motor_cmd"]["kp"][:29]
                out.append((t, info.source_timestamp, int((kp > 0).any())))
    time.sleep(0.0001)
np.save(sys.argv[3], np.asarray(out, np.int64).reshape(-1, 3))
"""


def floor(seconds: float, priority: int, period: float = 0.002) -> dict:
    """|period error| (ms) of a 500 Hz sleep-to-deadline loop, in a process at `priority` (0: as it is)."""
    code = f"""
import os, time, json
import numpy as np
if {priority}: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param({priority}))
t0 = last = time.monotonic(); errs = []; k = 0
while time.monotonic() - t0 < {seconds}:
    k += 1
    w = t0 + k * {period} - time.monotonic()
    if w > 0: time.sleep(w)
    now = time.monotonic(); errs.append(abs(now - last - {period}) * 1000.0); last = now
e = np.asarray(errs[1:])
print(json.dumps({{"p50": float(np.percentile(e, 50)), "p99.9": float(np.percentile(e, 99.9)),
                  "max": float(e.max())}}))
"""
    return json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout)


EMULATOR_PRIORITY = 40  # SCHED_FIFO of the emulator: above the busy processes, below cmr-deploy's 50


def _fifo(priority: int):
    return lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def spin(n: int) -> list[subprocess.Popen]:
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def deploy_run(a, domain: int, priority: int, pause_s: float = 0.0) -> dict:
    """One cmr-deploy --arm run on a fresh emulator with the receiver; with pause_s, stopped that long 3 s
    into its policy. The receiver's (arrival ns, source ns, stiff) rows and cmr-deploy's summary."""
    rows = Path(a.tmp) / f"rx_{domain}.npy"
    script = Path(a.tmp) / "commands.json"
    log = Path(a.tmp) / f"run_{domain}.mcap"
    script.write_text(json.dumps([{"t": 0, "vx": 0.4}, {"t": 8, "vx": 0.2, "yaw": 0.2}]))
    total = a.seconds + 12.0
    # the emulator plays the robot, whose own computer the busy processes do not load: SCHED_FIFO 40, above
    # them and below cmr-deploy's 50 (at nice -10 the busy processes still starved it, 50 ms without a
    # LowState), so that what is measured is cmr-deploy's scheduling, not a starved robot
    emu = subprocess.Popen([sys.executable, "-c", "from cmr_deploy.cli.robot_sim import main; main()", "--domain",
                            str(domain), "--duration", str(total + 10)], stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, preexec_fn=_fifo(EMULATOR_PRIORITY))
    rx = subprocess.Popen([sys.executable, "-c", RECEIVER, str(domain), str(total), str(rows)])
    time.sleep(2.0)
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(domain),
           "--policy", a.policy, "--arm", "--duration", str(a.seconds), "--height-map", "flat", "--commands",
           str(script), "--log", str(log), "--release-motion-control",
           "--rt-priority", str(priority), "--wait", "30"]
    p = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    t_resume = None
    if pause_s:
        time.sleep(9.0)  # emulator start, discovery, damping 1 s, ramp 2 s, hold 1 s: 3 s into the policy
        os.kill(p.pid, signal.SIGSTOP)
        time.sleep(pause_s)
        os.kill(p.pid, signal.SIGCONT)
        t_resume = time.monotonic_ns()
    _, err = p.communicate(timeout=total + 60)
    rx.wait(timeout=total + 30)
    emu.terminate()
    emu.wait(timeout=20)
    out = {"returncode": p.returncode, "stderr_tail": err.splitlines()[-4:], "t_resume_ns": t_resume}
    lat = re.search(r"state-to-command ms p50 (\S+) p99 ([\d.nan]+)", err)
    out["state_to_command_ms"] = {"p50": float(lat.group(1)), "p99": float(lat.group(2))} if lat else None
    st = re.search(r"missed ticks (\d+) in (\d+) stalls", err)
    out["missed_ticks"], out["stalls"] = (int(st.group(1)), int(st.group(2))) if st else (None, None)
    out["scheduling"] = next((ln for ln in err.splitlines() if ln.startswith("scheduling")), "")
    out["rows"] = np.load(rows)
    rows.unlink()
    out["missed_events"] = _missed(log)
    log.unlink(missing_ok=True)
    return out


def _missed(path: Path) -> list[tuple[int, float, int]]:
    """The run log's `missed` events: (monotonic ns, ms late, ticks missed so far)."""
    from cmr_deploy.real.log.logread import read

    try:
        return [(e["t_ns"], e["late_ms"], e["missed"]) for e in read(path).events if e["kind"] == "missed"]
    except Exception:  # a run that never started has no log
        return []


def gaps(rows: np.ndarray) -> dict:
    """LowCmd arrival gaps (ms) over the stiff frames (ramp, hold, policy)."""
    t = rows[rows[:, 2] == 1, 0]
    if t.size < 2:
        return {"p50": None, "p99.9": None, "max": None, "frames": int(t.size)}
    g = np.diff(t) / 1e6
    return {"p50": float(np.percentile(g, 50)), "p99.9": float(np.percentile(g, 99.9)), "max": float(g.max()),
            "frames": int(t.size)}


def after_pause(run: dict) -> dict:
    """The second after resuming: the closest two frames by source time, frames until the first damping one."""
    rows = run["rows"]
    src = rows[:, 1]
    i = int(np.argmax(np.diff(src))) + 1  # the pause: the longest gap
    nxt = rows[i : np.searchsorted(src, src[i] + 1_000_000_000)]
    damp = np.flatnonzero(rows[i:, 2] == 0)
    t_res = run["t_resume_ns"]  # the stall's own misses: the loop's `missed` events from the stop to 0.1 s after
    own = [e for e in run["missed_events"] if t_res - 1e9 * 0.5 <= e[0] <= t_res + 1e8]
    return {"pause_ms": float((src[i] - src[i - 1]) / 1e6), "closest_ms_next_s": float(np.diff(nxt[:, 1]).min() / 1e6),
            "frames_next_s": int(len(nxt)), "frames_to_damping": int(damp[0]) + 1 if damp.size else None,
            "returncode": run["returncode"], "stalls_in_run": run["stalls"], "missed_ticks_in_run": run["missed_ticks"],
            "this_stall": [{"late_ms": e[1]} for e in own]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--floor-s", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--policy", default=str(ROOT / "export" / "cmr_g1_29dof.onnx"))
    ap.add_argument("--domain", type=int, default=70)
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_deploy" / "bench_deploy.json"))
    a = ap.parse_args()
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    a.tmp = tempfile.mkdtemp(prefix="bench-deploy-")  # the receiver's rows, the runs' logs: not results
    table, dom = [], a.domain
    for _ in range(a.repeats):  # chaotic on a shared machine: every configuration a.repeats times, interleaved
        for busy in (0, 2, 4):
            for prio in (50, 0):
                hogs = spin(busy)
                try:
                    fl = floor(a.floor_s, prio)
                    dom += 1
                    run = deploy_run(a, dom, prio)
                finally:
                    for h in hogs:
                        h.kill()
                row = {"busy": busy, "rt_priority": prio, "floor_ms": fl, "lowcmd_gap_ms": gaps(run["rows"]),
                       "state_to_command_ms": run["state_to_command_ms"], "returncode": run["returncode"],
                       "scheduling": run["scheduling"], "stalls": run["stalls"],
                       "stderr_tail": run["stderr_tail"] if run["returncode"] else []}
                table.append(row)
                print(json.dumps(row), flush=True)
    stops = {}
    for pause in (0.4, 0.03):
        hogs = spin(2)
        try:
            dom += 1
            stops[f"{pause * 1000:g} ms"] = after_pause(deploy_run(a, dom, 50, pause))
        finally:
            for h in hogs:
                h.kill()
        print(json.dumps(stops[f"{pause * 1000:g} ms"]), flush=True)
    summary = {f"busy {b}, rt_priority {p}": _median(table, b, p) for b in (0, 2, 4) for p in (50, 0)}
    for k, v in summary.items():
        print(k, json.dumps(v), flush=True)
    atomic_write_json(a.out, {"seconds": a.seconds, "repeats": a.repeats, "cores": os.cpu_count(),
                              "medians": summary, "runs": table, "stops": stops})  # strict: NaN as null, why


def _median(table: list[dict], busy: int, prio: int) -> dict:
    """Over one configuration's repeats: how many ran to the end, the median of each figure over those."""
    rows = [r for r in table if r["busy"] == busy and r["rt_priority"] == prio]
    ok = [r for r in rows if r["returncode"] == 0]

    def med(get) -> float | None:
        v = [get(r) for r in ok]
        return float(np.median(v)) if v else None

    return {"runs": len(rows), "ran_to_the_end": len(ok),
            "lowcmd_gap_ms": {k: med(lambda r, k=k: r["lowcmd_gap_ms"][k]) for k in ("p50", "p99.9", "max")},
            "state_to_command_p99_ms": med(lambda r: r["state_to_command_ms"]["p99"]),
            "floor_period_error_ms": {k: float(np.median([r["floor_ms"][k] for r in rows])) for k in ("p99.9", "max")},
            "ended_by": sorted({r["stderr_tail"][-1].split(": ", 1)[1][:60] for r in rows if r["returncode"]})}


if __name__ == "__main__":
    main()
