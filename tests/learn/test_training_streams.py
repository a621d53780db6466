"""DAgger's training streams: terrain patches renewed during a run (--renew-terrain) and reality-gap
axes in the training environments (--perturb, pushes for recoveries)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from test_recurrent_teacher import lstm_teacher  # noqa: E402,F401  (the fixture)

from cmr_deploy.learn.config import TrainConfig  # noqa: E402


def test_renewed_terrain_restarts_the_group_on_a_new_patch(lstm_teacher):  # noqa: F811
    """--renew-terrain N: every N rollouts (staggered over the groups) a group gets a new patch, drawn
    from its own stream (difficulty in [--min-difficulty, --max-difficulty]); the chunk's last step
    ends its episodes, its teacher and memory states zeroed."""
    from cmr_deploy.learn.distill_rollout import Collector

    cfg = dataclasses.replace(TrainConfig(), teacher=str(lstm_teacher), teacher_contract="", steps=4,
                              episode_s=5.0, envs=4, learner_envs=4, workers=0, group=2, memory=4,
                              terrains=["uneven"], min_difficulty=0.4, max_difficulty=0.9, renew_terrain=2)
    collector = Collector(cfg, [(0, 2), (1, 2)])
    before = [(g.difficulty, g.env) for g in collector.groups]
    first = collector.rollout(beta=0.0)  # rollout 1: group 1 renews ((1 + 1 * 2 // 2) % 2 == 0)
    assert [g.env is e for g, (_, e) in zip(collector.groups, before)] == [True, False]
    assert first["done"][-1].tolist() == [False, False, True, True]
    assert (collector.groups[1].t == 0).all() and (collector.h[2:] == 0).all() and (collector.h[:2] != 0).any()
    second = collector.rollout(beta=0.0)  # rollout 2: group 0 renews
    assert collector.groups[0].env is not before[0][1] and second["done"][-1, :2].all()
    diffs = {round(g.difficulty, 6) for g in collector.groups} | {round(d, 6) for d, _ in before}
    assert len(diffs) == 4 and all(0.4 <= d <= 0.9 for d in diffs)


def test_training_pushes_reach_the_environments(lstm_teacher):  # noqa: F811
    """--perturb push_mps=V --perturb push_interval_s=S: each group's environments carry the axes and
    their episodes draw the pushes' phase and directions; the same seeds without pushes move otherwise."""
    from cmr_deploy.learn.distill_rollout import Collector

    base = dataclasses.replace(TrainConfig(), teacher=str(lstm_teacher), teacher_contract="", steps=10,
                               episode_s=5.0, envs=2, learner_envs=2, workers=0, terrains=["flat"])
    pushed = dataclasses.replace(base, perturb={"push_mps": 1.0, "push_interval_s": 0.04})
    a, b = Collector(base, [(0, 2)]), Collector(pushed, [(0, 2)])
    assert b.groups[0].env.perturb.push_mps == 1.0 and a.groups[0].env.perturb.neutral
    va, vb = a.rollout(beta=1.0)["v"], b.rollout(beta=1.0)["v"]
    assert np.abs(vb - va).max() > 0.3  # a 1 m/s impulse every other policy step
