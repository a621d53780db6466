"""The excitation's schedule keeps its stated bounds (amplitude inside the safe range, peak velocity, the
PD torque a full offset asks, gains never above the hold gains), is continuous within the runtime's slew
limit, and varies the commanded gains where the fit needs them told apart."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP, stand_pose
from cmr_deploy.real.runtime import excite, safety
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT


@pytest.fixture(scope="module")
def schedule():
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
    lim = safety.Limits.from_model(m, 0.05, 50.0, 1.5 * np.array(HOLD_KP), 1.5 * np.array(HOLD_KD))
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in G1_MOTORS]
    effort = np.abs(m.jnt_actfrcrange[jid]).max(axis=1)
    ex = excite.for_model(m, lim.q_lo, lim.q_hi)
    return ex, lim, effort


def test_bounds(schedule):
    ex, lim, effort = schedule
    stand = np.array(stand_pose())
    assert 50.0 <= ex.duration <= 60.0  # about a minute of robot time
    assert np.all(ex.q >= lim.q_lo - 1e-12) and np.all(ex.q <= lim.q_hi + 1e-12)
    v = np.abs(np.diff(ex.q, axis=0)) / excite.TICK
    assert v.max() <= excite.MAX_VELOCITY * 1.05  # rad/s, finite differences of the targets
    assert v.max() * excite.TICK < lim.max_step(excite.TICK)  # never clipped by the runtime's slew limit
    off = np.abs(ex.q - stand).max(axis=0)
    assert np.all(np.array(HOLD_KP) * off <= excite.TORQUE_FRACTION * effort + 1e-9)
    assert np.all(ex.kp <= np.array(HOLD_KP) + 1e-12) and np.all(ex.kd <= np.array(HOLD_KD) + 1e-12)
    assert np.allclose(ex.q[0], stand) and np.allclose(ex.q[-1], stand, atol=1e-4)  # from and back to the stand


def test_segments_excite_one_group_at_a_time(schedule):
    ex, _, _ = schedule
    stand = np.array(stand_pose())
    index = {n: i for i, n in enumerate(G1_MOTORS)}
    assert [s.name for s in ex.segments[:5]] == ["rest", "steps", "sine", "sine_kd", "sine_kp"]
    for s in ex.segments[1:]:
        a, b = int(round(s.start / excite.TICK)), int(round(s.stop / excite.TICK))
        mine = np.array([index[j] for j in excite.GROUPS[s.group]])
        others = np.setdiff1d(np.arange(len(G1_MOTORS)), mine)
        assert np.abs(ex.q[a:b][:, others] - stand[others]).max() == 0.0  # the rest hold the stand
        assert np.abs(ex.q[a:b][:, mine] - stand[mine]).max(axis=0).min() > 0.02  # every joint of it moves
        kd = ex.kd[a:b][:, mine] / np.array(HOLD_KD)[mine]
        kp = ex.kp[a:b][:, mine] / np.array(HOLD_KP)[mine]
        assert np.allclose(kd, excite.KD_LOW if s.name == "sine_kd" else 1.0)
        assert np.allclose(kp, excite.KP_LOW if s.name == "sine_kp" else 1.0)
    rest = ex.q[: int(excite.REST_S / excite.TICK)]
    assert np.ptp(rest, axis=0).max() == 0.0


def test_bad_groups_and_pose(schedule):
    _, lim, effort = schedule
    with pytest.raises(CmrError, match="unknown group 'legs'"):
        excite.build(np.array(stand_pose()), np.array(HOLD_KP), np.array(HOLD_KD), effort, lim.q_lo, lim.q_hi,
                     ("legs",))
    bad = np.array(stand_pose())
    bad[3] = 5.0  # the knee far outside its range
    with pytest.raises(CmrError, match="left_knee_joint is outside its safe range"):
        excite.build(bad, np.array(HOLD_KP), np.array(HOLD_KD), effort, lim.q_lo, lim.q_hi)


def test_deploy_refuses_a_muddled_excitation(tmp_path):
    from support.helpers import assert_refused, invoke

    from cmr_deploy.cli.deploy import main as deploy

    log = ["--log", tmp_path / "x.mcap"]
    assert_refused(invoke(deploy, log), "give --policy FILE.onnx", "or --excite GROUPS")
    assert_refused(invoke(deploy, ["--excite", "all", "--policy", "p.onnx", *log]), "not both")
    assert_refused(invoke(deploy, ["--excite", "legs", *log]), "--excite legs", "unknown group 'legs'")
    assert_refused(invoke(deploy, ["--excite", "arms", "--height-map", "flat", *log]), "--height-map", "takes none")
    assert not (tmp_path / "x.mcap").exists()
