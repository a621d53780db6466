"""The emulator and cmr-deploy on the wire (loopback, own domain each): conformance of both, the
refusals, and (slow) every fault's damping and the closed loop against cmr-sim2sim."""

from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest
from support import ROOT, TEACHER_TOML
from support.dds import (
    WireListener,
    deploy,
    domain,
    emulator,
    is_damping,
    is_stiff,
    read_log,
    rehearse,
    stop,
    unless_starved,
    wait_for_states,
)
from support.onnx_models import linear_policy

from cmr_deploy.core import contract as C
from cmr_deploy.core.g1 import G1_MOTORS, MOTOR_INDEX
from cmr_deploy.real.dds import wire

pytest.importorskip("unitree_sdk2py")  # in CI, conftest fails the run up front without it
CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


def one_line(r, *needles):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert lines and lines[-1].startswith("error: ") and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[-1], lines[-1]


def test_emulator_speaks_the_wire():
    from cmr_deploy.real.dds.endpoints import Bus

    d = domain()
    p = emulator(d, duration=60)
    try:
        got = wait_for_states(Bus("lo", d), 1.5)
    finally:
        stop(p)
    assert len(got) > 100
    ticks = np.array([int(s["tick"]) for s in got])
    assert np.all(np.diff(ticks) > 0) and np.median(np.diff(ticks)) == 2  # ms, one LowState every 2
    assert all(wire.crc_ok(s) for s in got) and {int(s["mode_machine"]) for s in got} == {5}
    first = got[0]["motor_state"]["q"]
    assert first[MOTOR_INDEX["left_knee_joint"]] == pytest.approx(0.3, abs=0.05)  # motor order: the stand pose
    assert first[MOTOR_INDEX["waist_yaw_joint"]] == pytest.approx(0.0, abs=0.05)
    q = got[0]["imu_state"]["quaternion"]
    assert q[0] == pytest.approx(1.0, abs=0.01)  # w first: upright on its gantry


def test_runtime_speaks_the_wire(tmp_path):
    """cmr-deploy --arm: CRC valid by the vendor's CRC, mode_machine copied, every motor enabled, the hold
    frame the contract's default pose in motor order, and a summary of its timing."""
    from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_
    from unitree_sdk2py.utils.crc import CRC

    from cmr_deploy.policy.onnx import OnnxPolicy

    log = tmp_path / "run.mcap"

    def once():
        d = domain()
        p = emulator(d, "--mode-machine", 15, duration=20)  # a 29-DOF variant other than 5: mode_machine copied
        try:
            return deploy(d, "--policy", CMR, "--arm", "--duration", 1, "--ramp", 0.5, "--hold", 0.5,
                          "--height-map", "flat", "--log", log)
        finally:
            stop(p)

    r = unless_starved(once)
    assert r.returncode == 0, r.stderr
    assert "state hold -> policy" in r.stderr and "loop period ms p50" in r.stderr
    rec = read_log(log)
    cmds = [c for _, c in rec["rt/lowcmd"]]
    assert len(cmds) > 500 and len(rec["rt/lowstate"]) > 500
    for c in cmds[::50]:
        vendor = LowCmd_.deserialize(wire.CMD_LAYOUT.to_cdr(c))  # the vendor's type reads our bytes
        assert vendor.crc == CRC().Crc(vendor) and vendor.mode_machine == 15
        assert all(m.mode == 1 for m in vendor.motor_cmd[: len(G1_MOTORS)])
    states = [(t, e) for t, e in rec["events"] if e.get("kind") == "state"]
    assert [e["state"] for _, e in states] == ["damping", "ramp", "hold", "policy", "damping"]
    mc = [(t, e) for t, e in rec["events"] if e.get("kind") == "motion_control"]  # released before any frame
    assert [(e["active"], e["released"]) for _, e in mc] == [("ai", True)] and mc[0][0] < rec["rt/lowcmd"][0][0]
    t_hold = next(t for t, e in states if e["state"] == "hold")
    t_policy = next(t for t, e in states if e["state"] == "policy")
    hold = [c for t, c in rec["rt/lowcmd"] if t_hold + 2e8 < t < t_policy]
    contract = OnnxPolicy(CMR).contract
    want = np.zeros(len(G1_MOTORS))
    want[[MOTOR_INDEX[j] for j in contract.joint_names]] = contract.default_pos
    np.testing.assert_allclose(hold[-1]["motor_cmd"]["q"][: len(G1_MOTORS)], want, atol=1e-6)
    kp = np.zeros(len(G1_MOTORS))
    kp[[MOTOR_INDEX[j] for j in contract.joint_names]] = contract.kp
    np.testing.assert_allclose(hold[-1]["motor_cmd"]["kp"][: len(G1_MOTORS)], kp, rtol=1e-6)
    damped = [c for t, c in rec["rt/lowcmd"] if t > states[-1][0]]  # after the last state change
    assert damped and all(is_damping(c) for c in damped)  # kp 0 and kd > 0 on every motor


def test_runtime_reads_the_height_map_topic(tmp_path):
    """--height-map topic: the emulator's rt/heightmap (50 Hz, our bytes = cyclonedds's for the registered
    type) reaches the policy at every step and the log; a grid the contract does not have: damping."""
    from cmr_deploy.real.dds.idl import HeightMap_

    log = tmp_path / "run.mcap"
    r = rehearse(("--terrain", "uneven"), "--policy", CMR, "--height-map", "topic", "--log", log)
    assert r.returncode == 0, r.stderr
    used = int(re.search(r"height maps used (\d+)", r.stderr).group(1))
    assert used >= 48, r.stderr  # 1 s of policy at 50 Hz
    maps = read_log(log)["rt/heightmap"]
    assert all(m.heights.shape == (15, 15) for _, m in maps)
    # the maps keep coming: a new one at more than half the ~50 policy steps (two free-running 50 Hz
    # clocks and a keep-last-1 reader: a step between two maps reuses one, the next skips one, more so
    # on a loaded machine) and never 100 ms of emulator time without one (the runtime damps at 250 ms)
    gaps = np.diff([m.tick for _, m in maps])
    assert len(maps) > 25 and gaps.max() <= 100, (len(maps), np.unique(gaps, return_counts=True))
    raw = wire.HEIGHT_MAP_LAYOUT.to_cdr(maps[-1][1])
    back = HeightMap_.deserialize(raw)
    assert (back.rows, back.cols, back.tick) == (15, 15, maps[-1][1].tick)
    np.testing.assert_array_equal(np.asarray(back.heights, np.float32), maps[-1][1].heights.ravel().astype(np.float32))
    r = rehearse(("--height-map", "11x11@0.1"), "--policy", CMR, "--height-map", "topic")
    assert r.returncode == 3 and "rt/heightmap: a 11 x 11 grid" in r.stderr, r.stderr


@pytest.mark.slow
def test_no_height_map_on_the_topic_is_damping():
    r = rehearse(("--height-map", "none"), "--policy", CMR, "--height-map", "topic")
    assert r.returncode == 3 and "stale height map on rt/heightmap: none received" in r.stderr, r.stderr


def test_no_robot_on_the_domain():
    r = deploy(domain(), "--policy", CMR, "--height-map", "flat", "--wait", 0.5, "--log", "/dev/null/x.mcap")
    one_line(r, "--log")  # the log's folder is checked before anything else
    r = deploy(domain(), "--policy", CMR, "--height-map", "flat", "--wait", 0.5)
    one_line(r, "no LowState", "interface lo", "domain")


def test_wrong_interface_and_foreign_mode_machine(tmp_path):
    one_line(deploy(domain(), "--policy", CMR, "--height-map", "flat", "--interface", "nope0"), "--interface nope0")
    d = domain()
    p = emulator(d, "--mode-machine", 77, duration=10)
    try:
        r = deploy(d, "--policy", CMR, "--height-map", "flat", "--arm", "--log", tmp_path / "x.mcap")
    finally:
        stop(p)
    one_line(r, "mode_machine 77 is not in the vendor's table")


def test_a_contract_that_does_not_fit(tmp_path):
    raw = json.loads(C.load_toml(TEACHER_TOML).to_json())
    raw["terms"] = [{"name": "base_lin_vel"}, *raw["terms"]]
    raw["obs_input"] = "obs"
    pol = linear_policy(tmp_path / "lin.onnx", C.from_dict(raw))
    one_line(deploy(domain(), "--policy", pol), "base_lin_vel")
    one_line(deploy(domain(), "--policy", CMR), "height_map", "--height-map topic")
    for bad in ("flat:abc", "flat:5", "mesh", "topic:rt/x"):
        one_line(deploy(domain(), "--policy", CMR, "--height-map", bad), f"--height-map {bad}")


@pytest.mark.parametrize("args, needle", [
    (("--height-map", "15x15"), "--height-map: expected ROWSxCOLS@SPACING"),
    (("--height-map", "0x15@0.1"), "--height-map: expected ROWSxCOLS@SPACING"),
    (("--fault", "melt@1"), "--fault melt@1"),
    (("--terrain", "lava"), "unknown terrain 'lava'"),
    (("--perturb", "locked_hold_scale=1"), "--perturb locked_hold_scale: the emulator locks no joints"),
])
def test_emulator_bad_options_are_one_line(args, needle):
    p = emulator(domain(), *args, duration=5)
    try:
        _, err = p.communicate(timeout=60)
    finally:
        stop(p)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert p.returncode == 2 and "Traceback" not in err and lines[-1].startswith("error: ") and needle in lines[-1], err


def test_another_controller_on_lowcmd_is_refused(tmp_path):
    from cmr_deploy.real.dds.endpoints import Bus

    d = domain()
    p = emulator(d, duration=15)
    bus = Bus("lo", d)
    other = bus.writer(wire.CMD_TOPIC)  # the robot's own controller, say
    try:
        deadline = time.monotonic() + 30
        while other.matched() < 1 and time.monotonic() < deadline:  # the emulator's reader sees it: it is live
            time.sleep(0.1)
        assert other.matched() >= 1, "the other writer was never matched on the bus"
        r = deploy(d, "--policy", CMR, "--height-map", "flat", "--arm", "--log", tmp_path / "x.mcap")
    finally:
        stop(p)
    one_line(r, "another writer publishes rt/lowcmd")
    log = read_log(tmp_path / "x.mcap")
    assert log["rt/lowcmd"] == [], "frames were sent beside another controller"


FAULTS = {  # fault (START s from the first LowCmd: 0.5 s into the policy) -> (latches damping?, what it says)
    "stop@4.5": (True, "stale state"),
    "die@4.5": (True, "stale state"),
    "crc@4.5": (True, "stale state"),  # every frame dropped for its CRC: no state
    "short@4.5": (True, "stale state"),  # every frame cut short: Cyclone drops them on receipt, no state
    "freeze_imu@4.5": (True, "stale IMU"),
    "delay@4.5:80": (True, "stale state"),  # at its onset no frame for 80 ms: beyond the 50 ms watchdog
    "delay@4.5:20": (False, None),  # a 20 ms onset gap, then frames as regular as before, 20 ms late: goes on
    "drop@4.5+1:0.5": (False, None),  # half the frames lost: the loop goes on, gaps counted
    "duplicate@4.5+1": (False, None),
}


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(FAULTS))
def test_each_fault_ends_in_damping_within_the_watchdog(tmp_path, fault):
    """Each fault lands in the policy state (its time counts from the first LowCmd); one that latches
    ends in damping frames (kp 0, kd > 0) within the watchdog of the last good state; one that does not
    is seen in the run (gaps, repeats, a late onset) while the policy runs on to its --duration."""
    damps, says = FAULTS[fault]
    d = domain()
    wire_states = None if damps else WireListener(d, wire.STATE_TOPIC)  # every LowState sent, as sent
    p = emulator(d, "--fault", fault, duration=20)
    log = tmp_path / "run.mcap"
    try:
        r = deploy(d, "--policy", CMR, "--arm", "--duration", 3, "--height-map", "flat", "--log", log, timeout=60)
    finally:
        stop(p)
        if wire_states is not None:
            wire_states.stop()
    rec = read_log(log)
    states = [(t, e) for t, e in rec["events"] if e.get("kind") == "state"]
    t_policy = next(t for t, e in states if e["state"] == "policy")
    if not damps:
        assert r.returncode == 0 and "--duration 3 s of policy done" in r.stderr, r.stderr
        t_end = states[-1][0]  # the policy's end (one clock: CLOCK_MONOTONIC is the machine's)
        got = [(t, m.tick) for t, m in wire_states.frames() if t_policy < t < t_end]
        ticks = np.array([k for _, k in got])
        if fault.startswith("drop"):  # about half of 1 s of 500 Hz ticks missing while the policy ran
            assert 150 < (ticks.max() - ticks.min()) / 2 + 1 - len(np.unique(ticks)) < 350
        elif fault.startswith("duplicate"):  # each tick of 1 s sent twice
            assert 400 < len(ticks) - len(np.unique(ticks)) < 600
        else:  # delay: the onset gap of ~20 ms while the policy ran
            gap = np.diff([t for t, _ in got]).max() / 1e6
            assert 15 <= gap <= 50, gap
        return
    assert r.returncode == 3 and says in r.stderr, r.stderr
    latch_t, latch = next((t, e) for t, e in states if e["state"] == "damping" and says.split()[0] in e["why"])
    assert latch["previous"] == "policy", f"the fault landed in {latch['previous']}: {states}"
    good = [t for t, s in rec["rt/lowstate"] if wire.crc_ok(s)]
    gone = fault.startswith(("stop", "die", "crc", "short", "delay"))  # faults after which no good state comes
    last_good = max(t for t in good if t < latch_t) if gone else None
    first_damp = next(t for t, c in rec["rt/lowcmd"] if t >= latch_t and not is_stiff(c))
    if last_good is not None:
        assert (first_damp - last_good) / 1e6 <= 50 + 20  # watchdog 50 ms + one 2 ms tick + scheduling slack
    after = [c for t, c in rec["rt/lowcmd"] if t >= first_damp]
    assert len(after) > 400 and all(is_damping(c) for c in after)  # the exit's second of damping, kd > 0


WALKS = {  # test id -> (export, emulator terrain, --height-map)
    "cmr29-flat": ("cmr_g1_29dof", "flat", "flat"),
    "cmr29-uneven-topic": ("cmr_g1_29dof", "uneven", "topic"),  # the map from rt/heightmap
    "cmr12-flat": ("cmr_g1_12dof", "flat", "flat"),  # upper body held by PD, as on the robot (and in sim here)
    "him12-flat": ("him_g1_12dof", "flat", "flat"),
    "lcp12-flat": ("lcp_g1_12dof", "flat", "flat"),
    "naive12-flat": ("naive_g1_12dof", "flat", "flat"),
}


def walk_through_dds(run_dir, policy, terrain: str, height_map: str) -> tuple[float, float, float]:
    """One 20 s closed-loop walk at vx 0.5 m/s through DDS (emulator + runtime, a domain of its own):
    (max tilt rad, mean heading-velocity error m/s over the walk, state-to-command p50 ms)."""
    run_dir.mkdir()
    d = domain()
    truth = run_dir / "truth.json"
    script = run_dir / "cmd.json"
    script.write_text(json.dumps([{"t": 0, "vx": 0.5}]))
    p = emulator(d, "--truth", truth, "--terrain", terrain, duration=32)
    try:
        r = deploy(d, "--policy", policy, "--arm", "--duration", 20, "--commands", script, "--height-map",
                   height_map, "--log", run_dir / "run.mcap", timeout=90)
    finally:
        stop(p)
        time.sleep(0.5)
    fell = r.returncode == 3 and "run ended in damping before --duration: fall:" in r.stderr
    assert r.returncode == 0 or fell, r.stderr  # a fall is one off walk (the caller runs a second); else broken
    deadline = time.monotonic() + 20
    while not truth.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    tr = json.loads(truth.read_text())
    t, v, tilt = np.array(tr["t"]), np.array(tr["heading_velocity"]), np.array(tr["tilt"])
    start = 3.5 + 2.0  # the policy holds the robot from ~3.5 s (damping 1, ramp 2, hold 1 after the first frame)
    walk = (t > start + 2.0) & (t < start + 18.0)
    err = float(np.linalg.norm(v[walk, :2] - [0.5, 0.0], axis=1).mean())
    lat = float(re.search(r"state-to-command ms p50 ([\d.]+)", r.stderr).group(1))
    if fell:  # the runtime damped on the fall: the walk's tilt and tracking after it are not a walk's
        return max(float(tilt.max()), 1.0), float("inf"), lat
    return float(tilt[walk].max()), err, lat


@pytest.mark.slow
@pytest.mark.parametrize("case", list(WALKS))
def test_closed_loop_walks_through_dds_as_in_sim2sim(tmp_path, case):
    """A shipped export walks 20 s through DDS: no fall, and its tracking error is within the spread of
    cmr-sim2sim's episodes on the same command (vx 0.5 m/s) and terrain, with the runtime's measured
    state-to-command latency as the simulator's action latency. One closed-loop walk is one draw of a
    chaotic rollout (on uneven ground the 29-DOF CMR stumbles in a few per cent of sim2sim's episodes
    too), so a second, independent walk is run when the first is off, and the check fails when both are:
    a broken wire or contract fails both."""
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.commands import CommandRanges
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.perturb import Perturbation

    name, terrain, height_map = WALKS[case]
    policy = ROOT / "export" / f"{name}.onnx"
    assert policy.is_file(), f"{policy.name} is not shipped"
    pol = OnnxPolicy(policy)
    straight = CommandRanges(vx=(0.5, 0.5), vy=(0, 0), yaw=(0, 0))
    held = 1.0 if pol.contract.locked_joints else 0.0  # a 12-DOF policy's upper body held by PD, as the emulator does
    walks = []
    for k in range(2):
        tilt, err, lat = walk_through_dds(tmp_path / f"walk{k}", policy, terrain, height_map)
        # the same measured latency in the simulator: the runtime's state-to-command p50 (a DDS hop and the
        # policy call) as the action latency
        late = Perturbation(action_latency_ms=min(lat, 150.0), locked_hold_scale=held)
        cfg = RunConfig(episodes=8, duration=20.0, seed=1, commands=straight, perturb=late, terrain=terrain)
        s = evaluate(pol, cfg)["summary"]["tracking_error_lin"]
        bound = s["mean"] + 3 * s["std"] + 0.05
        walks.append(f"max tilt {tilt:.2f} rad, error {err:.3f} m/s (bound {bound:.3f})")
        if tilt < 1.0 and err <= bound:  # no fall, and tracking as in the simulator
            return
    pytest.fail("both walks off the simulator's: " + "; ".join(walks))


def test_a_frame_of_the_wrong_size_is_dropped_and_counted():
    """Behind Cyclone's own check (it drops truncated samples of this fixed-size type on receipt): a
    frame that still reaches the reader with the wrong length is counted, never decoded or raised."""
    from types import SimpleNamespace

    from cmr_deploy.real.dds.endpoints import Reader

    r = object.__new__(Reader)
    r.layout, r._ref, r.data, r.malformed = wire.STATE_LAYOUT, None, b"", 0
    good = wire.STATE_LAYOUT.to_cdr(wire.sign(wire.new_state()))
    for data in (good[: len(good) // 2], b"", b"\x00\x01\x00\x00" + b"\x00" * 8):
        r._take = lambda *_a, d=data: [(d, SimpleNamespace(valid_data=True))]
        assert r.take() is None
    assert r.malformed == 3 and r.data == b""
    r._take = lambda *_a: [(good, SimpleNamespace(valid_data=True))]
    rec, _ = r.take()
    assert r.data == good and wire.STATE_LAYOUT.to_cdr(rec) == good
