"""cmr-deploy's runtime installed as the robot's computer installs it: Python 3.10, `pip install -e
'.[robot]'` (tools/install_robot_peer.sh: .venv/robot-py310), which brings cyclonedds 0.10.2 (the robot's
DDS), onnxruntime 1.23.2 and no MuJoCo, torch or Rerun; it drives cmr-robot-sim (this interpreter, Cyclone
11) on loopback: the whole sequence to the policy and back to damping, at the 20 ms policy period."""

from __future__ import annotations

import re
import subprocess

import pytest
from support import ROOT, need
from support.dds import WireListener, domain, emulator, is_stiff, stop

from cmr_deploy.real.dds import wire

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
PY310 = ROOT / ".venv" / "robot-py310" / "bin" / "python"


@pytest.fixture(scope="module")
def py310() -> str:
    need(PY310.is_file(), "the runtime on Python 3.10 is absent: bash tools/install_robot_peer.sh")
    return str(PY310)


def test_the_robot_install_has_no_simulator_and_the_robots_dds(py310):
    code = ("import importlib.util as u, sys, importlib.metadata as m; print(sys.version_info[:2], "
            "m.version('cyclonedds'), [n for n in ('mujoco', 'torch', 'rerun') if u.find_spec(n)])")
    r = subprocess.run([py310, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "(3, 10) 0.10.2 []", r.stdout


def test_the_runtime_on_python_3_10_drives_the_emulator(py310, tmp_path):
    d = domain()
    cmds = WireListener(d, wire.CMD_TOPIC)
    p = emulator(d, duration=30)
    try:
        cmd = [py310, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(d), "--policy", str(CMR),
               "--height-map", "flat", "--arm", "--duration", "1", "--ramp", "0.5", "--hold", "0.5", "--wait", "30",
               "--log", str(tmp_path / "r.mcap"), "--release-motion-control"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=90, stdin=subprocess.DEVNULL)
    finally:
        stop(p)
        cmds.stop()
    assert r.returncode == 0 and "state hold -> policy" in r.stderr, r.stderr
    p50 = float(re.search(r"loop period ms p50 ([\d.]+)", r.stderr)[1])
    assert 18.0 <= p50 <= 22.0, r.stderr  # the policy's 20 ms period (the CRC at C speed: zlib)
    frames = [m for _, m in cmds.frames()]  # every CRC checked by the vendor's CRC class
    assert len(frames) > 1000 and any(is_stiff(m) for m in frames) and not is_stiff(frames[-1])
