"""The G1's variants by mode_machine in-process: the vendor's table, and the emulator's model of each
variant; cmr-deploy driving them on the wire: tests/real/rehearsals/test_variants_driven.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support import ROOT

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.core.g1_variants import VARIANTS

CMR29, CMR12 = ROOT / "export" / "cmr_g1_29dof.onnx", ROOT / "export" / "cmr_g1_12dof.onnx"


def test_the_table():
    assert set(VARIANTS) == {4, 5, 6, 9, 10, 11, 12, 13, 14, 15, 16}
    for mm in (6, 12, 14, 16):
        assert VARIANTS[mm].locked == ("waist_roll_joint", "waist_pitch_joint") and not VARIANTS[mm].absent
    for mm in (4, 10):
        assert len(G1_MOTORS) - len(VARIANTS[mm].absent) == 23
    assert all(m in G1_MOTORS for v in VARIANTS.values() for m in v.unusable())


@pytest.mark.parametrize("mm, model, njoints", [(4, "g1_23dof", 23), (6, "g1_29dof_lock_waist", 27),
                                                (77, "g1_29dof", 29)])
def test_the_emulator_is_the_variants_model(mm, model, njoints):
    """cmr-robot-sim --mode-machine N: that variant's model, its absent and locked joints welded, their
    motors reporting 0 rad (the absent ones nothing at all) while the rest hang on the gantry."""
    from cmr_deploy.real.emulator.config import EmulatorConfig
    from cmr_deploy.real.emulator.robot import Emulator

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
    from cmr_deploy.real.emulator.config import EmulatorConfig
    from cmr_deploy.real.emulator.robot import Emulator

    with pytest.raises(CmrError, match="--mode-machine 9: G1 dual-arm upper body has no legs"):
        Emulator(EmulatorConfig(mode_machine=9, height_map=None))
