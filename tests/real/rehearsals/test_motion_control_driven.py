"""cmr-deploy and the robot's own motion control on the wire (issue #51): it refuses in one line while a
motion control is active unless told to release it, releases it with --release-motion-control before its
first frame, and drives a released robot without the flag; judged by the test's own listener. The
service's client and the emulated service in-process: tests/real/test_motion_control.py; the vendor's own
client and server: tests/real/rehearsals/test_dds_versions.py."""

from __future__ import annotations

import pytest
from support import ROOT
from support.dds import WireListener, deploy, domain, emulator, stop, unless_starved

from cmr_deploy.real.dds import wire

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
RUN = ("--policy", CMR, "--height-map", "flat", "--arm", "--duration", 0.5, "--ramp", 0.5, "--hold", 0.5)


def test_cmr_deploy_refuses_an_active_motion_control_and_sends_nothing(tmp_path):
    d = domain()
    cmds = WireListener(d, wire.CMD_TOPIC)
    p = emulator(d, duration=30)
    try:
        r = deploy(d, *RUN, "--log", tmp_path / "r.mcap", release=False)
    finally:
        err = stop(p)
        cmds.stop()
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert "motion control is active (motion_switcher mode 'ai')" in line and "--release-motion-control" in line
    assert cmds.frames() == [] and "overridden 0" in err and "release_mode 0" in err, err[-600:]


def test_cmr_deploy_releases_the_motion_control_before_its_first_frame(tmp_path):
    def once():
        d = domain()
        cmds = WireListener(d, wire.CMD_TOPIC)
        p = emulator(d, duration=40)
        try:
            r = deploy(d, *RUN, "--log", tmp_path / "r.mcap")
        finally:
            err = stop(p)
            cmds.stop()
        return r, err, cmds

    r, err, cmds = unless_starved(once)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "releasing the robot's motion control (mode 'ai')" in r.stderr and "released" in r.stderr
    # every frame came after the release: the emulator overrode none and applied them all
    assert "overridden 0" in err and "release_mode 1" in err, err[-600:]
    assert len(cmds.frames()) > 500


@pytest.mark.slow  # 15-20 s of DDS: CI's slow part keeps the default suite short
def test_a_released_robot_is_driven_without_the_flag(tmp_path):
    d = domain()
    p = emulator(d, "--motion-control", "released", duration=40)
    try:
        r = deploy(d, *RUN, "--log", tmp_path / "r.mcap", release=False)
    finally:
        err = stop(p)
    assert r.returncode == 0 and "robot's motion control: none active" in r.stderr, r.stderr[-2000:]
    assert "release_mode 0" in err and "check_mode 1" in err, err[-600:]
