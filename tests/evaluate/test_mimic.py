"""unitree_rl_lab's mimic policies (issue #60, item 1): a plain ONNX, its deploy.yaml, the clip from a
motion CSV (tests/support/onnx_models.mimic_policy builds all three as unitree_rl_lab keeps them): the
contract, the CSV sampled as State_Mimic samples it, the clip played, and the bad inputs in one line."""

from __future__ import annotations

import numpy as np
import pytest
from support.helpers import assert_refused, invoke
from support.onnx_models import ISAAC_ORDER, mimic_policy

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS


@pytest.fixture(scope="module")
def mimic(tmp_path_factory):
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy

    onnx_file, yaml_file, csv = mimic_policy(tmp_path_factory.mktemp("mimic"))
    return OnnxPolicy(onnx_file, read_contract_file(yaml_file)), yaml_file, csv


def test_the_deploy_yaml_reads_as_a_clip_from_a_file(mimic):
    """The terms in the file's order (motion_command 58, motion_anchor_ori_b 6, then the proprioception:
    154), the joints by joint_ids_map in the policy's order, the clip's source a motion file, torso_link."""
    policy, _, _ = mimic
    c = policy.contract
    assert [t.name for t in c.terms] == ["motion_command", "motion_ref_ori_b", "base_ang_vel", "dof_pos", "dof_vel",
                                         "last_action"]
    assert c.obs_dim == 154 and c.joint_names == ISAAC_ORDER
    assert (c.motion.source, c.motion.anchor_body, c.control_dt) == ("file", "torso_link", 0.02)


def test_the_csv_is_sampled_at_the_control_period_as_state_mimic_samples_it(mimic, tmp_path):
    """3 s at 60 fps -> 151 frames at 50 Hz; each frame's joints the CSV's rows linearly interpolated at
    t = k dt, reordered by name into the policy's order; velocities forward differences; the anchor of an
    upright root with a yawed waist is that yaw; past the clip's end, its last frame."""
    from cmr_deploy.policy.motion_file import FileClip

    policy, _, csv = mimic
    c = policy.contract
    rows = np.loadtxt(csv, delimiter=",")
    rows[:, 7 + G1_MOTORS.index("waist_yaw_joint")] = 0.3
    yawed = tmp_path / "yawed.csv"
    np.savetxt(yawed, rows, delimiter=",")
    clip = FileClip(policy.session, c, yawed, 60.0)
    assert clip.frames == 151
    j = c.action_joints.index("left_shoulder_roll_joint")
    col = 7 + G1_MOTORS.index("left_shoulder_roll_joint")
    obs = np.zeros(c.obs_dim, np.float32)
    for k in (0, 1, 37, 150):
        u = k * 0.02 * 60
        i = min(int(u), len(rows) - 2)
        want = rows[i, col] + (u - i) * (rows[i + 1, col] - rows[i, col])
        _, ref = clip.step(obs, k)
        assert ref["joint_pos"][j] == pytest.approx(want, abs=1e-9)
    _, ref = clip.step(obs, 37)
    u = 37 * 0.02 * 60
    v = (rows[1:, col] - rows[:-1, col]) * 60
    assert ref["joint_vel"][j] == pytest.approx(v[int(u)] + (u - int(u)) * (v[int(u) + 1] - v[int(u)]), abs=1e-6)
    assert np.degrees(np.arctan2(ref["anchor_rot"][1, 0], ref["anchor_rot"][0, 0])) == pytest.approx(np.degrees(0.3))
    assert np.array_equal(clip.step(obs, 500)[1]["joint_pos"], clip.step(obs, 150)[1]["joint_pos"])


def test_the_clip_plays_and_bad_motion_files_are_one_line(mimic, tmp_path):
    """cmr-sim2sim plays the clip (the policy commands its joints: it stands and tracks); a CSV of the wrong
    width, one without its rate, a missing --motion, and --motion for a policy that holds its own clip (a
    BeyondMimic export) or for a walker are each refused in one line."""
    from support import ROOT
    from support.onnx_models import beyondmimic_policy

    from cmr_deploy.cli.sim2sim import main
    from cmr_deploy.evaluate.motion import ClipRun, play

    policy, yaml_file, csv = mimic
    r = play(policy, ClipRun(episodes=2, seed=70, seconds=2.0, motion=csv, motion_fps=60.0))
    assert r["summary"]["completed"] == 2 and r["summary"]["joint_pos_error_rad"]["mean"] < 0.05
    base = ["--policy", policy.path, "--contract", yaml_file, "--duration", 1]
    narrow = tmp_path / "narrow.csv"
    np.savetxt(narrow, np.loadtxt(csv, delimiter=",")[:, :30], delimiter=",")
    assert_refused(invoke(main, [*base, "--motion", narrow, "--motion-fps", 60]), "30 columns, expected 36")
    assert_refused(invoke(main, [*base, "--motion", csv]), "--motion-fps")
    assert_refused(invoke(main, base), "give --motion")
    bm = beyondmimic_policy(tmp_path / "bm.onnx")
    assert_refused(invoke(main, ["--policy", bm, "--motion", csv, "--motion-fps", 60]), "holds its own clip")
    walker = ROOT / "export" / "cmr_g1_29dof.onnx"
    assert_refused(invoke(main, ["--policy", walker, "--motion", csv, "--duration", 1]), "not a motion-tracking")
    with pytest.raises(CmrError, match="non-finite"):
        bad = tmp_path / "nan.csv"
        rows = np.loadtxt(csv, delimiter=",")
        rows[3, 9] = np.nan
        np.savetxt(bad, rows, delimiter=",")
        from cmr_deploy.policy.motion_file import read_csv

        read_csv(bad, 60.0)


def test_beyondmimics_npz_gives_the_csvs_clip_and_its_bad_forms_are_one_line(mimic, tmp_path):
    """The same clip as BeyondMimic's npz (its fps, the policy's joint order, the root as body 0 in w x y z,
    its own velocities): the same frames, joints, velocities and anchor as from the CSV; an npz without a
    key, with another number of joints, or beside a --motion-fps it contradicts: one line each."""
    from cmr_deploy.policy.motion_file import FileClip

    policy, _, csv = mimic
    c = policy.contract
    rows = np.loadtxt(csv, delimiter=",")
    sdk = [G1_MOTORS.index(j) for j in c.action_joints]
    q = rows[:, 7:][:, sdk]
    dq = np.diff(q, axis=0, append=q[-1:]) * 60.0
    dq[-1] = dq[-2]
    bodies = np.zeros((len(rows), 3, 3))
    bodies[:, 0] = rows[:, :3]
    quats = np.zeros((len(rows), 3, 4))
    quats[:, :, 0] = 1.0
    quats[:, 0] = rows[:, [6, 3, 4, 5]]  # x y z w -> w x y z
    npz = tmp_path / "clip.npz"
    np.savez(npz, fps=np.array([60.0]), joint_pos=q, joint_vel=dq, body_pos_w=bodies, body_quat_w=quats)
    a, b = FileClip(policy.session, c, csv, 60.0), FileClip(policy.session, c, npz, None)
    obs = np.zeros(c.obs_dim, np.float32)
    assert a.frames == b.frames == 151
    for k in (0, 40, 150):
        ra, rb = a.step(obs, k)[1], b.step(obs, k)[1]
        for key in ("joint_pos", "joint_vel", "anchor_pos", "anchor_rot"):
            np.testing.assert_allclose(ra[key], rb[key], atol=1e-9)
    np.savez(tmp_path / "nofps.npz", joint_pos=q, joint_vel=dq, body_pos_w=bodies, body_quat_w=quats)
    with pytest.raises(CmrError, match="without 'fps'"):
        FileClip(policy.session, c, tmp_path / "nofps.npz", None)
    np.savez(tmp_path / "narrow.npz", fps=60.0, joint_pos=q[:, :20], joint_vel=dq[:, :20], body_pos_w=bodies,
             body_quat_w=quats)
    with pytest.raises(CmrError, match=r"expected \[frames, 29\]"):
        FileClip(policy.session, c, tmp_path / "narrow.npz", None)
    with pytest.raises(CmrError, match="the npz says its rate is 60"):
        FileClip(policy.session, c, npz, 30.0)


@pytest.mark.parametrize("layout", ["joints", "qpos"])
def test_an_npz_that_names_its_joints_and_bodies_binds_them_by_name(mimic, tmp_path, layout):
    """An npz naming its joints and bodies, its joints in an order of their own (reversed here): bound by
    name to the policy's, the anchor from the file's own torso_link rows. `qpos`: holosoma's layout (its
    convert_data_format_mj.py, read by its MotionLoader): joint_pos and joint_vel MuJoCo's qpos and qvel,
    the free joint first (position, w x y z; 6 velocities), body_names every body with `world` first."""
    from cmr_deploy.policy.motion_file import FileClip

    policy, _, csv = mimic
    c = policy.contract
    rows = np.loadtxt(csv, delimiter=",")
    order = list(range(len(G1_MOTORS)))[::-1]
    q = rows[:, 7:][:, order]  # the SDK's joints, reversed and named
    dq = np.gradient(q, 1 / 60.0, axis=0)
    names = ["pelvis", "torso_link"]
    pos = np.stack([rows[:, :3], rows[:, :3] + [0.0, 0.0, 0.05]], axis=1)
    yaw = 0.3
    quat = np.zeros((len(rows), 2, 4))
    quat[:, 0] = rows[:, [6, 3, 4, 5]]
    quat[:, 1] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]  # the torso yawed 0.3 rad
    if layout == "qpos":
        q = np.concatenate([rows[:, :3], quat[:, 0], q], axis=1)
        dq = np.concatenate([np.full((len(rows), 6), 9.0), dq], axis=1)  # root velocities: not the joints'
        names = ["world", *names]
        pos = np.concatenate([np.zeros((len(rows), 1, 3)), pos], axis=1)
        quat = np.concatenate([np.tile([1.0, 0.0, 0.0, 0.0], (len(rows), 1, 1)), quat], axis=1)
    npz = tmp_path / "named.npz"
    np.savez(npz, fps=np.array([60.0]), joint_pos=q, joint_vel=dq, body_pos_w=pos, body_quat_w=quat,
             joint_names=np.array([G1_MOTORS[i] for i in order]), body_names=np.array(names))
    a, b = FileClip(policy.session, c, csv, 60.0), FileClip(policy.session, c, npz, None)
    obs = np.zeros(c.obs_dim, np.float32)
    ra, rb = a.step(obs, 40)[1], b.step(obs, 40)[1]
    np.testing.assert_allclose(ra["joint_pos"], rb["joint_pos"], atol=1e-12)
    assert np.abs(rb["joint_vel"]).max() < 9.0  # the joints' own velocities, none of the root's
    assert np.arctan2(rb["anchor_rot"][1, 0], rb["anchor_rot"][0, 0]) == pytest.approx(yaw)
    assert rb["anchor_pos"][2] == pytest.approx(ra["anchor_pos"][2] + 0.05)
    assert c.action_joints != list(G1_MOTORS)  # the binding by name did something
