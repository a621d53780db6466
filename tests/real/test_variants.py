"""The G1's variants by mode_machine, on the wire: cmr-deploy names the variant it found; a contract that
drives a joint the variant lacks or locks is refused in one line before any frame; one that fits is
driven with kp = kd = 0 on the absent and locked motors (the test's own listener reads every frame)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from dds_helpers import WireListener, arrays, deploy, domain, emulator, stop

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.core.g1_variants import VARIANTS
from cmr_deploy.real.dds import wire

CMR29, CMR12 = ROOT / "export" / "cmr_g1_29dof.onnx", ROOT / "export" / "cmr_g1_12dof.onnx"


def test_the_table():
    assert set(VARIANTS) == {4, 5, 6, 9, 10, 11, 12, 13, 14, 15, 16}
    for mm in (6, 12, 14, 16):
        assert VARIANTS[mm].locked == ("waist_roll_joint", "waist_pitch_joint") and not VARIANTS[mm].absent
    for mm in (4, 10):
        assert len(G1_MOTORS) - len(VARIANTS[mm].absent) == 23
    assert all(m in G1_MOTORS for v in VARIANTS.values() for m in v.unusable())


def _run(mm: int, policy, tmp_path):
    d = domain()
    cmds = WireListener(d, wire.CMD_TOPIC)
    p = emulator(d, "--mode-machine", mm, duration=30)
    try:
        r = deploy(d, "--policy", policy, "--arm", "--duration", 1, "--ramp", 0.5, "--hold", 0.5, "--height-map",
                   "flat", "--log", tmp_path / "r.mcap")  # fmt: skip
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


@pytest.mark.parametrize("mm, model, njoints", [(4, "g1_23dof", 23), (6, "g1_29dof_lock_waist", 27),
                                                (77, "g1_29dof", 29)])  # fmt: skip
def test_the_emulator_is_the_variants_model(mm, model, njoints):
    """cmr-robot-sim --mode-machine N: that variant's model, its absent and locked joints welded, their
    motors reporting 0 rad (the absent ones nothing at all) while the rest hang on the gantry."""
    from cmr_deploy.real.emulator.robot import Emulator, EmulatorConfig

    emu = Emulator(EmulatorConfig(mode_machine=mm, height_map=None))
    assert emu.env.model.njnt - 1 == njoints == len(emu.motors)  # hinges besides the free base
    assert Path(emu.env.cfg.robot).stem == model
    for _ in range(100):
        rec = emu.step()
    ms = rec["motor_state"]
    gone = np.setdiff1d(np.arange(len(G1_MOTORS)), emu.motors)
    assert not ms["q"][gone].any() and not ms["dq"][gone].any()
    absent = [G1_MOTORS.index(j) for j in VARIANTS[mm].absent] if mm in VARIANTS else []
    assert not ms["temperature"][absent].any() and ms["temperature"][emu.motors].all()


def test_an_upper_body_without_legs_has_no_model_to_emulate():
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.real.emulator.robot import Emulator, EmulatorConfig

    with pytest.raises(CmrError, match="--mode-machine 9: G1 dual-arm upper body has no legs"):
        Emulator(EmulatorConfig(mode_machine=9, height_map=None))
