"""The robot's own motion control (issue #51) in-process: cmr-deploy's client of the motion_switcher
service reads its answers and refuses what it cannot read, releases when told; cmr-robot-sim's service
answers as the vendor's does and holds the robot until released; the options' ranges. On the wire:
tests/real/rehearsals/test_motion_control_driven.py; the vendor's own client and server:
tests/real/rehearsals/test_dds_versions.py."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support import ROOT

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, stand_pose
from cmr_deploy.real.dds import wire
from cmr_deploy.real.dds.rpc import API_NOT_IMPLEMENTED, API_TIMEOUT
from cmr_deploy.real.emulator.motion_service import MotionService
from cmr_deploy.real.runtime import motion_control

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


class FakeClient:
    """Answers CheckMode and ReleaseMode from a list of (code, data) per call."""

    def __init__(self, *answers):
        self.answers, self.calls = list(answers), []

    def call(self, api_id, parameter, timeout):
        self.calls.append(api_id)
        return self.answers.pop(0)


def test_check_mode_reads_the_services_answer_and_refuses_what_it_cannot_read():
    assert motion_control.check_mode(FakeClient((0, '{"form": "0", "name": "ai"}')), 1.0) == "ai"
    assert motion_control.check_mode(FakeClient((0, '{"form": "0", "name": ""}')), 1.0) == ""
    with pytest.raises(CmrError, match="no answer from the robot's motion_switcher service .* within 2 s"):
        motion_control.check_mode(FakeClient((API_TIMEOUT, None)), 2.0)
    with pytest.raises(CmrError, match="answered CheckMode with error 7005"):
        motion_control.check_mode(FakeClient((7005, "")), 1.0)
    with pytest.raises(CmrError, match="answered CheckMode with 'not json'"):
        motion_control.check_mode(FakeClient((0, "not json")), 1.0)


def test_ensure_released_refuses_an_active_mode_and_releases_when_told(monkeypatch):
    monkeypatch.setattr(motion_control, "RELEASE_PAUSE", 0.0)
    active, released = (0, json.dumps({"name": "ai"})), (0, json.dumps({"name": ""}))
    with pytest.raises(CmrError, match=r"motion control is active \(motion_switcher mode 'ai'\).*L2 \+ R2"):
        motion_control.ensure_released(FakeClient(active), False, 1.0, echo=lambda s: None)
    c = FakeClient(active, (0, ""), released)
    assert motion_control.ensure_released(c, True, 1.0, echo=lambda s: None) == "ai"
    assert c.calls == [motion_control.CHECK_MODE, motion_control.RELEASE_MODE, motion_control.CHECK_MODE]
    stuck = FakeClient(active, *[(0, ""), active] * motion_control.RELEASE_TRIES)
    with pytest.raises(CmrError, match="still active after 5 ReleaseMode calls"):
        motion_control.ensure_released(stuck, True, 1.0, echo=lambda s: None)


def test_the_emulated_service_answers_as_the_vendors_does():
    s = MotionService(active=True)
    assert s.handle(motion_control.CHECK_MODE, "{}") == (0, '{"form": "0", "name": "ai"}')
    assert s.handle(1002, '{"name": "ai"}') == (API_NOT_IMPLEMENTED, "")  # SelectMode: not played
    assert s.handle(motion_control.RELEASE_MODE, "{}") == (0, "") and not s.active
    assert json.loads(s.handle(motion_control.CHECK_MODE, "{}")[1])["name"] == ""


def test_an_active_motion_control_holds_the_robot_and_overrides_lowcmd():
    from cmr_deploy.real.emulator.config import EmulatorConfig
    from cmr_deploy.real.emulator.robot import Emulator

    emu = Emulator(EmulatorConfig(motion_control=True, height_map=None))
    limp = wire.sign(wire.new_cmd())  # every motor disabled: no torque, were it applied
    limp["mode_machine"] = emu.cfg.mode_machine
    for _ in range(500):  # 1 s on the gantry
        assert not emu.accept(wire.sign(limp))
        rec = emu.step()
    q = np.asarray(rec["motor_state"]["q"][: len(G1_MOTORS)])
    assert np.abs(q - stand_pose()).max() < 0.1 and emu.counts["overridden"] == 500  # held, not limp
    emu.service.handle(motion_control.RELEASE_MODE, "{}")
    assert emu.accept(wire.sign(limp)) and emu.counts["cmd"] == 1


def test_the_new_options_refuse_bad_values(tmp_path):
    from support.helpers import assert_refused, invoke

    from cmr_deploy.cli.deploy import main as deploy_cli
    from cmr_deploy.cli.robot_sim import main as robot_sim

    log = tmp_path / "x.mcap"
    r = invoke(deploy_cli, ["--policy", CMR, "--remote-timeout", 0, "--log", log])
    assert_refused(r, "--remote-timeout")
    assert not log.exists()
    assert_refused(invoke(robot_sim, ["--motion-control", "off"]), "--motion-control", "'off'")
