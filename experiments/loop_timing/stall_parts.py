"""Issue #59 diagnosis: which part of cmr-deploy's tick takes the loop's long stalls. One 20 s run of the
shipped CMR on cmr-robot-sim (nice -10), cmr-deploy at its defaults (FIFO 50, memory locked), the machine
otherwise idle; inside cmr-deploy's process every call of the tick's parts is timed (perf_counter), and
each one over 1 ms is kept: the state intake, the state machine's step, the frame, the send (the safety
layer, the CDR, the DDS write, the log's pipe), the policy step, each sleep's overshoot past what it asked,
and Python's garbage collections.

    python experiments/loop_timing/stall_parts.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))


def child(args: list[str]) -> None:
    """cmr-deploy with its tick's parts timed; the slow calls printed as JSON on stderr at exit."""
    import atexit
    import gc

    from cmr_deploy.cli.deploy import main
    from cmr_deploy.real.dds import endpoints
    from cmr_deploy.real.log import writer
    from cmr_deploy.real.runtime import fsm, loop, watch

    slow: dict[str, list[float]] = {}
    count: dict[str, int] = {}

    def keep(name: str, d: float) -> None:
        count[name] = count.get(name, 0) + 1
        if d > 1e-3:
            slow.setdefault(name, []).append(round(d * 1e3, 3))

    def timed(owner, name: str, label: str) -> None:
        f = getattr(owner, name)

        def w(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                keep(label, time.perf_counter() - t)

        setattr(owner, name, w)

    for owner, name, label in ((watch.Watch, "intake", "intake"), (loop.Loop, "_inputs", "inputs"),
                               (loop.Loop, "_frame", "frame"), (loop.Loop, "_send", "send"),
                               (loop.Loop, "_policy_tick", "policy_tick"),
                               (endpoints.Writer, "write_bytes", "dds_write"), (writer.RunLog, "lowcmd", "log_lowcmd")):
        timed(owner, name, label)
    step = fsm.step

    def fsm_step(*a, **k):
        t = time.perf_counter()
        try:
            return step(*a, **k)
        finally:
            keep("fsm_step", time.perf_counter() - t)

    loop.fsm.step = fsm_step
    sleep = time.sleep

    def timed_sleep(s: float) -> None:
        t = time.perf_counter()
        sleep(s)
        keep("sleep_overshoot", time.perf_counter() - t - s)

    loop.time.sleep = timed_sleep
    t_gc = {}

    def on_gc(phase: str, info: dict) -> None:
        if phase == "start":
            t_gc["t"] = time.perf_counter()
        elif "t" in t_gc:
            keep(f"gc_gen{info['generation']}", time.perf_counter() - t_gc.pop("t"))

    gc.callbacks.append(on_gc)
    atexit.register(lambda: print("PARTS " + json.dumps({"slow_ms": slow, "calls": count}), file=sys.stderr))
    sys.argv = ["cmr-deploy", *args]
    main()


def run() -> None:
    from support.dds import domain, emulator, stop

    d, log = domain(), Path(tempfile.mkdtemp()) / "run.mcap"
    p = emulator(d, "--terrain", "flat", duration=60)
    try:
        args = ["--domain", str(d), "--wait", "30", "--release-motion-control", "--policy", "export/cmr_g1_29dof.onnx",
                "--arm", "--duration", "20", "--height-map", "flat", "--log", str(log)]
        r = subprocess.run([sys.executable, __file__, "--child", *args], capture_output=True, text=True, timeout=120,
                           cwd=ROOT)
    finally:
        stop(p)
    print("exit", r.returncode)
    parts = json.loads(next(x for x in r.stderr.splitlines() if x.startswith("PARTS "))[6:])
    for name, xs in sorted(parts["slow_ms"].items(), key=lambda kv: -max(kv[1])):
        xs = sorted(xs)
        print(f"{name}: {len(xs)} of {parts['calls'][name]} calls over 1 ms, over 3 ms {sum(x > 3 for x in xs)}, "
              f"max {xs[-1]:.2f} ms")
    print("\n".join(x for x in r.stderr.splitlines()[-4:] if not x.startswith("PARTS ")))


if __name__ == "__main__":
    child(sys.argv[2:]) if sys.argv[1:2] == ["--child"] else run()
