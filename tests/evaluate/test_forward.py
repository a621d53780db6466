"""The terrain protocol: forward traverses with a heading hold, spawn variation, progress and success."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.helpers import contract_for_tests
from support.onnx_models import linear_policy

from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.metrics import EpisodeRecord, episode_metrics
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.commands import heading_hold, wrap_angle
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.terrain import GOAL, HEADINGS, make_terrain
from cmr_deploy.study.campaign import make_jobs, run_campaign


def test_heading_hold_turns_towards_the_target_and_clips():
    assert heading_hold(0.0, 0.2, (-0.5, 0.5)) == pytest.approx(0.2)  # gain 1 /s
    assert heading_hold(0.2, 0.0, (-0.5, 0.5)) == pytest.approx(-0.2)
    assert heading_hold(0.0, 2.0, (-0.5, 0.5)) == 0.5
    assert heading_hold(0.0, -2.0, (-0.5, 0.5)) == -0.5
    # across the +-pi seam the short way round: from 3.1 to -3.1 rad is +0.083 rad
    assert heading_hold(3.1, -3.1, (-1.0, 1.0)) == pytest.approx(2 * math.pi - 6.2)
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def synthetic_record(xy: np.ndarray, direction: float) -> EpisodeRecord:
    rec = EpisodeRecord(len(xy), 2, 2)
    start = np.array([0.0, 0.0, 0.8, 1.0, 0.0, 0.0, 0.0])
    rec.start(start, direction)
    for p in xy:
        q = start.copy()
        q[:2] = p
        rec.add(np.zeros(3), q, np.zeros(6), np.zeros(2), np.zeros(2), np.zeros(2))
    return rec


def test_progress_is_displacement_along_the_traverse_direction():
    t = np.linspace(0, 1, 50)[:, None]
    xy = np.hstack([1.0 * t, 5.0 * t])  # mostly along +y, a little +x
    m = episode_metrics(synthetic_record(xy, math.pi / 2), 0.02, False, GOAL)
    assert m["progress"] == pytest.approx(5.0)
    assert m["distance"] == pytest.approx(math.hypot(1.0, 5.0))
    assert m["success"] == 1.0
    m = episode_metrics(synthetic_record(xy, 0.0), 0.02, False, GOAL)  # along +x: 1 m only
    assert m["progress"] == pytest.approx(1.0) and m["success"] == 0.0
    m = episode_metrics(synthetic_record(xy, -math.pi / 2), 0.02, False, GOAL)  # backwards
    assert m["progress"] == pytest.approx(-5.0) and m["success"] == 0.0


def test_success_counts_the_goal_reached_before_a_fall():
    x = np.concatenate([np.linspace(0, 4.2, 40), np.linspace(4.2, 3.5, 10)])  # over the goal, then back and fall
    xy = np.stack([x, np.zeros_like(x)], 1)
    m = episode_metrics(synthetic_record(xy, 0.0), 0.02, True, GOAL)
    assert m["success"] == 1.0 and m["progress"] == pytest.approx(3.5) and m["fall_rate"] == 1.0
    xy = np.stack([np.linspace(0, 3.9, 40), np.zeros(40)], 1)
    assert episode_metrics(synthetic_record(xy, 0.0), 0.02, True, GOAL)["success"] == 0.0


@pytest.fixture(scope="module")
def zero_policy(tmp_path_factory):
    return OnnxPolicy(linear_policy(tmp_path_factory.mktemp("fw") / "zero.onnx", contract_for_tests()))


def test_spawn_varies_between_episodes_and_a_seed_repeats(zero_policy):
    cfg = RunConfig(episodes=3, duration=0.3, seed=4, mode="forward")
    a = evaluate(zero_policy, cfg)["episodes"]
    b = evaluate(zero_policy, RunConfig(episodes=3, duration=0.3, seed=4, mode="forward"))["episodes"]
    assert a == b  # bit-identical
    powers = {e["joint_power"] for e in a}
    assert len(powers) == 3  # no noise, fixed commands: only the spawn differs
    still = RunConfig(episodes=3, duration=0.3, seed=4, mode="forward", spawn_yaw_jitter=0, spawn_joint_jitter=0)
    same = [e["joint_power"] for e in evaluate(zero_policy, still)["episodes"]]
    assert max(same) - min(same) < 1e-9 * max(same)  # without jitter only the quarter turn differs: rounding


def test_spawn_faces_a_traverse_direction(zero_policy):
    from cmr_deploy.evaluate.episodes import make_env, run_episode

    cfg = RunConfig(episodes=1, duration=0.02, seed=0, terrain="balance_beam", mode="forward")
    env = make_env(zero_policy.contract, cfg)
    first = []  # the yaw after each episode's single step
    for i in range(12):
        run_episode(env, zero_policy, cfg, i, on_step=lambda e, *_: first.append(float(e.heading()[0])))
    assert len(first) == 12
    for y in first:  # within the jitter (plus one step's drift) of one of HEADINGS
        assert min(abs(wrap_angle(y - h)) for h in HEADINGS) < cfg.spawn_yaw_jitter + 0.05
    assert len({min(HEADINGS, key=lambda h: abs(wrap_angle(y - h))) for y in first}) > 1


def test_goal_ends_every_hard_section():
    for name in ("stepping_stones", "balance_beam"):
        t = make_terrain(name, 1.0, 0)
        d = np.array([GOAL + 0.01, 6.0, 7.9])
        for h in HEADINGS:
            x, y = d * math.cos(h), d * math.sin(h)
            assert np.allclose(t.height_at(x, y), 0.0), (name, h)  # the landing
        assert t.height_at(np.array([GOAL - 0.3]), np.array([1.5]))[0] < -0.5  # pit between, off the beam/stones
    stairs = make_terrain("stairs_up", 0.5, 0)
    assert stairs.height_at_point(GOAL + 0.01, 0.0) == pytest.approx(10 * stairs.riser)  # the top plateau
    assert stairs.height_at_point(GOAL - 0.01, 0.0) == pytest.approx(10 * stairs.riser)  # the last ring


def test_workers_do_not_change_a_difficulty_sweep(tmp_path):
    pol = linear_policy(tmp_path / "p.onnx", contract_for_tests())
    jobs = make_jobs(
        [pol], None, None, ["stairs_up", "balance_beam"], [NoiseConfig.from_case("IV")], [0], 2, 0.3, 4.0,
        [0.0, 1.0], mode="forward",
    )
    one, two = run_campaign(jobs, workers=1), run_campaign(jobs, workers=2)
    assert [r["episodes"] for r in one["runs"]] == [r["episodes"] for r in two["runs"]]
    assert [(r["terrain"], r["difficulty"]) for r in one["runs"]] == [
        ("stairs_up", 0.0),
        ("stairs_up", 1.0),
        ("balance_beam", 0.0),
        ("balance_beam", 1.0),
    ]
    assert all(r["commands"] == "forward" and "progress" in r["summary"] for r in one["runs"])


def test_teacher_forward_acceptance(teacher_onnx, teacher_contract):
    """The README's figures: flat progress >= 7 m, heading-hold yaw error <= 0.3 rad/s; stairs_up
    success >= 0.75 at difficulty 0 and lower at difficulty 1 (8 episodes x 20 s each, seed 0)."""
    pol = OnnxPolicy(teacher_onnx, teacher_contract)
    flat = evaluate(pol, RunConfig(episodes=8, duration=20.0, mode="forward"))["summary"]
    assert flat["progress"]["mean"] >= 7.0 and flat["tracking_error_yaw"]["mean"] <= 0.3
    easy = evaluate(pol, RunConfig(episodes=8, terrain="stairs_up", difficulty=0.0, mode="forward"))["summary"]
    hard = evaluate(pol, RunConfig(episodes=8, terrain="stairs_up", difficulty=1.0, mode="forward"))["summary"]
    assert easy["success"]["mean"] >= 0.75 and hard["success"]["mean"] < easy["success"]["mean"]
