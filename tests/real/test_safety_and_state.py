"""The safety layer over random frames (every frame it lets out is within ranges, slew and gain bounds),
and the robot's observation values equal the simulator's for the same physical state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from support import ROOT

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.runtime import safety
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT, load_spec

N = len(G1_MOTORS)
MODEL = load_spec(DEFAULT_ROBOT).compile()
KP, KD = np.full(N, 100.0), np.full(N, 5.0)
LIM = safety.Limits.from_model(MODEL, 0.05, 50.0, 1.5 * KP, 1.5 * KD)
DT = 0.002  # s between frames: the writer's period
wild = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=200, deadline=None)
@given(q=arrays(float, N, elements=wild), kp=arrays(float, N, elements=wild), kd=arrays(float, N, elements=wild),
       last=arrays(float, N, elements=st.floats(-3, 3)))
def test_every_frame_let_out_is_within_bounds(q, kp, kd, last):
    last = np.clip(last, LIM.q_lo, LIM.q_hi)
    frame = {"q": q, "dq": np.zeros(N), "kp": kp, "kd": kd, "tau": np.zeros(N)}
    out, damped = safety.limit(frame, last, LIM, DT)
    finite = all(np.isfinite(v).all() for v in frame.values())
    assert damped == (not finite)
    if damped:  # non-finite anywhere: a damping frame, nothing of the input
        assert np.all(out["kp"] == 0) and np.all(out["kd"] == safety.DAMPING_KD)
        return
    assert np.all(out["q"] >= LIM.q_lo - 1e-12) and np.all(out["q"] <= LIM.q_hi + 1e-12)
    assert np.all(np.abs(out["q"] - last) <= LIM.max_step(DT) + 1e-12)
    kd_max = np.where(out["kp"] == 0, np.maximum(LIM.kd_max, safety.DAMPING_KD), LIM.kd_max)  # damping: up to 8
    assert np.all((0 <= out["kp"]) & (out["kp"] <= LIM.kp_max)) and np.all((0 <= out["kd"]) & (out["kd"] <= kd_max))
    assert np.all(out["tau"] == 0) and np.all(out["dq"] == 0)


def test_a_damping_frame_leaves_with_its_damping():
    """kd DAMPING_KD on every motor, though the gains' bound (1.5 x the contract's kd) is lower: before, the
    bound cut a damping frame's kd to 1.5 x kd (3 N m s/rad on the legs at the hold gains, not 8)."""
    small = safety.Limits.from_model(MODEL, 0.05, 50.0, 1.5 * KP, np.full(N, 3.0))
    out, damped = safety.limit(safety.damping(), None, small, DT)
    assert not damped and np.all(out["kp"] == 0) and np.all(out["kd"] == safety.DAMPING_KD)
    stiff = dict(safety.damping(), kp=np.full(N, 50.0))  # holding a pose: the bound applies
    assert np.all(safety.limit(stiff, None, small, DT)[0]["kd"] == 3.0)


def test_the_left_knee_target_that_reached_a_real_g1():
    """holosoma's incident: a left-knee target of -3.94 rad against a range of [-0.087, 2.88]."""
    knee = G1_MOTORS.index("left_knee_joint")
    q = np.zeros(N)
    q[knee] = -3.94
    out, _ = safety.limit({"q": q, "dq": q * 0, "kp": KP, "kd": KD, "tau": q * 0}, None, LIM, DT)
    lo = MODEL.jnt_range[MODEL.joint("left_knee_joint").id][0]
    assert out["q"][knee] == pytest.approx(lo + 0.05)


def test_lowstate_values_are_the_simulators(monkeypatch):
    """One observation implementation: the values a LowState gives the builder (gyro, gravity from the
    quaternion, joints by motor index) are G1Env.sense's for the same state (the emulator's gyro noise off)."""
    from cmr_deploy.core import contract as C
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.real.dds import wire
    from cmr_deploy.real.emulator import robot as emulator_module
    from cmr_deploy.real.emulator.config import EmulatorConfig
    from cmr_deploy.real.emulator.robot import Emulator
    from cmr_deploy.real.runtime.state import StateSource
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    monkeypatch.setattr(emulator_module, "GYRO_NOISE", 0.0)
    emu = Emulator(EmulatorConfig(band_s=0.0))
    c = wire.new_cmd()
    c["mode_machine"] = 5
    c["motor_cmd"]["mode"][:N], c["motor_cmd"]["kp"][:N], c["motor_cmd"]["kd"][:N] = 1, 40.0, 2.0
    emu.accept(wire.sign(c))
    for _ in range(200):  # falling and flailing: every joint and the base moving
        rec = emu.step()
    contract = OnnxPolicy(ROOT / "export" / "cmr_g1_29dof.onnx").contract
    env = G1Env(contract, make_terrain("flat"))
    d = env.data
    d.qpos[env.robot.qpos_idx] = emu.data.qpos[emu.qadr]
    d.qvel[env.robot.dof_idx] = emu.data.qvel[emu.dadr]
    d.qpos[env.qadr : env.qadr + 7] = emu.data.qpos[emu.env.qadr : emu.env.qadr + 7]
    d.qvel[env.vadr : env.vadr + 6] = emu.data.qvel[emu.env.vadr : emu.env.vadr + 6]
    env._gather(0)
    cmd = np.array([0.3, 0.1, -0.2])
    sim = env.sense(cmd[None])
    robot = StateSource(contract, "flat", 0.78).values(rec, cmd, env.last_action[0], None)
    for k in ("base_ang_vel", "projected_gravity", "dof_pos", "dof_vel", "command"):
        np.testing.assert_allclose(robot[k], sim[k], atol=2e-6, err_msg=k)  # float32 on the wire
    assert C.from_dict(contract.to_dict()).obs_dim == contract.obs_dim


def test_the_height_map_topic_gives_the_simulators_height_map():
    """The emulator's rt/heightmap, through its wire bytes and StateSource, is the height_map term G1Env
    computes (noise-free) for the same pose on the same terrain."""
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.real.dds import wire
    from cmr_deploy.real.emulator.config import EmulatorConfig
    from cmr_deploy.real.emulator.robot import Emulator
    from cmr_deploy.real.runtime.state import StateSource
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    emu = Emulator(EmulatorConfig(terrain="uneven", difficulty=0.8, seed=3, band_s=0.0))
    emu.data.qpos[emu.env.qadr : emu.env.qadr + 7] = [1.3, -0.7, 0.9, np.cos(0.4), 0.0, 0.0, np.sin(0.4)]  # yaw 0.8
    emu.step()
    msg = wire.HEIGHT_MAP_LAYOUT.from_cdr(wire.HEIGHT_MAP_LAYOUT.to_cdr(emu.height_map()))
    contract = OnnxPolicy(ROOT / "export" / "cmr_g1_29dof.onnx").contract
    src = StateSource(contract, "topic", 0.78)
    assert src.take_map(msg) is None
    env = G1Env(contract, make_terrain("uneven", 0.8, 3))
    env.data.qpos[env.qadr : env.qadr + 7] = emu.data.qpos[emu.env.qadr : emu.env.qadr + 7]
    env._gather(0)
    sim = env.perceive(env.sense(np.zeros((1, 3))), None)["height_map"]
    assert np.ptp(sim) > 0.05  # uneven ground under the grid
    np.testing.assert_allclose(src.map, sim, atol=2e-6)  # float32 on the wire
    wrong = wire.HeightMapMsg(msg.tick, 0.05, msg.heights)
    assert "the contract's is 15 x 15, 0.1 m" in src.take_map(wrong)
    bad = bytearray(wire.HEIGHT_MAP_LAYOUT.to_cdr(msg))
    bad[-4:] = np.float32(np.nan).tobytes()
    with pytest.raises(CmrError, match="not finite"):
        wire.HEIGHT_MAP_LAYOUT.from_cdr(bytes(bad))
    with pytest.raises(CmrError, match="for a 15 x 15 grid"):
        wire.HEIGHT_MAP_LAYOUT.from_cdr(bytes(bad[:-8]))


BAD_SCRIPTS = [
    ('[{"t": 0, "vx": "a"}]', "vx must be a finite number"),
    ('[{"vx": 0.3}]', "needs a number t"),
    ("{}", "non-empty list"),
    ('[{"t": 0, "speed": 1}]', "unknown key 'speed'"),
    ("[", "not valid JSON"),
]


@pytest.mark.parametrize("text, needle", BAD_SCRIPTS)
def test_bad_command_scripts_are_one_line(tmp_path, text, needle):
    from cmr_deploy.real.runtime.commands import load_script

    p = tmp_path / "c.json"
    p.write_text(text)
    with pytest.raises(CmrError, match=needle):
        load_script(p)


def test_commands_are_clamped_smoothed_and_rate_limited():
    from cmr_deploy.policy.commands import CommandRanges
    from cmr_deploy.real.runtime.commands import CommandInput

    ci = CommandInput(CommandRanges(vx=(-0.5, 1.0), vy=(-0.3, 0.3), yaw=(-0.5, 0.5)), 0.02)
    sticks = {"ly": 1.0, "lx": -1.0, "rx": 0.02, "ry": 0.0, "l2": 0.0, "buttons": 0}
    c = [ci.update(0.02 * k, sticks).copy() for k in range(200)]
    assert np.all(np.abs(np.diff(np.array(c), axis=0)) <= np.array([1.0, 1.0, 2.0]) * 0.02 + 1e-12)  # rate limit
    assert c[-1] == pytest.approx([1.0, 0.3, 0.0], abs=1e-3)  # full stick -> the range's bound; rx in the deadzone
