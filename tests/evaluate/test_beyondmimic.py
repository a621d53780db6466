"""BeyondMimic's exported format (issue #60, item 1): policies built here as whole_body_tracking's exporter
writes them (tests/support/onnx_models.beyondmimic_policy: 3-decimal CSV metadata in Isaac Lab's joint
order, the clip in the model with a row per tracked body), read from their own metadata, played in the
simulator with MPJPE, and their bad inputs refused in one line."""

from __future__ import annotations

import numpy as np
import pytest
from support.helpers import assert_refused, invoke
from support.onnx_models import ISAAC_ORDER, TRACKED, beyondmimic_policy

from cmr_deploy.core.errors import CmrError


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("bm")
    return {"154": beyondmimic_policy(d / "bm154.onnx"), "zero": beyondmimic_policy(d / "zero.onnx", tracks=False),
            "160": beyondmimic_policy(d / "bm160.onnx", state_estimation=True)}


def test_both_widths_read_from_their_own_metadata(files):
    """The terms in their declared order (the 160's two state-estimation terms at 58 and 67), the joints in
    the metadata's Isaac Lab order, its 3-decimal gains and scales, the anchor's row among the bodies."""
    from cmr_deploy.policy.onnx import OnnxPolicy

    p154, p160 = OnnxPolicy(files["154"]), OnnxPolicy(files["160"])
    assert (p154.framework, p154.contract.obs_dim, p160.contract.obs_dim) == ("BeyondMimic", 154, 160)
    assert [t.name for t in p154.contract.terms] == ["motion_command", "motion_ref_ori_b", "base_ang_vel", "dof_pos",
                                                     "dof_vel", "last_action"]
    sl = p160.contract.term_slices()
    assert (sl["motion_anchor_pos_b"], sl["base_lin_vel"], sl["last_action"]) == ((58, 61), (67, 70), (131, 160))
    c = p154.contract
    assert c.joint_names == ISAAC_ORDER and c.action_joints == ISAAC_ORDER
    knee = c.joint_names.index("left_knee_joint")
    assert (c.kp[knee], c.default_pos[knee], c.control_dt) == (350.0, 0.669, 0.02)
    mo = c.motion
    assert (mo.anchor_body, mo.anchor_index, mo.quat_order, mo.body_names) == ("torso_link", 7, "wxyz", TRACKED)
    assert "50 Hz" in mo.timing_rule


def test_a_contracts_motion_table_overrides_the_metadatas_key_by_key(files):
    """--contract's [motion] with one key changes that key; the metadata's other motion keys (the bodies,
    the anchor's row, the quaternion order) stay (the merge was shallow: the whole table was replaced)."""
    from cmr_deploy.policy.onnx import OnnxPolicy

    mo = OnnxPolicy(files["154"], {"motion": {"action_scale_rule": "the --contract's"}}).contract.motion
    assert (mo.action_scale_rule, mo.anchor_index, mo.quat_order, mo.body_names) == (
        "the --contract's", 7, "wxyz", TRACKED)

def test_the_clip_plays_with_mpjpe_and_a_policy_that_tracks_beats_one_that_does_not(files):
    """Both widths play 1 s of the clip after the hold (the 160 with the simulator's own anchor position);
    the tracking policy's MPJPE (global and from the anchor) and joint error are below the zero-action
    policy's on the same seeds, and 3 decimals of the policy's own gains stand it up."""
    from cmr_deploy.evaluate.motion import ClipRun, play
    from cmr_deploy.policy.onnx import OnnxPolicy

    run = ClipRun(episodes=3, seed=40, seconds=1.0)
    got = {k: play(OnnxPolicy(files[k]), run) for k in ("154", "160", "zero")}
    for r in got.values():
        assert r["summary"]["completed"] == 3 and r["frames"] == 50
    s, z = got["154"]["summary"], got["zero"]["summary"]
    for key in ("mpjpe_m", "mpjpe_root_relative_m", "joint_pos_error_rad"):
        assert 0 < s[key]["mean"] < z[key]["mean"], (key, s[key], z[key])
    e = got["160"]["episodes"][0]
    assert set(e["mpjpe_m"]) == {"global", "root_relative"} and np.isfinite(e["mpjpe_m"]["global"])


def test_a_clip_the_robot_cannot_follow_ends_by_the_policys_own_termination_rule(tmp_path, files):
    """A clip whose bodies rise 0.6 m over its 3 s (no standing robot follows): the episode ends where
    Isaac Lab's tracking rule ends it, the anchor's (or, as they rise alike, an ankle's) height 0.25 m off
    (about 1.25 s in, frame ~62), not completed and not a fall; the same clip without the rise plays to
    its end."""
    from cmr_deploy.evaluate.motion import ClipRun, play
    from cmr_deploy.policy.onnx import OnnxPolicy

    run = ClipRun(episodes=1, seed=43)
    e = play(OnnxPolicy(beyondmimic_policy(tmp_path / "rise.onnx", rise=0.6)), run)["episodes"][0]
    assert not e["completed"] and e["fell_at_frame"] is None, e
    assert e["ended"].startswith("tracking lost: ") and "0.25 m, Isaac Lab's tracking terminations" in e["ended"]
    assert 55 <= e["ended_at_frame"] <= 70, e["ended_at_frame"]
    flat = play(OnnxPolicy(files["154"]), run)["episodes"][0]
    assert flat["completed"] and flat["ended"] == "clip end" and flat["ended_at_frame"] is None


def test_bad_files_are_refused_in_one_line(tmp_path, files):
    """A model 154 wide whose metadata lists the 160's terms (unitree_rl_mjlab #23: silent garbage
    elsewhere); an export without anchor_body_name (motion_tracking_controller #25); cmr-deploy on the 160
    (the robot has no anchor position), while the 154 has a source for every term."""
    from cmr_deploy.cli.sim2sim import main
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.real.runtime.state import check_sources

    wrong = beyondmimic_policy(tmp_path / "wrong.onnx", state_estimation=True, obs_width=154)
    assert_refused(invoke(main, ["--policy", wrong, "--duration", 1]), "160", "154")
    old = beyondmimic_policy(tmp_path / "old.onnx", drop=("anchor_body_name",))
    assert_refused(invoke(main, ["--policy", old, "--duration", 1]), "anchor_body_name")
    check_sources(OnnxPolicy(files["154"]).contract, None)
    with pytest.raises(CmrError, match="motion_anchor_pos_b.*154 wide"):
        check_sources(OnnxPolicy(files["160"]).contract, None)


def test_a_clips_window_speed_and_an_anchor_row_past_the_bodies_are_one_line(tmp_path, files):
    """--viewer --speed 0 on a clip is refused as a walker's is (it divided by it); a contract whose
    motion.anchor_index lies past its body_names is one line, not an IndexError."""
    import dataclasses

    from cmr_deploy.cli.sim2sim import main
    from cmr_deploy.policy.onnx import OnnxPolicy

    assert_refused(invoke(main, ["--policy", files["154"], "--viewer", "--speed", "0"]), "--speed")
    c = OnnxPolicy(files["154"]).contract
    bad = dataclasses.replace(c, motion=dataclasses.replace(c.motion, anchor_index=len(c.motion.body_names)))
    with pytest.raises(CmrError, match="motion.body_names row"):
        bad.validate()
