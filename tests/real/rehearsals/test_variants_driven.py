"""The G1's variants by mode_machine, on the wire: cmr-deploy names the variant it found; a contract that
drives a joint the variant lacks or locks is refused in one line before any frame; one that fits is
driven with kp = kd = 0 on the absent and locked motors (the test's own listener reads every frame). The
table and the emulator's models in-process: tests/real/test_variants.py."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT
from support.dds import WireListener, arrays, deploy, domain, emulator, stop, unless_starved

from cmr_deploy.core.g1_variants import VARIANTS
from cmr_deploy.real.dds import wire

CMR29, CMR12 = ROOT / "export" / "cmr_g1_29dof.onnx", ROOT / "export" / "cmr_g1_12dof.onnx"


def _run(mm: int, policy, tmp_path):
    return unless_starved(lambda: _once(mm, policy, tmp_path))


def _once(mm: int, policy, tmp_path):
    d = domain()
    cmds = WireListener(d, wire.CMD_TOPIC)
    p = emulator(d, "--mode-machine", mm, duration=30)
    try:
        r = deploy(d, "--policy", policy, "--arm", "--duration", 1, "--ramp", 0.5, "--hold", 0.5, "--height-map",
                   "flat", "--log", tmp_path / "r.mcap")
    finally:
        stop(p)
        cmds.stop()
    return r, [m for _, m in cmds.frames()]


@pytest.mark.parametrize("mm, policy, says", [(6, CMR29, "locks waist_roll_joint"), (4, CMR29, "has no waist_roll")])
def test_a_contract_driving_a_locked_or_absent_joint_is_refused_before_any_frame(mm, policy, says, tmp_path):
    r, frames = _run(mm, policy, tmp_path)
    assert r.returncode == 2 and says in r.stderr and "no stiff frame was sent" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not frames


@pytest.mark.parametrize("mm", [6, 4])
def test_a_fitting_contract_runs_with_absent_and_locked_motors_limp(mm, tmp_path):
    """The 12-DOF CMR on a waist-locked and on a 23-DOF G1: armed, driven, the motors the variant lacks or
    locks sent kp = kd = 0 in every frame, the others held (kp > 0 in the hold)."""
    r, frames = _run(mm, CMR12, tmp_path)
    assert r.returncode in (0, 3) and f"mode_machine {mm}" in r.stderr and "state hold -> policy" in r.stderr, r.stderr
    off = VARIANTS[mm].off_mask()
    kp = np.array([arrays(m)["kp"] for m in frames])
    kd = np.array([arrays(m)["kd"] for m in frames])
    assert len(frames) > 500 and not kp[:, off].any() and not kd[:, off].any()
    assert kp[:, ~off].max(axis=0).min() > 0  # every other motor held stiff at some point
