"""The run's log holds every LowState the robot sent (at least 98 %, counted against the test's own
listener over the same time), and each policy step's observation and action, readable by the MCAP
reader the log's users have (Foxglove's, cmr-identify's)."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT
from support.dds import WireListener, deploy, domain, emulator, read_log, stop, unless_starved

from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.real.dds import wire
from cmr_deploy.real.log.writer import POLICY_TOPIC

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


def test_the_log_holds_every_lowstate_and_each_policy_step(tmp_path):
    log = tmp_path / "run.mcap"

    def once():
        d = domain()
        sent = WireListener(d, wire.STATE_TOPIC)
        p = emulator(d, duration=30)
        try:
            r = deploy(d, "--policy", CMR, "--arm", "--duration", 2, "--ramp", 0.5, "--hold", 0.5, "--height-map",
                       "flat", "--log", log)
        finally:
            stop(p)
            sent.stop()
        return r, sent

    r, sent = unless_starved(once)
    assert r.returncode == 0, r.stderr
    rec = read_log(log)
    logged = {int(s["tick"]) for _, s in rec["rt/lowstate"]}
    lo, hi = min(logged), max(logged)
    on_wire = {int(m.tick) for _, m in sent.frames() if lo <= m.tick <= hi}
    assert len(on_wire) > 1000
    assert len(logged & on_wire) >= 0.98 * len(on_wire), (len(logged & on_wire), len(on_wire))
    steps = rec[POLICY_TOPIC]
    c = OnnxPolicy(CMR).contract
    assert len(steps) > 50  # 50 Hz for up to 2 s of policy
    for _, (tick, frame, obs, action) in steps[:: len(steps) // 5]:
        assert tick in logged and frame == -1  # a walker: no clip
        assert obs.shape == (c.obs_dim,) and action.shape == (len(c.action_joints),)
        assert np.isfinite(obs).all() and np.isfinite(action).all()


@pytest.mark.slow  # a real-time DDS rehearsal, 15 s
def test_a_full_disk_leaves_the_run_unaffected_and_the_log_readable(tmp_path):
    """cmr-deploy under a file size limit of 1 MB (RLIMIT_FSIZE: a disk that fills within a second): the run
    goes to its end (exit 0), says the log was cut, and the log reads up to its cut."""
    import resource
    import subprocess
    import sys

    from cmr_deploy.real.log import logread

    d = domain()
    p = emulator(d, duration=30)
    log = tmp_path / "run.mcap"
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(d), "--wait", "30",
           "--release-motion-control", "--policy", str(CMR), "--arm", "--duration", "3", "--ramp", "0.5", "--hold",
           "0.5", "--height-map", "flat", "--log", str(log)]
    try:
        limit = (1_000_000, 1_000_000)
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL,
                           preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, limit))
    finally:
        stop(p)
    assert r.returncode == 0, r.stderr
    assert "--duration 3 s of policy done" in r.stderr and "cut short (OSError: File too large)" in r.stderr, r.stderr
    got = logread.read(log)
    assert got.truncated and len(got.states) > 200 and len(got.cmds) > 200
