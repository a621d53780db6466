"""The robot's own health report and its posture on the wire, judged by the test's own listeners: a hot
motor, a motor's error bits, a spinning pelvis and a robot lying on its side (the emulator's health
faults) are never made stiff, and in a stiff state each ends in damping within 100 ms of the first
LowState that reports it. The thresholds on hand-made records: tests/real/test_health.py."""

from __future__ import annotations

import math

import pytest
from support import ROOT
from support.dds import is_damping, is_stiff, rehearsal

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
KNEE = G1_MOTORS.index("left_knee_joint")
# fault -> (what cmr-deploy says, the LowState that carries it)
FAULTS = {  # the LowState as the vendor's type decodes it (the listener's frames)
    "hot": ("health: motor left_knee_joint at 130 C", lambda m: max(m.motor_state[KNEE].temperature) >= 90),
    "motor_error": ("winding overheating", lambda m: m.motor_state[KNEE].motorstate != 0),
    "spin": ("health: pelvis turning", lambda m: abs(m.imu_state.gyroscope[2]) > 10),
    "tilt": ("", lambda m: _lean(m.imu_state.quaternion) > 1.0),  # rolled 1.5 rad, past cmr-deploy's fall_tilt
}
AT = 9.0  # s from the emulator's start: when the stiff-state test's fault begins


def _lean(q) -> float:
    """rad between the pelvis z axis and up, from the IMU's quaternion (w, x, y, z): cos = 1 - 2 (x^2 + y^2)."""
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2))))


def _run(fault: str, at: float, *args, band_s: float = 3.5):
    """The emulator with `fault` from `at` s after its start, cmr-deploy --arm against it, and the test's
    listeners on both topics: (cmr-deploy's result, LowState frames, LowCmd frames), each frame with its
    writer's timestamp (the order the emulator and cmr-deploy wrote in)."""
    r = rehearsal(("--fault", f"{fault}@{at}", "--gantry", band_s),
                  ("--policy", CMR, "--arm", "--height-map", "flat", *args), listen=(wire.STATE_TOPIC, wire.CMD_TOPIC))
    return r.run, r.listeners[wire.STATE_TOPIC].stamped(), r.listeners[wire.CMD_TOPIC].stamped()


@pytest.mark.parametrize("fault", ["hot", "tilt", pytest.param("motor_error", marks=pytest.mark.slow),
                                   pytest.param("spin", marks=pytest.mark.slow)])
def test_a_robot_that_reports_a_fault_or_lies_down_is_never_made_stiff(fault):
    r, _, cmds = _run(fault, 0, "--duration", 2)
    says = FAULTS[fault][0] or "refusing to arm: not upright: tilt 1."
    assert r.returncode == 3 and says in r.stderr, r.stderr
    assert cmds and not any(is_stiff(m) for _, m in cmds), "a stiff frame left for a robot that may not be armed"
    assert all(is_damping(m) for _, m in cmds)


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(FAULTS))
def test_an_alarm_in_a_stiff_state_damps_within_100_ms(fault):
    """The fault starts 9 s after the emulator (health faults count from its start), while cmr-deploy holds
    the robot on its gantry (a 4 s ramp and a 4 s hold, the gantry kept: the fall check and the health
    report run in every stiff state, not only the policy's): the first LowCmd without stiffness leaves
    within 100 ms of the first LowState that carries the fault, and none stiff after. That LowState is the
    first carrying it whose tick (the emulator's ms since its start) reaches the fault's start, and the
    frames are ordered by their writers' timestamps: CI once found a damping frame before the fault's
    LowState by the times the test's two listeners took them (one listener's thread, woken late on the
    loaded machine, takes a frame after cmr-deploy's answer to it)."""
    r, states, cmds = _run(fault, AT, "--duration", 5, "--ramp", 4, "--hold", 4, band_s=30)
    says = FAULTS[fault][0] or "fall: tilt 1."
    assert r.returncode == 3 and says in r.stderr, r.stderr
    t_fault, tick = next((t, s.tick) for t, s in states if s.tick >= AT * 1000 and FAULTS[fault][1](s))
    assert tick <= AT * 1000 + 4, f"the fault's first LowState has tick {tick}, expected within 4 ms of {AT * 1000:g}"
    before = [(t, m) for t, m in cmds if t < t_fault]
    last = f"last LowCmd {(t_fault - before[-1][0]) / 1e6:.1f} ms before it" if before else "no LowCmd before it"
    assert before and is_stiff(before[-1][1]), f"the fault did not land in a stiff state ({last}): {r.stderr}"
    t_damp = next(t for t, m in cmds if t >= t_fault and not is_stiff(m))
    assert (t_damp - t_fault) / 1e6 <= 100, (t_damp - t_fault) / 1e6
    assert not any(is_stiff(m) for t, m in cmds if t > t_damp)
