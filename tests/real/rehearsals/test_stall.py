"""cmr-deploy stopped in the middle of its policy (SIGSTOP: what a page-out, a long collector pause or a
starved CPU does), judged on the wire by the test's own listener from the frames' source timestamps: a
stall longer than the watchdog ends in damping within one frame of resuming and exit 3, with no burst of
catch-up frames; a short one is one counted miss and the run goes on, again with no burst."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from support import ROOT
from support.dds import Live, WireListener, deploy, domain, emulator, is_damping, stop

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
BURST_NS = 500_000  # no two frames closer than 0.5 ms (500 Hz: 2 ms apart)


def stalled_run(tmp_path, pause_s: float):
    """cmr-deploy --arm driving the shipped CMR; 2 s into its policy, stopped for pause_s; the listener's
    (source timestamps, frames) and cmr-deploy's exit code and stderr."""
    d = domain()
    listener = WireListener(d)
    emu = emulator(d, duration=60)
    run = Live(d, "--policy", CMR, "--arm", "--duration", 6, "--ramp", 0.5, "--hold", 0.5, "--height-map", "flat",
               "--log", tmp_path / "run.mcap")
    try:
        run.wait_for("-> policy")
        time.sleep(2.0)
        os.kill(run.p.pid, signal.SIGSTOP)
        time.sleep(pause_s)
        os.kill(run.p.pid, signal.SIGCONT)
        rc, err = run.finish(timeout=60)
    finally:
        stop(emu)
        time.sleep(0.3)
        listener.stop()
    frames = [m for _, m in listener.frames()]
    return np.asarray(listener.sent, np.int64), frames, rc, err


def after_the_stall(sent: np.ndarray, pause_s: float) -> int:
    """Index of the first frame after the stall: the one that follows the longest gap, which must be the
    pause's (the process sent nothing while stopped)."""
    gaps = np.diff(sent)
    i = int(np.argmax(gaps))
    assert gaps[i] >= 0.9 * pause_s * 1e9, f"no gap of the pause's length: longest {gaps[i] / 1e6:.1f} ms"
    return i + 1


@pytest.mark.slow  # a real-time DDS rehearsal, 15 s
def test_a_stall_longer_than_the_watchdog_damps_at_once_with_no_burst(tmp_path):
    sent, frames, rc, err = stalled_run(tmp_path, 0.4)
    assert rc == 3 and "loop stalled: no frame for" in err, err
    k = after_the_stall(sent, 0.4)
    assert is_damping(frames[k]) or is_damping(frames[k + 1]), "no damping within one frame of resuming"
    assert all(is_damping(f) for f in frames[k + 1 :])  # latched: damping to the end
    second = sent[k : np.searchsorted(sent, sent[k] + 1_000_000_000)]
    assert np.diff(second).min() >= BURST_NS, f"frames {np.diff(second).min() / 1e6:.2f} ms apart after resuming"


@pytest.mark.slow  # a real-time DDS rehearsal, 15 s
def test_a_short_stall_is_one_counted_miss_and_the_run_goes_on(tmp_path):
    sent, frames, rc, err = stalled_run(tmp_path, 0.03)
    assert rc == 0, err  # the whole --duration of policy
    k = after_the_stall(sent, 0.03)
    assert not is_damping(frames[k]) and not is_damping(frames[k + 5])  # the policy goes on
    second = sent[k : np.searchsorted(sent, sent[k] + 1_000_000_000)]
    assert np.diff(second).min() >= BURST_NS, f"frames {np.diff(second).min() / 1e6:.2f} ms apart after resuming"
    assert len(second) <= 510  # 500 Hz: no catch-up
    line = next(ln for ln in err.splitlines() if "missed ticks" in ln)
    stalls = int(line.split(" in ")[1].split()[0])
    assert stalls >= 1, line


def test_the_start_ups_full_collection_comes_before_the_watchdogs_clock(tmp_path):
    """cmr-deploy collects and freezes its start-up's objects once before its loop; on a loaded machine that
    full collection takes over the 50 ms watchdog (seen in CI: "loop stalled: no frame for 55 ms" latched
    on the first tick). Made 200 ms long here (gc.collect slowed in cmr-deploy's process): the run still
    goes from damping to its end, exit 0, so the collection lies before the watchdog's clock starts."""
    d = domain()
    p = emulator(d, duration=30)
    slow = "import gc, time; _c = gc.collect; gc.collect = lambda *a: (time.sleep(0.2), _c(*a))[1]; "
    try:
        r = deploy(d, "--policy", CMR, "--arm", "--duration", 0.5, "--ramp", 0.3, "--hold", 0.2, "--height-map",
                   "flat", "--log", tmp_path / "run.mcap", prelude=slow)
    finally:
        stop(p)
    assert r.returncode == 0 and "loop stalled" not in r.stderr, r.stderr[-1500:]
