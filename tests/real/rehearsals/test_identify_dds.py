"""The measurement loop closed on loopback, each run on its own DDS domain (slow: a minute of excitation
and a two-minute fit each): cmr-robot-sim hanging with a reality gap the test draws -> cmr-deploy
--excite all -> cmr-identify -> every value within identify.TOLERANCE of the drawn one and inside its
interval; the unperturbed emulator neutral; the excitation's frames judged on the wire by a listener of
the test's own (within the safety layer's bounds, never above the hold gains, ending in damping); a
walking log's latency and gains from the motors' torque estimate, the rest refused; the reference G1
(another geometry) fitted with the project's model, every joint's residual reported."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from support import REFERENCE_G1, need
from support.dds import WireListener, deploy, domain, emulator, is_damping, stop

from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP
from cmr_deploy.real.emulator.config import EmulatorConfig
from cmr_deploy.real.emulator.rehearse import draw_gap, excitation_log
from cmr_deploy.real.identification import identify
from cmr_deploy.sim.perturb import Perturbation

pytestmark = pytest.mark.slow
N = len(G1_MOTORS)


def identify_cli(*args) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.identify import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600)


def excite_over_dds(tmp_path, p: Perturbation, listen: bool = False):
    d = domain()
    flags = [f"--perturb={k}={v}" for k, v in p.changed().items()]
    emu = emulator(d, "--hang", 0.2, "--height-map", "none", *flags, duration=150)
    cmds = WireListener(d) if listen else None
    try:
        r = deploy(d, "--excite", "all", "--arm", "--log", tmp_path / "run.mcap", timeout=140)
    finally:
        stop(emu)
        if cmds is not None:
            cmds.stop()
    assert r.returncode == 0 and "excitation done" in r.stderr, r.stderr
    return cmds


def test_recovers_a_drawn_gap_over_dds(tmp_path):
    p = draw_gap(np.random.default_rng(4711))  # not a benchmark seed
    cmds = excite_over_dds(tmp_path, p, listen=True)
    frames = [m for _, m in cmds.frames()]
    q = np.array([[mc.q for mc in m.motor_cmd[:N]] for m in frames])
    kp = np.array([[mc.kp for mc in m.motor_cmd[:N]] for m in frames])
    kd = np.array([[mc.kd for mc in m.motor_cmd[:N]] for m in frames])
    stiff = kp.max(axis=1) > 0
    assert stiff.sum() > 25_000  # the ramp, the hold and the 54 s excitation, at 500 Hz
    assert np.all(kp <= np.array(HOLD_KP) + 1e-3) and np.all(kd[stiff] <= np.array(HOLD_KD) + 1e-3)
    steps = np.abs(np.diff(q[stiff], axis=0)).max()
    assert steps <= 50.0 * 0.002 + 1e-6  # never faster than the slew limit, frame to frame
    assert is_damping(frames[-1])
    r = identify_cli(tmp_path / "run.mcap", "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "out" / "identified.json").read_text())
    for axis in (*identify.AXES, "orientation_bias_rad"):
        v, true = out["axes"][axis], getattr(p, axis)
        assert abs(v["value"] - true) <= identify.TOLERANCE[axis], (axis, v, true)
        assert v["low"] <= true <= v["high"], (axis, v, true)
    assert not out["fit"]["unexplained"], out["fit"]["residual_after"]


def test_unperturbed_over_dds_is_neutral(tmp_path):
    excite_over_dds(tmp_path, Perturbation())
    r = identify_cli(tmp_path / "run.mcap", "-o", tmp_path / "out", "--no-report")
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "out" / "identified.json").read_text())
    for axis in (*identify.AXES, "orientation_bias_rad", "gyro_bias_rad_s"):
        v = out["axes"][axis]
        assert abs(v["value"] - getattr(Perturbation(), axis)) <= identify.TOLERANCE[axis], (axis, v)


def test_another_model_reports_its_residual(tmp_path):
    """The reference G1 (its own geometry and collision shapes; the same masses and motor constants) on the
    stand, fitted with the project's model: what a stand can see of it is the joints' dynamics, which the
    two share, so the honest answer is neutral within the tolerance, with every joint's residual stated."""
    need(REFERENCE_G1.is_file(), "../shared/reference/g1 (the reference G1 model)")
    excitation_log(tmp_path / "run.mcap", EmulatorConfig(hang_m=0.3, height_map=None, robot=REFERENCE_G1))
    r = identify_cli(tmp_path / "run.mcap", "-o", tmp_path / "out", "--no-report")
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert set(out["fit"]["residual_after"]) == set(G1_MOTORS)
    for axis in identify.AXES:
        v = out["axes"][axis]
        assert abs(v["value"] - getattr(Perturbation(), axis)) <= identify.TOLERANCE[axis], (axis, v)


def test_walking_log_gives_latency_and_gains(tmp_path):
    from support import ROOT

    p = Perturbation(action_latency_ms=16.0, kp_scale=0.9, kd_scale=1.1)
    d = domain()
    emu = emulator(d, *[f"--perturb={k}={v}" for k, v in p.changed().items()], duration=40)
    try:
        r = deploy(d, "--policy", ROOT / "export" / "cmr_g1_29dof.onnx", "--height-map", "flat", "--arm",
                   "--duration", 6, "--log", tmp_path / "walk.mcap", "--commands",
                   ROOT / "examples" / "commands" / "forward.json")
    finally:
        stop(emu)
    assert r.returncode in (0, 3) and "state hold -> policy" in r.stderr, r.stderr  # a fall ends it: the log stays
    r = identify_cli(tmp_path / "walk.mcap", "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    assert "not fitted from a walking log" in r.stderr
    out = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert set(out["axes"]) == set(identify.WALK_AXES)
    for axis in identify.WALK_AXES:
        v = out["axes"][axis]
        assert abs(v["value"] - getattr(p, axis)) <= identify.WALK_TOLERANCE[axis], (axis, v)
    rec = identify_cli(tmp_path / "walk.mcap", "--rrd", tmp_path / "walk.rrd")
    assert rec.returncode == 0 and (tmp_path / "walk.rrd").stat().st_size > 100_000, rec.stderr


def test_the_remote_runs_and_stops_the_excitation(tmp_path):
    """Without --arm the remote moves it on: start (ramp to the stand pose), A (the excitation), and B damps
    in the middle of it, latched (A does nothing after it), judged on the wire. A run that a loaded machine
    ended in damping for stale state (the watchdog doing its job: no LowState for 50 ms) says nothing of
    the remote, so it runs once more; two such runs fail."""
    from support.dds import is_stiff, read_log

    script = tmp_path / "remote.json"
    presses = [(2.0, "start"), (4.6, "A"), (7.0, "B"), (7.4, "A"), (7.8, "select")]  # start: once settled
    script.write_text(json.dumps([e for t, b in presses for e in ({"t": t, "buttons": [b]}, {"t": t + 0.15})]))
    log, runs = tmp_path / "run.mcap", []
    for _ in range(2):
        d = domain()
        cmds = WireListener(d)
        p = emulator(d, "--hang", 0.2, "--height-map", "none", "--remote", script, duration=40)
        try:
            r = deploy(d, "--excite", "left_leg", "--log", log)
        finally:
            stop(p)
            cmds.stop()
        runs.append(r.stderr)
        if "excitation ended in damping before its end: stale state" not in r.stderr:
            break
    assert r.returncode == 3 and "excitation ended in damping before its end: B pressed" in r.stderr, runs
    states = [e for _, e in read_log(log)["events"] if e.get("kind") == "state"]
    assert [(e["state"], e["why"]) for e in states] == [
        ("damping", "first LowState received"), ("ramp", "start pressed"), ("hold", "at the default pose"),
        ("excite", "A pressed"), ("damping", "B pressed")]
    frames = [m for _, m in cmds.frames()]
    k = max(i for i, m in enumerate(frames) if is_stiff(m))
    moving = np.array([[mc.q for mc in m.motor_cmd[:N]] for m in frames[: k + 1]])
    assert np.ptp(moving[-500:, :6], axis=0).max() > 0.02  # it was exciting the leg when B came
    after = frames[k + 1 :]
    assert len(after) > 0.8 * (6.8 - 6.0) / 0.002 and all(is_damping(m) for m in after)


def test_a_gap_the_values_cannot_explain_is_reported(tmp_path):
    """The emulated robot's left shin and foot 2.5 x heavier, their centres of mass 5 cm lower (a mass the
    six values do not model), fitted with the project's model: the joints it cannot explain are named in
    one line and in identified.json (residual > identify.UNEXPLAINED), not passed off as a kp or armature."""
    import mujoco

    from cmr_deploy.sim.mjcf import DEFAULT_ROBOT

    spec = mujoco.MjSpec.from_file(str(DEFAULT_ROBOT))
    for b in spec.bodies:
        if b.name in ("left_knee_link", "left_ankle_roll_link"):
            b.mass, b.ipos = b.mass * 2.5, b.ipos + np.array([0.0, 0.0, -0.05])
    (tmp_path / "heavy.xml").write_text(spec.to_xml())
    cfg = EmulatorConfig(hang_m=0.2, height_map=None, robot=tmp_path / "heavy.xml")
    excitation_log(tmp_path / "run.mcap", cfg, groups=("left_leg",))
    r = identify_cli(tmp_path / "run.mcap", "-o", tmp_path / "out", "--no-report")
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert len(out["fit"]["unexplained"]) >= 3, out["fit"]["residual_after"]
    assert "the model does not explain them" in r.stderr and "left_hip_pitch_joint" in r.stderr
