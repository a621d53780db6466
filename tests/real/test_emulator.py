"""The emulator's own conformance, against computations in the test: commands it must drop change nothing,
the torque it applies is the PD law clamped to each actuator's effort (read from the model by joint name),
and the perturbation axes act as set (on the wire: tests/real/rehearsals/test_emulator_wire.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire
from cmr_deploy.real.emulator.config import EmulatorConfig
from cmr_deploy.real.emulator.robot import Emulator
from cmr_deploy.sim.perturb import Perturbation

N = len(G1_MOTORS)


def command(rng: np.random.Generator, mode_machine: int = 5, strong: bool = False) -> np.ndarray:
    """A signed LowCmd with every motor enabled, random targets and gains (`strong`: torques beyond the limits)."""
    c = wire.new_cmd()
    c["mode_machine"] = mode_machine
    mc = c["motor_cmd"]
    mc["mode"][:N] = 1
    mc["q"][:N] = rng.uniform(-0.5, 0.5, N)
    mc["dq"][:N] = rng.uniform(-1, 1, N)
    mc["kp"][:N] = rng.uniform(20, 400 if strong else 100, N)
    mc["kd"][:N] = rng.uniform(0.5, 5, N)
    mc["tau"][:N] = rng.uniform(-50 if strong else -2, 50 if strong else 2, N)
    return wire.sign(c)


def effort_limits(model: mujoco.MjModel) -> np.ndarray:
    """N m per motor: the force range of the actuator whose joint has the motor's name."""
    out = np.full(N, np.inf)
    for i, name in enumerate(G1_MOTORS):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        a = int(np.flatnonzero((model.actuator_trnid[:, 0] == j) & (model.actuator_trntype == 0))[0])
        if model.actuator_forcelimited[a]:
            out[i] = np.abs(model.actuator_forcerange[a]).min()
    return out


def joint_state(emu: Emulator) -> tuple[np.ndarray, np.ndarray]:
    """(q, dq) per motor, read from MuJoCo by joint name."""
    m, d = emu.env.model, emu.data
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in G1_MOTORS]
    return d.qpos[m.jnt_qposadr[ids]].copy(), d.qvel[m.jnt_dofadr[ids]].copy()


def test_a_bad_crc_or_another_mode_machine_changes_nothing():
    rng = np.random.default_rng(0)
    a, b = Emulator(EmulatorConfig()), Emulator(EmulatorConfig())
    bad = command(rng)
    bad["crc"] ^= 1
    foreign = command(rng, mode_machine=6)
    assert not a.accept(bad) and not a.accept(foreign)
    assert a.counts == {"cmd": 0, "crc_bad": 1, "foreign_mode_machine": 1, "overridden": 0}
    for _ in range(50):
        sa, sb = a.step(), b.step()
    assert wire.STATE_LAYOUT.to_cdr(sa) == wire.STATE_LAYOUT.to_cdr(sb)  # bit for bit as if nothing came
    assert np.all(sa["motor_state"]["mode"][:N] == 0) and np.all(sa["motor_state"]["tau_est"][:N] == 0)
    assert a.accept(command(rng))  # and a good one is taken
    for _ in range(10):
        sa, sb = a.step(), b.step()
    assert not np.array_equal(sa["motor_state"]["q"], sb["motor_state"]["q"])


@pytest.mark.parametrize("kp_scale, kd_scale", [(1.0, 1.0), (0.6, 1.3)])
def test_the_applied_torque_is_the_pd_law_clamped(kp_scale, kd_scale):
    """tau = tau_ff + kp_s kp (q_cmd - q) + kd_s kd (dq_cmd - dq), clamped to the effort limit, as LowState's
    tau_est reports it; a disabled motor (mode 0) gets none."""
    rng = np.random.default_rng(1)
    emu = Emulator(EmulatorConfig(perturb=Perturbation(kp_scale=kp_scale, kd_scale=kd_scale)))
    limit = effort_limits(emu.env.model)
    for k in range(3):
        c = command(rng, strong=k == 2)
        c["motor_cmd"]["mode"][3] = 0
        wire.sign(c)
        assert emu.accept(c)
        q, dq = joint_state(emu)
        mc = c["motor_cmd"]
        want = mc["tau"][:N] + kp_scale * mc["kp"][:N] * (mc["q"][:N] - q)
        want = np.clip(want + kd_scale * mc["kd"][:N] * (mc["dq"][:N] - dq), -limit, limit)
        want[3] = 0.0
        got = emu.step()["motor_state"]["tau_est"][:N]
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-4)
        if k == 2:
            assert np.any(np.abs(want) == limit), "the strong command reaches no limit: the clamp is untested"


def test_action_latency_and_the_imu_biases_as_set():
    rng = np.random.default_rng(2)
    p = Perturbation(action_latency_ms=20.0, gyro_bias_rad_s=0.2, orientation_bias_rad=0.1)
    emu = Emulator(EmulatorConfig(perturb=p))
    assert emu.accept(command(rng))
    modes = [int(emu.step()["motor_state"]["mode"][0]) for _ in range(15)]
    assert modes == [0] * 10 + [1] * 5  # the command in effect from the step that starts 20 ms after its receipt
    s = emu.step()
    qa, va = emu.env.qadr, emu.env.vadr
    true_q, rep_q = emu.data.qpos[qa + 3 : qa + 7], np.asarray(s["imu_state"]["quaternion"], float)
    err = np.zeros(3)
    mujoco.mju_subQuat(err, rep_q, true_q)
    assert np.linalg.norm(err) == pytest.approx(0.1, abs=1e-5)  # rad: the attitude error
    gyro = np.asarray(s["imu_state"]["gyroscope"], float) - emu.data.qvel[va + 3 : va + 6]
    assert np.linalg.norm(gyro) == pytest.approx(0.2, abs=1.5e-3)  # rad/s (the gyro's noise: 2e-4 std per axis)


def test_pushes_once_the_gantry_lets_go():
    """push_mps every push_interval_s (the first at a drawn phase), none while the gantry holds."""
    emu = Emulator(EmulatorConfig(band_s=0.1, perturb=Perturbation(push_mps=3.0, push_interval_s=0.2)))
    assert emu.accept(command(np.random.default_rng(3)))
    va = emu.env.vadr
    jumps = []
    for _ in range(600):  # 1.2 s: the gantry lets go at 0.1 s (step 50), then a push every 0.2 s (100 steps)
        v0 = emu.data.qvel[va : va + 2].copy()
        emu.step()
        jumps.append(np.linalg.norm(emu.data.qvel[va : va + 2] - v0))  # m/s, planar, in one 2 ms step
    pushes = np.flatnonzero(np.abs(np.array(jumps) - 3.0) < 0.3)
    assert 4 <= len(pushes) <= 6 and pushes[0] >= 50, pushes
    assert np.all(np.diff(pushes) == 100), pushes


def test_the_gantry_keys_raise_lower_let_go_and_take_again():
    """The window's gantry keys as it passes them (`Gantry.key`): 8 raises the hold by GANTRY_STEP_M (the
    band's lift force by BAND_K x the step), 7 lowers it, 9 lets the robot go (no force) and takes it again;
    the truth records the lift while it holds, None once free; other keys are not the gantry's."""
    from cmr_deploy.real.emulator.gantry import BAND_K, GANTRY_STEP_M, LOWER, RAISE, RELEASE

    emu = Emulator(EmulatorConfig(band_s=30.0))
    assert emu.accept(command(np.random.default_rng(4)))
    g, force = emu.gantry, emu.data.xfrc_applied[emu.pelvis]
    for _ in range(50):
        emu.step()
    fz = force[2]
    assert g.key(RAISE, emu.t) and g.lift == pytest.approx(GANTRY_STEP_M) and g.mode == "hold"
    emu.step()
    assert force[2] - fz == pytest.approx(BAND_K * GANTRY_STEP_M, abs=15.0)  # N: the spring's new rest, 5 cm up
    assert g.key(LOWER, emu.t) and g.key(LOWER, emu.t) and g.lift == pytest.approx(-GANTRY_STEP_M)
    assert g.key(RELEASE, emu.t) and g.mode == "free"
    for _ in range(10):
        emu.step()
    assert not force.any() and emu.truth["gantry"][-1] is None
    assert g.key(RELEASE, emu.t) and g.mode == "hold"
    for _ in range(10):
        emu.step()
    assert force.any() and emu.truth["gantry"][-1] == pytest.approx(-GANTRY_STEP_M)
    assert not g.key(83, emu.t) and g.mode == "hold"  # S: the remote's start, not the gantry's


def test_the_absolute_joint_axes_reach_the_emulated_motors():
    emu = Emulator(EmulatorConfig(perturb=Perturbation(joint_damping=0.7, joint_frictionloss=0.3)))
    m = emu.env.model
    for name in G1_MOTORS:
        d = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]
        assert (m.dof_damping[d], m.dof_frictionloss[d]) == pytest.approx((0.7, 0.3))


def test_the_fault_registry_is_what_the_help_and_the_docs_list():
    """Issue #61: one registry of the emulator's faults; cmr-robot-sim's --fault help and docs/robot.md's list
    are made from it, and a health kind without VALUE takes the registry's default."""
    from pathlib import Path

    from cmr_deploy.real.emulator import faults

    docs = (Path(__file__).resolve().parents[2] / "docs" / "robot.md").read_text()
    assert faults.listing() in docs.replace("\n", " ")
    help_text = faults.help_text()
    assert all(k in help_text for k in faults.FAULTS)
    assert faults.Fault.parse("tilt@1").amount() == 1.5 and faults.Fault.parse("hot@0:90").amount() == 90
    assert faults.Fault.parse("stop@2").health is False and faults.Fault.parse("spin@0").health is True
