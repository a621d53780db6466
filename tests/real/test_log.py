"""The run's log holds every LowState the robot sent (at least 98 %, counted against the test's own
listener over the same time), and each policy step's observation and action, readable by the MCAP
reader the log's users have (Foxglove's, cmr-identify's)."""

from __future__ import annotations

import numpy as np
from conftest import ROOT
from dds_helpers import WireListener, deploy, domain, emulator, read_log, stop

from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.real.dds import wire
from cmr_deploy.real.log.writer import POLICY_TOPIC

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


def test_the_log_holds_every_lowstate_and_each_policy_step(tmp_path):
    d = domain()
    sent = WireListener(d, wire.STATE_TOPIC)
    p = emulator(d, duration=30)
    log = tmp_path / "run.mcap"
    try:
        r = deploy(d, "--policy", CMR, "--arm", "--duration", 2, "--ramp", 0.5, "--hold", 0.5, "--height-map",
                   "flat", "--log", log)  # fmt: skip
    finally:
        stop(p)
        sent.stop()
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
    for _, (tick, obs, action) in steps[:: len(steps) // 5]:
        assert tick in logged and obs.shape == (c.obs_dim,) and action.shape == (len(c.action_joints),)
        assert np.isfinite(obs).all() and np.isfinite(action).all()
