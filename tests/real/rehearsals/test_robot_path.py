"""Every path of cmr-deploy's state machine on the wire against the emulator, judged by a listener of the
test's own (`WireListener`: the vendor's type, deserializer and CRC), not by the runtime's log: the arming
ramp from the measured pose, the remote's and the terminal's buttons, each latch and signal ending in
damping (kp 0, kd > 0 on every motor) in the policy state, and the refusals that send no frame."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from support import ROOT
from support.dds import (
    Live,
    WireListener,
    arrays,
    deploy,
    domain,
    emulator,
    is_damping,
    is_stiff,
    read_log,
    shared_bus,
    stop,
    unless_starved,
)
from support.helpers import contract_for_tests
from support.onnx_models import linear_policy, nan_on_command_policy

from cmr_deploy.core.g1 import G1_MOTORS, MOTOR_INDEX
from cmr_deploy.real.dds import wire

pytest.importorskip("unitree_sdk2py")
CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
STEP = 50.0 * 0.002  # rad: the default slew limit (50 rad/s) over one 2 ms frame
EXIT_DAMPING = 1.0  # s of damping frames before exit (the runtime's default)
N = len(G1_MOTORS)


@pytest.fixture(scope="module")
def zero_policy(tmp_path_factory):
    """action 0: the contract's default pose held by its PD (the teacher's 29-DOF contract)."""
    return linear_policy(tmp_path_factory.mktemp("path") / "zero.onnx", contract_for_tests())


def states_before(listener: WireListener, t_ns: int) -> np.ndarray:
    """q per motor of the last LowState taken before `t_ns`."""
    got = [m for t, m in listener.frames() if t < t_ns]
    assert got, "no LowState before the first stiff frame"
    return arrays(got[-1])["q"]


def check_ramp_from_measured(cmds: WireListener, states: WireListener) -> float:
    """The first stiff frame's targets are the pose measured just before it, within one slew step, per
    motor; the next frames move on by at most a step each. Returns how far from zero that pose was (rad)."""
    frames = cmds.frames()
    k = next(i for i, (_, m) in enumerate(frames) if is_stiff(m))
    t0, first = frames[k]
    measured = states_before(states, t0)
    q = arrays(first)["q"]
    err = np.abs(q - measured)
    worst = int(err.argmax())
    assert err.max() <= STEP + 0.02, (
        f"first stiff frame: {G1_MOTORS[worst]} commanded {q[worst]:.3f} rad, measured {measured[worst]:.3f} rad"
    )  # 0.02: the robot moves in the ~2 ms between the state read and the listener's copy
    qs = np.array([arrays(m)["q"] for _, m in frames[k : k + 50]])
    assert np.abs(np.diff(qs, axis=0)).max() <= STEP + 1e-6
    return float(np.abs(measured).max())


def test_the_arming_ramp_starts_from_the_measured_pose(zero_policy, tmp_path):
    """--arm: after the damping second the G1 hangs on its gantry with knees and elbows far from zero;
    the first stiff frame commands that pose (not the damping frame's q = 0), then ramps to the default."""
    def once():
        d = domain()
        cmds, states = WireListener(d), WireListener(d, wire.STATE_TOPIC)
        p = emulator(d, duration=30)
        try:
            r = deploy(d, "--policy", zero_policy, "--arm", "--duration", 0.3, "--ramp", 1.0, "--hold", 0.3,
                       "--log", tmp_path / "run.mcap")
        finally:
            stop(p)
            cmds.stop()
            states.stop()
        return r, cmds, states

    r, cmds, states = unless_starved(once)
    assert r.returncode == 0, r.stderr
    far = check_ramp_from_measured(cmds, states)
    assert far > 0.5, f"the pose at arming was within {far:.2f} rad of zero: the check shows nothing"
    # the hold is the contract's default pose, reached by the ramp's end
    c = contract_for_tests()
    want = np.zeros(N)
    want[[MOTOR_INDEX[j] for j in c.joint_names]] = c.default_pos
    held = [arrays(m)["q"] for _, m in cmds.frames() if is_stiff(m)]
    np.testing.assert_allclose(held[-1], want, atol=1e-6)


def events(log) -> list[dict]:
    return [e for _, e in read_log(log)["events"] if e.get("kind") == "state"]


def damped_after(cmds: WireListener, t_ns: int) -> list:
    return [m for t, m in cmds.frames() if t > t_ns]


def test_the_remote_drives_the_state_machine(zero_policy, tmp_path):
    """The remote's start (ramp from the measured pose), A (policy), B (damping, latched: start and A do
    nothing after it), select (exit), as a wireless remote script pressed on the emulator."""
    script = tmp_path / "remote.json"
    # start 3 s in: the robot, just released by its motion control, swings on the gantry for about 1 s of
    # the emulator's time, more of the wall's on a loaded machine (a start pressed while it moves is ignored)
    presses = [(3.0, "start"), (5.6, "A"), (6.6, "B"), (7.0, "start"), (7.4, "A"), (7.8, "select")]
    entries = [e for t, b in presses for e in ({"t": t, "buttons": [b]}, {"t": t + 0.15})]
    script.write_text(json.dumps(entries))
    d = domain()
    cmds, states = WireListener(d), WireListener(d, wire.STATE_TOPIC)
    p = emulator(d, "--remote", script, "--gantry", 30, duration=40)
    log = tmp_path / "run.mcap"
    try:
        r = deploy(d, "--policy", zero_policy, "--log", log)
    finally:
        stop(p)
        cmds.stop()
        states.stop()
    assert r.returncode == 0, r.stderr
    ev = events(log)
    assert [(e["state"], e["why"]) for e in ev] == [
        ("damping", "first LowState received"),
        ("ramp", "start pressed"),
        ("hold", "at the default pose"),
        ("policy", "A pressed"),
        ("damping", "B pressed"),
    ], ev
    assert "select pressed" in r.stderr
    check_ramp_from_measured(cmds, states)
    frames = cmds.frames()
    k = max(i for i, (_, m) in enumerate(frames) if is_stiff(m))
    after = [m for _, m in frames[k + 1 :]]
    assert len(after) > 0.8 * (7.8 - 6.6 + EXIT_DAMPING) / 0.002 and all(is_damping(m) for m in after)


@pytest.mark.slow  # 15-20 s of DDS: CI's slow part keeps the default suite short
def test_a_remote_that_freezes_while_commanding_ends_in_damping(zero_policy, tmp_path):
    """The remote's sticks as the command (no --commands): its frames frozen (the emulator's remote_freeze,
    4.4 s into the policy, ly held at 0.5) latch damping remote_timeout_s (1 s) later, not before: the
    live remote's frames change (its jitter) while the same stick is held for 3 s."""
    script = tmp_path / "remote.json"
    presses = [(2.0, "start"), (4.6, "A")]
    entries = [e for t, b in presses for e in ({"t": t, "buttons": [b]}, {"t": t + 0.15})] + [{"t": 5.0, "ly": 0.5}]
    script.write_text(json.dumps(entries))
    d = domain()
    cmds = WireListener(d)
    p = emulator(d, "--remote", script, "--gantry", 30, "--fault", "remote_freeze@8", duration=40)
    log = tmp_path / "run.mcap"
    try:
        live = Live(d, "--policy", zero_policy, "--ramp", 0.5, "--log", log)
        live.wait_for("damping latched: remote frozen", timeout=60)
        live.p.send_signal(signal.SIGINT)
        rc, err = live.finish()
    finally:
        stop(p)
        cmds.stop()
    assert "with the sticks at lx " in err and "ly +0.50" in err, err
    ev = events(log)
    t_policy = next(e["t_ns"] for e in ev if e["state"] == "policy")
    latch = next(e for e in ev if e["state"] == "damping" and e["t_ns"] > t_policy)
    assert latch["why"].startswith("remote frozen") and 3.9 < (latch["t_ns"] - t_policy) / 1e9 < 5.0, ev
    after = [m for t, m in cmds.frames() if t > latch["t_ns"] + 5e6]
    assert len(after) > 100 and all(is_damping(m) for m in after)


def test_keys_on_a_terminal_and_piped_input(zero_policy, tmp_path):
    """On a pseudo-terminal the keys s, a, b, q are the remote's start, A, B, select; b latches (s does
    nothing after it). Piped stdin is not read: 'sa' piped never arms; SIGINT then damps and exits."""
    d = domain()
    cmds = WireListener(d)
    p = emulator(d, "--gantry", 60, duration=60)
    master, slave = os.openpty()
    log = tmp_path / "tty.mcap"
    try:
        live = Live(d, "--policy", zero_policy, "--ramp", 0.5, "--log", log, stdin=slave)
        os.close(slave)
        live.wait_for("state waiting -> damping")
        assert any("keys: s = start" in ln for ln in live.lines)
        os.write(master, b"a")  # A in damping: nothing
        # the robot, just released by its motion control, settles in damping (start needs it still: on a loaded
        # machine the emulator's physics lags and it takes longer); a start pressed while it moves is ignored
        # with the reason, and pressed again, as a user would
        time.sleep(1.5)
        for _ in range(20):
            os.write(master, b"s")
            time.sleep(0.5)
            if any("damping -> ramp (start pressed)" in ln for ln in live.lines):
                break
        live.wait_for("damping -> ramp (start pressed)")
        live.wait_for("ramp -> hold")
        os.write(master, b"a")
        live.wait_for("hold -> policy (A pressed)")
        time.sleep(0.5)
        os.write(master, b"b")
        live.wait_for("damping latched: B pressed")
        t_b = time.monotonic_ns()
        os.write(master, b"s")
        time.sleep(0.3)
        os.write(master, b"q")
        rc, err = live.finish()
    finally:
        os.close(master)
        cmds.stop()
        if "live" in locals():
            live.close()  # whatever failed: no cmr-deploy left running (the emulator serves the piped part next)
    assert rc == 0 and "select pressed" in err, err
    assert [e["state"] for e in events(log)] == ["damping", "ramp", "hold", "policy", "damping"]
    after = damped_after(cmds, t_b)
    assert len(after) > 0.8 * (0.3 + EXIT_DAMPING) / 0.002 and all(is_damping(m) for m in after)

    # the same keys piped: never read, the robot stays in damping; SIGINT ends the run in damping
    def pipe_keys(proc):
        proc.stdin.write("sa\n")
        proc.stdin.flush()

    log = tmp_path / "pipe.mcap"
    rc, err, cmds = signalled(d, p, ("--policy", zero_policy), log, "state waiting -> damping", signal.SIGINT, 1.5,
                              stdin=subprocess.PIPE, act=pipe_keys)
    assert "damping latched: SIGINT received" in err, err
    assert [e["state"] for e in events(log)] == ["damping"]
    frames = [m for _, m in cmds.frames()]
    assert len(frames) > 0.8 * (1.5 + EXIT_DAMPING) / 0.002 and all(is_damping(m) for m in frames)


def signalled(dom: int, emu, args: tuple, log, wait: str, sig: int, then_s: float, stdin=subprocess.DEVNULL,
              act=None):
    """cmr-deploy live on `dom` until it prints `wait`, then `act(process)` (if given), `then_s` more in
    the state it is in, then the signal; (exit code, stderr, the listener's LowCmds). Ends the
    emulator `emu` and the listener whatever happens."""
    cmds = WireListener(dom)
    try:
        live = Live(dom, *args, "--log", log, stdin=stdin)
        live.wait_for(wait)
        if act is not None:
            act(live.p)
        time.sleep(then_s)
        live.p.send_signal(sig)
        rc, err = live.finish()
    finally:
        stop(emu)
        cmds.stop()
    return rc, err, cmds


def assert_latched_in_policy(cmds: WireListener, log, why: str, bound_ms: float, states=("policy",)) -> None:
    """The latch with `why` came in the policy state (or one of `states`); from it on, every frame on the wire
    is damping, the first within `bound_ms` of the last stiff one, for the exit's damping second."""
    ev = events(log)
    latch = next((e for e in ev if e["state"] == "damping" and why in e["why"]), None)
    assert latch is not None, ev
    assert latch["previous"] in states, f"the fault landed in {latch['previous']}, not in {states}: {ev}"
    frames = cmds.frames()
    k = max(i for i, (_, m) in enumerate(frames) if is_stiff(m))
    after = frames[k + 1 :]
    assert after and all(is_damping(m) for _, m in after)
    assert (after[0][0] - frames[k][0]) / 1e6 <= bound_ms
    assert len(after) > 0.8 * EXIT_DAMPING / 0.002


LATCHES = {  # case -> (emulator args, deploy args beyond --policy, what the runtime says, bound ms)
    "stale-map": (("--fault", "map_stop@4.5", "--terrain", "uneven"), ("--height-map", "topic"),
                  "stale height map on rt/heightmap", 10.0),
    "frozen-tick": (("--fault", "freeze_tick@4.5",), ("--height-map", "flat"), "stale state", 10.0),
    "fall": (("--gantry", 0.1, "--perturb", "kp_scale=0.05"), ("--height-map", "flat"), "fall: tilt", 10.0),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(LATCHES))
def test_each_latch_in_the_policy_ends_in_damping_on_the_wire(tmp_path, case):
    emu_args, args, why, bound = LATCHES[case]
    d = domain()
    cmds = WireListener(d)
    p = emulator(d, *emu_args, duration=30)
    log = tmp_path / "run.mcap"
    try:
        r = deploy(d, "--policy", CMR, "--arm", "--duration", 4, *args, "--log", log, timeout=60)
    finally:
        stop(p)
        cmds.stop()
    assert r.returncode == 3 and why in r.stderr, r.stderr
    # the fall check runs in every stiff state (issue #51): a robot that collapses as the gantry lets go
    # is caught in the ramp or the hold as well as in the policy
    assert_latched_in_policy(cmds, log, why, bound, ("ramp", "hold", "policy") if case == "fall" else ("policy",))


def test_a_policy_that_goes_non_finite_is_damped(tmp_path):
    """An ONNX that outputs NaN once the command script asks vx > 0.4 (0.5 s into the policy): latched in
    the policy state, damping on the wire from the next frame; no NaN ever on the wire."""
    pol = nan_on_command_policy(tmp_path / "nan.onnx", contract_for_tests(), vx_above=0.4)
    script = tmp_path / "cmd.json"
    script.write_text(json.dumps([{"t": 0, "vx": 0.2}, {"t": 0.5, "vx": 0.6}]))
    d = domain()
    cmds = WireListener(d)
    p = emulator(d, duration=30)
    log = tmp_path / "run.mcap"
    try:
        r = deploy(d, "--policy", pol, "--arm", "--duration", 2, "--ramp", 0.5, "--hold", 0.3, "--commands", script,
                   "--log", log)
    finally:
        stop(p)
        cmds.stop()
    assert r.returncode == 3 and "the policy's action is not finite" in r.stderr, r.stderr
    assert_latched_in_policy(cmds, log, "not finite", 10.0)
    t_policy = next(e for e in events(log) if e["state"] == "policy")
    assert t_policy
    for _, m in cmds.frames():
        a = arrays(m)
        assert all(np.isfinite(v).all() for v in a.values())


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_in_the_policy_ends_in_damping(zero_policy, tmp_path, sig):
    d = domain()
    p = emulator(d, duration=40)
    log = tmp_path / "run.mcap"
    args = ("--policy", zero_policy, "--arm", "--ramp", 0.5, "--hold", 0.3)
    rc, err, cmds = signalled(d, p, args, log, "hold -> policy", sig, 0.5)
    name = signal.Signals(sig).name
    assert f"damping latched: {name} received" in err and "Traceback" not in err, err
    assert rc == 0, err
    assert_latched_in_policy(cmds, log, name, 10.0)


class FakeRobot:
    """LowStates of the test's own at 500 Hz on a domain (one record, its quaternion as given), for the
    refusals that need a robot to answer."""

    def __init__(self, dom: int, quat_wxyz):
        self.w = shared_bus(dom).writer(wire.STATE_TOPIC)
        self.rec = wire.new_state()
        self.rec["mode_machine"] = 5
        self.rec["imu_state"]["quaternion"] = quat_wxyz
        self._run = True
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()

    def _loop(self) -> None:
        k = 0
        while self._run:
            k += 1
            self.rec["tick"] = 2 * k
            self.rec["imu_state"]["gyroscope"] = (1e-7 * k, 0.0, 0.0)  # never the same twice, as a live IMU
            self.w.write(wire.sign(self.rec))
            time.sleep(0.002)

    def stop(self) -> None:
        self._run = False
        self._t.join(timeout=5)


def refused(r, *needles) -> None:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and lines and lines[-1].startswith("error: ") and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[-1], lines[-1]


def test_gravity_pointing_up_is_refused_with_no_frame_sent(zero_policy):
    d = domain()
    robot = FakeRobot(d, (0.0, 1.0, 0.0, 0.0))
    cmds = WireListener(d)  # 180 degrees about x: upside down (or w, x, y, z misread)
    try:
        r = deploy(d, "--policy", zero_policy, "--arm")
    finally:
        robot.stop()
        time.sleep(0.2)
        cmds.stop()
    refused(r, "projected gravity", "points up", "refusing to arm")
    assert cmds.raw == [], "a refused run sent a frame"


def test_contracts_the_robot_cannot_run_are_refused_before_the_wire(tmp_path):
    """A control period that is no multiple of the 2 ms writer; a motor neither driven nor locked: one line,
    exit 2, before any DDS endpoint exists (a robot answering on the domain sees no frame)."""
    import dataclasses

    base = contract_for_tests()
    odd = linear_policy(tmp_path / "odd.onnx", dataclasses.replace(base, sim_dt=0.005, decimation=5))  # 25 ms
    keep = [j for j in base.joint_names if "wrist" not in j]
    idx = [base.joint_names.index(j) for j in keep]
    partial = dataclasses.replace(base, joint_names=keep, default_pos=[base.default_pos[i] for i in idx],
                                  kp=[base.kp[i] for i in idx], kd=[base.kd[i] for i in idx], action_joints=keep,
                                  obs_joints=keep)
    idle = linear_policy(tmp_path / "idle.onnx", partial)
    d = domain()
    robot = FakeRobot(d, (1.0, 0.0, 0.0, 0.0))
    cmds = WireListener(d)
    try:
        r1 = deploy(d, "--policy", odd, "--arm")
        r2 = deploy(d, "--policy", idle, "--arm")
    finally:
        robot.stop()
        time.sleep(0.2)
        cmds.stop()
    refused(r1, "control period 0.025 s", "2 ms writer")
    refused(r2, "neither driven nor locked", "wrist")
    assert cmds.raw == []
