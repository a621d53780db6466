"""cmr-identify against known perturbations, on excitation logs the emulator makes in-process
(`real.emulator.rehearse`, the left leg only: the default suite's budget; the whole robot over DDS is in
test_identify_dds.py, slow): each drawn value recovered within identify.TOLERANCE (the model error the
benchmark measured, tools/bench/bench_identify.py), the unperturbed emulator neutral within the same; the
outputs usable as they say; bad input one line, exit 2, nothing written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest
from support.helpers import assert_refused, invoke

from cmr_deploy.cli.identify import main as identify_cli
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire
from cmr_deploy.real.emulator.config import EmulatorConfig
from cmr_deploy.real.emulator.rehearse import draw_gap, excitation_log
from cmr_deploy.real.identification import identify
from cmr_deploy.real.log.writer import RunLog
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT
from cmr_deploy.sim.perturb import Perturbation

N = len(G1_MOTORS)


def fitted(tmp_path_factory, name: str, p: Perturbation):
    d = tmp_path_factory.mktemp(name)
    excitation_log(d / "run.mcap", EmulatorConfig(hang_m=0.2, height_map=None, perturb=p), groups=("left_leg",))
    r = invoke(identify_cli, [d / "run.mcap", "-o", d / "out"])
    assert r.exit_code == 0, r.output
    return d, json.loads((d / "out" / "identified.json").read_text())


@pytest.mark.process
def test_recovers_a_drawn_perturbation(tmp_path_factory):
    """One log and fit per test (a worker of its own each: a shared fixture would be made on both)."""
    p = draw_gap(np.random.default_rng(4702))  # a seed the tolerances were not measured on (bench: 0-9)
    d, out = fitted(tmp_path_factory, "perturbed", p)
    for axis in (*identify.AXES, "orientation_bias_rad"):
        v = out["axes"][axis]
        assert abs(v["value"] - getattr(p, axis)) <= identify.TOLERANCE[axis], (axis, v, getattr(p, axis))
        assert v["low"] <= getattr(p, axis) <= v["high"], (axis, v, getattr(p, axis))
    assert max(out["fit"]["residual_after"].values()) < identify.UNEXPLAINED and not out["fit"]["unexplained"]
    after, before = out["fit"]["residual_after"], out["fit"]["residual_before"]
    assert all(after[j] < before[j] for j in after)  # the fit explains what the nominal model does not
    outputs_are_usable(d, out)


@pytest.mark.process
def test_unperturbed_is_neutral_and_bad_input(tmp_path_factory, tmp_path):
    d, out = fitted(tmp_path_factory, "neutral", Perturbation())
    for axis in (*identify.AXES, "orientation_bias_rad", "gyro_bias_rad_s"):
        v = out["axes"][axis]
        ref = getattr(Perturbation(), axis)
        assert abs(v["value"] - ref) <= identify.TOLERANCE[axis], (axis, v)
    bad_input(tmp_path, d)
    log_as_recording(tmp_path, d)


def outputs_are_usable(d, out):
    m = mujoco.MjModel.from_xml_path(str(d / "out" / "identified.xml"))  # compiles, as cmr-sim2sim --robot reads it
    base = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
    knee = m.joint("left_knee_joint").dofadr[0]
    g = out["axes"]["joint_damping"]["groups"]["left_leg"]["value"]
    assert m.dof_damping[knee] == pytest.approx(base.dof_damping[knee] + g)
    arm = out["axes"]["armature_scale"]["groups"]["left_leg"]["value"]
    assert m.dof_armature[knee] == pytest.approx(base.dof_armature[knee] * arm, rel=1e-5)
    right = m.joint("right_knee_joint").dofadr[0]  # groups not fitted keep the file's values
    assert m.dof_damping[right] == base.dof_damping[right]
    assert m.dof_armature[right] == pytest.approx(base.dof_armature[right], rel=1e-5)
    Perturbation.parse(out["perturb"])  # each option is one cmr-sim2sim takes
    text = (d / "out" / "perturb.txt").read_text()
    assert "--perturb action_latency_ms=" in text and "--perturb joint_damping=" in text
    html = (d / "out" / "report.html").read_text()
    assert "fit_left_leg.png" in html and (d / "out" / "fit_left_leg.png").stat().st_size > 10_000


def _tiny_log(path, mode_machine=5, motors=N, events=()):
    """A few LowState / LowCmd frames (and the given events): enough for the checks that come first."""
    log = RunLog(path)
    s, c = wire.new_state(), wire.new_cmd()
    s["mode_machine"] = c["mode_machine"] = mode_machine
    s["imu_state"]["quaternion"] = (1, 0, 0, 0)
    c["motor_cmd"]["mode"][:motors] = 1
    for k in range(20):
        s["tick"] = 2 * k
        log.lowstate(wire.STATE_LAYOUT.to_cdr(wire.sign(s)), k * 2_000_000)
        log.lowcmd(wire.CMD_LAYOUT.to_cdr(wire.sign(c)), k * 2_000_000)
    for e in events:
        log.event(t_ns=1_000_000, **e)
    log.close()
    return path


def bad_input(tmp_path, d):
    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    cut = tmp_path / "cut.mcap"
    data = (d / "run.mcap").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    xml = DEFAULT_ROBOT.read_text().replace('"left_knee_joint"', '"left_knee"')
    other = tmp_path / "other_g1.xml"
    other.write_text(xml)
    cases = [
        ([text], ("not an MCAP",)),
        ([cut], ("cut.mcap", "truncated or corrupt")),
        ([tmp_path / "none.mcap"], ("not found",)),
        ([_tiny_log(tmp_path / "mm.mcap", mode_machine=7)], ("mode_machine 7",)),
        ([_tiny_log(tmp_path / "h1.mcap", motors=20)], ("enable 20 motors", "another motor count")),
        ([_tiny_log(tmp_path / "walk.mcap", events=[{"kind": "state", "state": "policy"}])],
         ("walk.mcap", "in the policy state")),
        ([_tiny_log(tmp_path / "idle.mcap")], ("no excitation in it",)),
        ([d / "run.mcap", "--robot", other], ("left_knee_joint",)),
        ([d / "run.mcap", "--envelope", text], ("results file",)),
    ]
    for args, needles in cases:
        out = tmp_path / "out"
        r = invoke(identify_cli, [*args, "-o", out])
        assert_refused(r, *needles)
        assert not out.exists() and not list(tmp_path.glob(".out.*")), args  # nothing written
    assert_refused(invoke(identify_cli, [d / "run.mcap"]), "give -o DIR")
    assert_refused(invoke(identify_cli, [d / "run.mcap", "--rrd", tmp_path]), "--rrd", "is a folder")
    (tmp_path / "exists").mkdir()
    assert_refused(invoke(identify_cli, [d / "run.mcap", "-o", tmp_path / "exists"]), "exists")
    shutil.rmtree(tmp_path / "exists")


def log_as_recording(tmp_path, d):
    """--rrd alone: the G1's bodies drawn at RATE, each joint's commanded and measured angle, the events."""
    from rerun.chunk import RrdReader

    from cmr_deploy.real.log import log_view
    r = invoke(identify_cli, [d / "run.mcap", "--rrd", tmp_path / "run.rrd"])
    assert r.exit_code == 0, r.output
    rows, static = {}, set()
    for c in RrdReader(str(tmp_path / "run.rrd")).store().stream():
        if c.is_static:
            static.add(c.entity_path)
        else:
            rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    seconds = 1.0 + 2.0 + 13.0  # the rehearsal's settle, the rest and one group
    n = int(seconds * log_view.RATE)
    for path in ("/robot/bodies/left_knee_link", "/joints/left_knee/measured", "/joints/left_knee/commanded",
                 "/torque/left_knee", "/gains/kp"):
        assert abs(rows[path] - n) <= 2, (path, rows.get(path))
    assert rows["/events"] >= 6  # the state changes and each segment's start
    assert any(p.startswith("/robot/bodies/left_knee_link/") for p in static)  # its geoms
    assert not list(tmp_path.glob(".*partial"))


@pytest.mark.process
def test_verdict_beside_the_margins_and_the_policy(tmp_path):
    """--envelope: each identified value placed on each shipped student's margin (results/envelope's sweep);
    --policy: the policy's metrics on the identified model beside the nominal one, paired episodes."""
    from support import ROOT

    p = Perturbation(action_latency_ms=50.0, kp_scale=0.9)  # past the students' 40 ms latency margin
    excitation_log(tmp_path / "run.mcap", EmulatorConfig(hang_m=0.2, height_map=None, perturb=p), groups=("left_leg",))
    r = invoke(identify_cli, [tmp_path / "run.mcap", "-o", tmp_path / "out", "--no-report", "--envelope",
                              ROOT / "results" / "envelope" / "students_29.json", "--policy",
                              ROOT / "export" / "cmr_g1_29dof.onnx", "--episodes", 2])
    assert r.exit_code == 0, r.output
    out = json.loads((tmp_path / "out" / "identified.json").read_text())
    rows = {(m["policy"], m["axis"]): m for m in out["margins"]}
    cmr = rows[("cmr_g1_29dof", "action_latency_ms")]
    assert cmr["margin"][1] == 40 and cmr["verdict"] == "beyond", cmr  # 50 ms +- 3 against a 40 ms margin
    assert rows[("cmr_g1_29dof", "kp_scale")]["verdict"] in ("edge", "beyond", "inside")
    assert "| cmr_g1_29dof |" in (tmp_path / "out" / "margins.md").read_text()
    pol = out["policy"]
    assert pol["episodes"] == 2 and set(pol["metrics"]) == {"fall_rate", "tracking_error_lin", "joint_power",
                                                            "action_rate"}
    assert "identified" in (tmp_path / "out" / "policy.md").read_text()


def test_place_on_a_margin():
    from cmr_deploy.study.gap import place

    m = (0.85, 1.2)  # kp_scale margins: low, high
    assert place({"value": 1.0, "low": 0.9, "high": 1.1}, m, "kp_scale") == "inside"
    assert place({"value": 1.2, "low": 1.15, "high": 1.25}, m, "kp_scale") == "edge"
    assert place({"value": 1.3, "low": 1.25, "high": 1.35}, m, "kp_scale") == "beyond"
    assert place({"value": 0.8, "low": 0.75, "high": 0.84}, m, "kp_scale") == "beyond"
    assert place({"value": 1.0, "low": 0.9, "high": 1.1}, None, "kp_scale").startswith("not decided")
    assert place({"value": 20, "low": 17, "high": 23}, (None, 40), "action_latency_ms") == "inside"


def test_walking_fit_with_a_busy_runtime():
    """A walking log as a loaded machine writes it: the runtime keeps the newest LowState, so 40 % of the
    ticks are missing, and each receipt comes 0.2-8 ms late. The motors' law (tau_est = s_p kp (q_cmd(t - L)
    - q) - s_d kd dq, each torque from the tick before it) is still recovered: against the tick just
    before, timed by the ticks, not against whatever frame the runtime kept before."""
    from cmr_deploy.real.log.logread import Frames, RunLogData

    rng = np.random.default_rng(3)
    n, m, L, sp, sd = 3000, len(G1_MOTORS), 0.016, 0.9, 1.1
    tick = np.arange(n) * 2 + 7000  # ms
    ts = (tick - tick[0]) / 1000.0
    phase = rng.uniform(0, 6.3, m)
    q = 0.3 * np.sin(2 * np.pi * 1.3 * ts[:, None] + phase) + 0.05 * np.sin(2 * np.pi * 4.1 * ts[:, None])
    dq = np.gradient(q, ts, axis=0)
    tc = np.arange(0.0, ts[-1], 0.002) + 0.0007  # commands at 500 Hz on the same clock, a policy's target held 20 ms
    qc = q[np.clip(np.searchsorted(ts, np.floor(tc / 0.02) * 0.02 + 0.03), 0, n - 1)] + 0.05 * np.sin(7.0 * tc)[:, None]
    kp, kd = np.full((tc.size, m), 60.0), np.full((tc.size, m), 2.0)
    tau = np.zeros_like(q)
    held = np.stack([np.interp(ts[1:] - L, tc, qc[:, j]) for j in range(m)], axis=1)
    tau[1:] = sp * 60.0 * (held - q[:-1]) - sd * 2.0 * dq[:-1]
    keep = np.sort(np.concatenate([[0], 1 + rng.choice(n - 1, int(0.6 * n), replace=False)]))
    receipt = 100.0 + ts + rng.uniform(0.0002, 0.008, n)
    states = Frames(receipt[keep], {"tick": tick[keep], "q": q[keep], "dq": dq[keep], "tau": tau[keep]})
    cmds = Frames(tc + 100.0, {"q": qc, "kp": kp, "kd": kd})
    log = RunLogData(Path("walk.mcap"), states, cmds, [])
    sel = np.ones(keep.size, bool)
    _, lat, (p_, d_), *_ = identify.torque_fit(log, sel, list(range(6)))
    tol = identify.WALK_TOLERANCE
    assert abs(lat - 16.0) <= 2.0, lat
    assert abs(p_ - sp) <= tol["kp_scale"] and abs(d_ - sd) <= tol["kd_scale"], (p_, d_)
