"""cmr-deploy and cmr-robot-sim (this process's Cyclone DDS, 11 on Python 3.11) against the robot's own DDS:
a G1 stand-in written against the vendor's Python SDK alone (tests/real/peers/robot_peer.py: its
channels, IDL types and CRC) on cyclonedds 0.10.2 in a Python 3.10 process (tools/install_robot_peer.sh),
both directions, each frame's CRC checked by the vendor's CRC, on loopback and on a veth pair between two
network namespaces the test makes (multicast discovery, as on the robot's Ethernet).

Before the robot types of `cmr_deploy.real.dds.idl`, no sample crossed between the versions and the 0.10.2
process died with a segmentation fault (issue #51): Cyclone 11's Python writes `uint8` as XTypes 1.3's
TK_UINT8, which 0.10 rejects as an invalid type object."""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
import time

import pytest
from support import ROOT, need
from support.dds import as_robot, domain, stop, unless_starved

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
PEER = ROOT / "tests" / "real" / "peers" / "robot_peer.py"
PEER_PYTHON = ROOT / ".venv" / "robot-peer" / "bin" / "python"


@pytest.fixture(scope="module")
def robot_python() -> str:
    need(
        PEER_PYTHON.is_file(),
        "the robot's DDS (Python 3.10, cyclonedds 0.10.2) is absent: bash tools/install_robot_peer.sh",
    )
    return str(PEER_PYTHON)


@pytest.fixture(scope="module")
def veth():
    """Two network namespaces joined by a veth pair, private addresses inside them only; removed afterwards.
    {"robot": (namespace, interface), "controller": (namespace, interface)}."""
    need(os.geteuid() == 0, "network namespaces need root")
    k = os.getpid() % 200
    ns = {
        "robot": (f"cmr{k}r", f"cmr{k}r0", f"10.213.{k}.1/24"),
        "controller": (f"cmr{k}c", f"cmr{k}c0", f"10.213.{k}.2/24"),
    }
    cmds = [["ip", "netns", "add", n] for n, _, _ in ns.values()]
    cmds.append(["ip", "link", "add", ns["robot"][1], "type", "veth", "peer", "name", ns["controller"][1]])
    for n, i, a in ns.values():
        cmds += [
            ["ip", "link", "set", i, "netns", n],
            ["ip", "-n", n, "addr", "add", a, "dev", i],
            ["ip", "-n", n, "link", "set", i, "up", "multicast", "on"],
            ["ip", "-n", n, "link", "set", "lo", "up"],
        ]
    try:
        for c in cmds:
            r = subprocess.run(c, capture_output=True, text=True, timeout=10)
            need(r.returncode == 0, f"network namespaces: {' '.join(c)}: {r.stderr.strip()}")
        yield {k_: (n, i) for k_, (n, i, _) in ns.items()}
    finally:
        for n, _, _ in ns.values():
            subprocess.run(["ip", "netns", "del", n], capture_output=True, timeout=10)


def _in(ns: str | None, cmd: list[str]) -> list[str]:
    return ["ip", "netns", "exec", ns, *cmd] if ns else cmd


def _places(link: str, request) -> tuple[tuple[str | None, str], tuple[str | None, str]]:
    """(namespace, interface) of the robot and of the controller on `link`."""
    if link == "lo":
        return (None, "lo"), (None, "lo")
    v = request.getfixturevalue("veth")
    return v["robot"], v["controller"]


def _peer(python: str, where: tuple[str | None, str], mode: str, dom: int, seconds: float) -> subprocess.Popen:
    ns, iface = where
    return as_robot(subprocess.Popen(_in(ns, [python, str(PEER), mode, str(dom), iface, str(seconds)]),
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))


def _report(p: subprocess.Popen, timeout: float = 60) -> dict:
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, (
        f"the 0.10.2 process ended with {p.returncode} (a negative code is a signal):\n{err[-2000:]}"
    )
    return json.loads(out.strip().splitlines()[-1])


def test_the_robot_types_give_the_robots_type_information(robot_python):
    """The XTypes information of cmr-deploy's LowCmd_ and LowState_ under this process's cyclonedds is, byte
    for byte, what the vendor's types give under the robot's 0.10.2; the vendor's own types under this
    cyclonedds give other information (TK_UINT8), which is why they cannot be used here."""
    from cmr_deploy.real.dds import idl

    r = subprocess.run([robot_python, str(PEER), "typeinfo"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    theirs = json.loads(r.stdout)
    assert theirs["cyclonedds"] == "0.10.2"
    for t in (idl.LowCmd_, idl.LowState_, idl.Request_, idl.Response_):
        t.__idl__.populate()
        t.__idl__.fill_type_data()
        assert hashlib.sha1(b"".join(t.__idl__._xt_bytedata)).hexdigest() == theirs[t.__name__], t.__name__
    from importlib import metadata

    if int(metadata.version("cyclonedds").split(".")[0]) >= 11:
        from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_

        LowCmd_.__idl__.populate()
        LowCmd_.__idl__.fill_type_data()
        assert hashlib.sha1(b"".join(LowCmd_.__idl__._xt_bytedata)).hexdigest() != theirs["LowCmd_"]


@pytest.mark.parametrize("link", ["lo", pytest.param("veth", marks=pytest.mark.slow)])
def test_runtime_drives_a_robot_on_cyclone_0_10(robot_python, link, request, tmp_path):
    """cmr-deploy --arm against the 0.10.2 robot: it receives the robot's LowState (signed by the vendor's
    CRC) and the robot receives cmr-deploy's LowCmd, every one with a valid CRC, stiff in the hold; the
    0.10.2 process lives to the end."""
    robot, ctl = _places(link, request)

    def once():
        d = domain()
        peer = _peer(robot_python, robot, "robot", d, 25)
        try:
            cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(d),
                   "--interface", ctl[1], "--policy", str(CMR), "--height-map", "flat", "--arm", "--duration",
                   "1", "--ramp", "0.5", "--hold", "0.5", "--wait", "20", "--log", str(tmp_path / "r.mcap"),
                   "--release-motion-control"]
            r = subprocess.run(_in(ctl[0], cmd), capture_output=True, text=True, timeout=90,
                               stdin=subprocess.DEVNULL)
            return r, (_report(peer) if r.returncode == 0 else None)
        finally:
            stop(peer)

    r, rep = unless_starved(once)
    assert r.returncode == 0, r.stderr[-3000:]
    sent = int(re.search(r"LowCmd sent (\d+)", r.stderr)[1])
    received = int(re.search(r"LowState received (\d+)", r.stderr)[1])
    assert received > 100 and "bad CRC 0" in r.stderr, r.stderr[-1500:]
    # loss on the way: at most a quarter; what is lost is lost in the Python peer's 10-deep queue when it is
    # short of CPU (86 % arrived with an evaluation on one of this machine's two cores and the suite on both)
    assert rep["n"] >= 0.75 * sent, (rep, sent)
    assert rep["crc_ok"] == rep["n"] and rep["mode_machine"] == [5] and rep["kp_max"] > 10, rep
    # the robot's motion control, on the vendor's rpc Server: asked, released, asked again, before any frame
    assert rep["switcher_calls"][:3] == ["CheckMode", "ReleaseMode", "CheckMode"], rep
    assert rep["motion_control"] == "" and "robot's motion control released" in r.stderr, rep


@pytest.mark.slow  # 10-20 s a link: CI's slow part
@pytest.mark.parametrize("link", ["lo", "veth"])
def test_the_vendors_motion_switcher_client_releases_the_emulators_motion_control(robot_python, link, request):
    """The vendor's MotionSwitcherClient on 0.10.2 against cmr-robot-sim's motion_switcher: CheckMode names
    the active mode, ReleaseMode answers 0, CheckMode then names none; the emulator counts both calls."""
    robot, client = _places(link, request)
    d = domain()
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.robot_sim import main; main()", "--domain", str(d),
           "--interface", robot[1], "--duration", "20", "--height-map", "none"]
    emu = as_robot(subprocess.Popen(_in(robot[0], cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    try:
        time.sleep(3)
        rep = _report(_peer(robot_python, client, "switcher", d, 5))
    finally:
        err = stop(emu)
    assert rep["codes"] == [0, 0, 0], (rep, err[-1500:])
    assert rep["before"]["name"] == "ai" and rep["after"]["name"] == "", rep
    assert "check_mode 2" in err and "release_mode 1" in err, err[-800:]


@pytest.mark.slow  # 15-20 s of DDS: CI's slow part keeps the default suite short
def test_a_robot_without_the_motion_switcher_is_refused_before_any_frame(robot_python, tmp_path):
    """A robot stand-in on 0.10.2 that serves no motion_switcher: cmr-deploy cannot tell whether the robot's
    own motion control is active, says so in one line (exit 2) and sends no LowCmd."""
    d = domain()
    peer = _peer(robot_python, (None, "lo"), "bare", d, 15)  # it outlives cmr-deploy's refusal (5-10 s)
    try:
        cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(d),
               "--policy", str(CMR), "--height-map", "flat", "--arm", "--wait", "15", "--log", str(tmp_path / "r.mcap"),
               "--release-motion-control"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
        rep = _report(peer)
    finally:
        stop(peer)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "no answer from the robot's motion_switcher service" in r.stderr.strip().splitlines()[-1], r.stderr
    assert rep["n"] == 0, rep  # no LowCmd reached it


@pytest.mark.parametrize("link", ["lo", pytest.param("veth", marks=pytest.mark.slow)])
def test_emulator_is_heard_by_a_listener_on_cyclone_0_10(robot_python, link, request):
    """cmr-robot-sim's LowState reaches the vendor's SDK on 0.10.2: ticking, signed, the variant's mode_machine."""
    robot, listener = _places(link, request)  # the emulator plays the robot here: it runs where the robot is
    d = domain()
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.robot_sim import main; main()", "--domain", str(d),
           "--interface", robot[1], "--duration", "30"]
    emu = as_robot(subprocess.Popen(_in(robot[0], cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    try:
        time.sleep(3)  # the emulator imports MuJoCo and builds its model before its first LowState
        rep = _report(_peer(robot_python, listener, "listen", d, 6))
    finally:
        err = stop(emu)
    assert rep["n"] > 500, (rep, err[-1500:])  # 500 Hz for most of 6 s
    assert rep["crc_ok"] == rep["n"] and rep["ticks_increasing"] and rep["mode_machine"] == [5], rep


def test_a_peer_that_cannot_be_matched_is_named_with_the_dds_versions(tmp_path):
    """The vendor's SDK on this process's cyclonedds (11: uint8 as TK_UINT8) publishes LowState that no G1
    type matches: cmr-deploy says so in one line naming both DDS versions, exit 2, and sends nothing."""
    from importlib import metadata

    d = domain()
    peer = _peer(sys.executable, (None, "lo"), "robot", d, 15)  # robot_peer.py under this interpreter
    try:
        time.sleep(1.0)
        cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(d),
               "--policy", str(CMR), "--height-map", "flat", "--arm", "--wait", "4",
               "--log", str(tmp_path / "r.mcap")]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
        rep = _report(peer)
    finally:
        stop(peer)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert "does not match" in line and "unitree_hg::msg::dds_::LowState_" in line, line
    assert f"Cyclone DDS {metadata.version('cyclonedds')}" in line and "Cyclone DDS 0.10" in line, line
    assert rep["n"] == 0  # no LowCmd reached it
