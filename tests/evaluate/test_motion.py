"""Motion-tracking policies (issue #60): holosoma's PPO dancing policy (../shared/motion, the
holosoma-inference 0.1.3 wheel's) read from its own metadata, its clip found in the model, played in the
simulator; what a clip's run does not take refused in one line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support import SHARED, need
from support.helpers import assert_refused, invoke

from cmr_deploy.core.errors import CmrError
from cmr_deploy.policy.motion import quat_matrix, ref_ori_b, rot6, rot_z

DANCE = SHARED / "motion" / "ppo_g1_29dof_dancing.onnx"


@pytest.fixture(scope="module")
def dance():
    need(DANCE.is_file(), "../shared/motion/ppo_g1_29dof_dancing.onnx is absent")
    from cmr_deploy.policy.onnx import OnnxPolicy

    return OnnxPolicy(DANCE)


def test_the_dance_reads_from_its_own_metadata(dance):
    """holosoma's terms in its concatenation order (sorted by name), 154 wide, the per-joint action scale
    0.25 effort / kp (no action_scale in the metadata: the rule is recorded), 200 Hz physics, decimation 4."""
    c = dance.contract
    assert dance.framework == "Holosoma WBT" and c.obs_dim == 154
    assert [t.name for t in c.terms] == ["last_action", "base_ang_vel", "dof_pos", "dof_vel", "motion_command",
                                         "motion_ref_ori_b"]
    assert c.term_slices()["motion_ref_ori_b"] == (148, 154) and c.term_slices()["motion_command"] == (90, 148)
    knee = c.joint_names.index("left_knee_joint")
    assert c.action_scale[knee] == pytest.approx(0.25 * 139.0 / c.kp[knee])
    assert "effort / kp" in c.motion.action_scale_rule
    assert (c.sim_dt, c.decimation, c.action_clip, c.motion.anchor_body) == (0.005, 4, 100.0, "torso_link")
    assert c.default_pos[knee] == pytest.approx(0.669)


def test_the_clip_is_the_models_and_its_frames_are_counted(dance):
    """The model clamps its clock: 6574 frames (0 ... 6573), the reference changing up to the last."""
    from cmr_deploy.policy.motion import Clip

    clip = Clip(dance.session, dance.contract, "dance")
    assert clip.frames == 6574
    obs = np.zeros(154, np.float32)
    last, before = clip.step(obs, 6573)[1], clip.step(obs, 6572)[1]
    assert np.array_equal(clip.step(obs, 9000)[1]["joint_pos"], last["joint_pos"])
    assert not np.array_equal(before["joint_pos"], last["joint_pos"])


@settings(max_examples=50, deadline=None)
@given(robot_yaw=st.floats(-math.pi, math.pi), ref_yaw=st.floats(-math.pi, math.pi), tilt=st.floats(-0.5, 0.5))
def test_the_reference_seen_from_a_robot_on_it_is_the_identity(robot_yaw, ref_yaw, tilt):
    """A robot whose anchor is the re-headed reference (started at robot_yaw, the clip at ref_yaw) sees
    rot6(I) = [1, 0, 1, 0, 0, 0] row by row ([R00, R01, R10, R11, R20, R21] = [1, 0, 0, 1, 0, 0])."""
    lean = quat_matrix(np.array([math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0]), "wxyz")
    R_ref = rot_z(ref_yaw) @ lean
    R_robot = rot_z(robot_yaw - ref_yaw) @ R_ref
    np.testing.assert_allclose(ref_ori_b(R_robot, R_ref, robot_yaw - ref_yaw), [1, 0, 0, 1, 0, 0], atol=1e-12)
    assert rot6(np.eye(3)).tolist() == [1, 0, 0, 1, 0, 0]
    np.testing.assert_allclose(quat_matrix(np.array([0.0, 0.0, math.sin(0.3), math.cos(0.3)]), "xyzw"), rot_z(0.6),
                               atol=1e-12)


def test_the_torso_the_robot_computes_is_the_models(dance):
    """anchor_rotation (the pelvis IMU's rotation and the waist joints, as the robot has them) equals MuJoCo's
    own torso_link frame in the robot file, at random poses; an anchor the robot cannot compute is refused."""
    import mujoco

    from cmr_deploy.policy.motion import WAIST, anchor_rotation
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    c = dance.contract
    env = G1Env(c, make_terrain("flat", 0.0, seed=0))
    m, d = env.model, env.data
    torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
    rng = np.random.default_rng(3)
    for _ in range(20):
        env.reset(0, heading=float(rng.uniform(-3, 3)), joint_offsets=rng.uniform(-0.5, 0.5, env.n_joints))
        d.qpos[3:7] = rng.normal(size=4)  # any pelvis attitude (normalised below)
        d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
        mujoco.mj_kinematics(m, d)
        waist = [d.qpos[m.jnt_qposadr[m.joint(j).id]] for j in WAIST]
        R = anchor_rotation("torso_link", d.xmat[m.body("pelvis").id].reshape(3, 3), np.array(waist))
        assert np.abs(R - d.xmat[torso].reshape(3, 3)).max() < 1e-9
    with pytest.raises(CmrError, match="expected pelvis or torso_link"):
        anchor_rotation("left_hand", np.eye(3), None)


def test_a_motion_output_of_the_wrong_width_is_refused(dance):
    """A 154-wide policy whose reference joints are 28 wide (one joint short): one line, before any run."""
    ins = {"obs": [1, 154], "time_step": [1, 1]}
    outs = {"actions": [1, 29], "joint_pos": [1, 28], "joint_vel": [1, 29], "ref_pos_xyz": [1, 3],
            "ref_quat_xyzw": [1, 4]}
    with pytest.raises(CmrError, match="motion output 'joint_pos' has width 28, expected 29"):
        dance.contract.validate_io(ins, outs)
    with pytest.raises(CmrError, match="motion time input 'time_step' not in model inputs"):
        dance.contract.validate_io({"obs": [1, 154]}, outs)


def test_a_short_play_of_the_clip_stands_and_tracks(dance):
    """3 s of the clip after the hold, one episode: completed, the joints nearer the clip than the clip is to
    the default pose, every metric a number (MPJPE None with its reason: no body but the anchor)."""
    from cmr_deploy.evaluate.motion import ClipRun, play

    r = play(dance, ClipRun(episodes=1, seed=3, seconds=3.0))
    e = r["episodes"][0]
    assert r["frames"] == 150 and e["completed"] and e["success"]
    assert e["joint_pos_error_rad"] < 0.2 and e["anchor_height_error_m"]["max"] < 0.25
    assert e["mpjpe_m"] is None and e["mpjpe_m_null_reason"]


def test_cmr_sim2sim_plays_the_clip_and_refuses_what_it_does_not_take(dance, tmp_path):
    from cmr_deploy.cli.sim2sim import main

    out = tmp_path / "m.json"
    r = invoke(main, ["--policy", DANCE, "--episodes", 1, "--duration", 1, "--metrics-out", out])
    assert r.exit_code == 0, r.output
    assert "success 1 of 1" in r.output and out.is_file()
    two = ["--terrain", "flat", "--terrain", "uneven"]
    assert_refused(invoke(main, ["--policy", DANCE, *two]), "a second --terrain", "motion-tracking")
    assert_refused(invoke(main, ["--policy", DANCE, "--noise-case", "II", "--noise-case", "III"]), "--noise-case")
    assert_refused(invoke(main, ["--policy", DANCE, "--probe"]), "--probe")


def test_a_clip_plays_under_noise_pushes_and_on_rough_ground(dance):
    """The noise case reaches what the policy observes (its observation differs from the exact run's on
    the same seed), pushes move the robot, the terrain is the one asked; the run records all three."""
    from cmr_deploy.evaluate.motion import ClipRun, play
    from cmr_deploy.sim.noise import NoiseConfig
    from cmr_deploy.sim.perturb import Perturbation

    base = dict(episodes=1, seed=21, seconds=2.0)
    exact = play(dance, ClipRun(**base))
    noisy = play(dance, ClipRun(**base, noise=NoiseConfig.from_case("V")))
    pushed = play(dance, ClipRun(**base, perturb=Perturbation(push_mps=1.0, push_interval_s=1.0)))
    rough = play(dance, ClipRun(**base, terrain="uneven", difficulty=1.0))
    key = lambda r: r["episodes"][0]["joint_pos_error_rad"]  # noqa: E731
    assert key(noisy) != key(exact) and key(pushed) != key(exact) and key(rough) != key(exact)
    drift = lambda r: r["episodes"][0]["anchor_xy_error_m"]["mean"]  # noqa: E731
    assert drift(pushed) > drift(exact)
    assert noisy["noise"]["case"] == "V" and pushed["perturb"]["push_mps"] == 1.0
    assert rough["terrain"] == {"name": "uneven", "difficulty": 1.0}


def test_the_robot_observes_the_clip_as_the_simulator_does(dance):
    """cmr-deploy's clip (`fsm.clip.ClipSource`) takes the motion terms from a LowState (the pelvis IMU's
    quaternion, the waist motors' q) equal to the simulator's (`Playback.terms` of MuJoCo's own torso
    frame) at random poses; its first pose is the clip's frame 0; past the clip's end it asks for the last
    frame. A policy without a [motion] table reading a clip's term is refused in one line."""
    import dataclasses

    import mujoco

    from cmr_deploy.core.g1 import MOTOR_INDEX
    from cmr_deploy.policy.motion import Playback
    from cmr_deploy.real.dds import wire
    from cmr_deploy.real.runtime.fsm.clip import ClipSource
    from cmr_deploy.real.runtime.state import check_sources
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    c = dance.contract
    check_sources(c, None)
    with pytest.raises(CmrError, match="contract term 'motion_command': no source on the robot"):
        check_sources(dataclasses.replace(c, motion=None), None)
    src = ClipSource(dance.session, c, "dance", 1.0, 0.2)  # 1 s of the clip (50 frames), 0.2 s at frame 0
    assert (src.frames, src.hold) == (50, 10)
    np.testing.assert_array_equal(src.first_pose(np.zeros(29))[[MOTOR_INDEX[j] for j in c.action_joints]],
                                  src.play.ref0["joint_pos"])
    env = G1Env(c, make_terrain("flat", 0.0, seed=0))
    m, d = env.model, env.data
    rng = np.random.default_rng(5)
    sim = Playback(src.clip, 50, 10)
    for _ in range(5):
        env.reset(0, heading=float(rng.uniform(-3, 3)), joint_offsets=rng.uniform(-0.5, 0.5, env.n_joints))
        mujoco.mj_kinematics(m, d)
        rec = wire.new_state()
        rec["imu_state"]["quaternion"] = d.qpos[3:7]
        for j in c.joint_names:
            rec["motor_state"]["q"][MOTOR_INDEX[j]] = d.qpos[m.jnt_qposadr[m.joint(j).id]]
        got = src.terms(rec)
        want = sim.terms(d.xmat[m.body("torso_link").id].reshape(3, 3))
        for name in want:
            np.testing.assert_allclose(got[name], want[name], atol=2e-6)  # the LowState's float32
        obs = np.zeros(c.obs_dim, np.float32)
        src.act(obs), sim.act(obs)
    while not src.done:
        src.act(np.zeros(c.obs_dim, np.float32))
    assert src.frame == 49
    src.act(np.zeros(c.obs_dim, np.float32))
    assert src.frame == 49 and src.done


@pytest.mark.slow  # the whole clip (131.5 s) eight times, ~15 s
def test_the_dance_completes_its_clip(dance):
    """Issue #60's bar: the whole clip on flat ground without noise, at least 7 of 8 episodes successful
    (seeds 0-7, cmr-sim2sim's default; experiments/motion_tracking measured seeds 601-608)."""
    from cmr_deploy.evaluate.motion import ClipRun, play

    r = play(dance, ClipRun(episodes=8, seed=0))
    assert r["frames"] == 6574 and r["summary"]["success"] >= 7, r["summary"]


def test_a_recorded_clip_holds_the_robot_and_its_reference_beside_it(dance, tmp_path):
    """cmr-sim2sim --rrd on a clip: each episode's robot bodies and its reference's, a pose per policy step,
    read back with Rerun's reader; the reference robot's anchor is the re-headed clip's, REFERENCE_BESIDE
    m to the left of the robot's start, at the clip's joints (the robot file's kinematics placing it)."""
    import collections

    import mujoco
    from rerun.chunk import RrdReader

    from cmr_deploy.cli.sim2sim import main
    from cmr_deploy.evaluate import motion
    from cmr_deploy.evaluate.record_clip import REFERENCE_BESIDE, ClipTrace
    from cmr_deploy.policy.motion import rot_z

    out = tmp_path / "clip.rrd"
    r = invoke(main, ["--policy", DANCE, "--episodes", 2, "--duration", 1, "--rrd", out])
    assert r.exit_code == 0, r.output
    rows = collections.Counter()
    for c in RrdReader(str(out)).store().stream():
        if not c.is_static:
            rows[c.entity_path] += c.num_rows
    for ep in ("000", "001"):
        for sub in ("bodies/torso_link", "reference/bodies/torso_link", "metrics/tracking_error"):
            assert rows[f"/episodes/{ep}/{sub}"] == 150, (ep, sub)  # 2 s hold + 1 s of clip at 50 Hz
    run = motion.ClipRun(episodes=1, seed=4, seconds=0.2)
    env, clip, ids, _ = motion.setup(dance, run)
    env.reset(0)
    trace = ClipTrace(env, ids[0])
    _, ref = clip.step(np.zeros(dance.contract.obs_dim, np.float32), 1200)
    head, p_rob0 = rot_z(0.7), np.array([0.3, -0.2, 1.05])
    trace.step(ref, head, p_rob0, ref["anchor_pos"])  # the clip's frame 1200, started where the robot is
    g, torso = trace.ghost, ids[0]
    assert np.allclose(g.xmat[torso].reshape(3, 3), head @ ref["anchor_rot"], atol=1e-9)
    assert np.allclose(g.xpos[torso], p_rob0 + head @ [0.0, REFERENCE_BESIDE, 0.0], atol=1e-9)
    adr = [env.model.jnt_qposadr[env.model.joint(j).id] for j in dance.contract.action_joints]
    assert np.allclose(g.qpos[adr], ref["joint_pos"]) and mujoco.mj_name2id(env.model, 1, "torso_link") == torso
