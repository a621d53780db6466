"""DAgger from a recurrent teacher (unitree_rl_gym's LSTM shape): each environment carries its own
teacher state, zeroed with its episode; the teacher-driven rollout is what the teacher does alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support import ROOT

torch = pytest.importorskip("torch")

from test_foreign import PolicyExporterLSTM, export_ok, mlp  # noqa: E402

from cmr_deploy.evaluate.episodes import evaluate  # noqa: E402
from cmr_deploy.evaluate.run_config import RunConfig  # noqa: E402
from cmr_deploy.learn.config import TrainConfig  # noqa: E402
from cmr_deploy.learn.distill_rollout import Collector, DistillGroup  # noqa: E402
from cmr_deploy.learn.student_contract import cmr_observation  # noqa: E402
from cmr_deploy.learn.teacher import teacher_contract  # noqa: E402
from cmr_deploy.policy.onnx import OnnxPolicy  # noqa: E402

TOML = ROOT / "examples" / "contracts" / "unitree_rl_gym_g1_12dof_lstm.toml"


@pytest.fixture(scope="module")
def lstm_teacher(tmp_path_factory):
    """A 12-DOF LSTM teacher of unitree_rl_gym's shape (random weights: it falls, so episodes restart)."""
    d = tmp_path_factory.mktemp("lstm")
    torch.manual_seed(1)
    src = d / "policy_lstm_1.pt"
    torch.jit.script(PolicyExporterLSTM(mlp(64, 12, (32,)), torch.nn.LSTM(47, 64))).save(str(src))
    out = d / "teacher.onnx"
    export_ok(src, out, TOML)
    return out


def test_a_recurrent_export_runs_batched_as_it_runs_alone(lstm_teacher):
    """cmr-sim2sim now batches recurrent exports (state [batch, layers, hidden]): the episodes are the
    ones each gives alone."""
    pol = OnnxPolicy(lstm_teacher)
    assert pol.batchable and pol.contract.recurrent
    cfg = RunConfig(episodes=3, duration=1.0, seed=4)
    batched = evaluate(pol, cfg)["episodes"]
    alone = evaluate(pol, cfg, batch=1)["episodes"]
    assert batched == alone


def test_teacher_driven_rollout_is_the_teacher_alone(lstm_teacher):
    """At beta 1 the collector's actions are, per environment, those of the teacher run by itself (one
    OnnxPolicy per environment, batch 1, reset when its episode restarts) on the same states."""
    cfg = dataclasses.replace(TrainConfig(), teacher=str(lstm_teacher), teacher_contract="", steps=60,
                              episode_s=0.5, envs=2, learner_envs=2, workers=0, terrains=["flat"])
    collector = Collector(cfg, [(0, 2)])
    chunk = collector.rollout(beta=1.0)
    assert chunk["done"].sum() >= 4  # episodes ended (25 steps each, or falls) and restarted
    teacher_c = teacher_contract(cfg.teacher, "")
    student_c = cmr_observation(teacher_c, history=cfg.history)
    group = DistillGroup(cfg, student_c, teacher_c, 0, 2, "flat")  # the same seeds: the same episodes
    alone = [OnnxPolicy(lstm_teacher) for _ in range(2)]
    for t in range(cfg.steps):
        cmd = group.command()
        t_obs = group.observe(cmd)[0]
        act = np.concatenate([p(t_obs[i : i + 1])[0] for i, p in enumerate(alone)])
        np.testing.assert_array_equal(act, chunk["a_t"][t])
        done = group.step(act, cmd)[0]
        np.testing.assert_array_equal(done, chunk["done"][t])
        for i in np.flatnonzero(done):
            alone[i].reset()


def executed_minus_label(chunk: dict, cfg: TrainConfig) -> np.ndarray:
    """Executed action - the teacher's label, per continuing step: the executed action read back from
    the next observation's last_action (no proprioceptive noise here; a restart zeroes it)."""
    a, b = cmr_observation(teacher_contract(cfg.teacher, ""), history=cfg.history).term_slices()["last_action"]
    keep = ~chunk["done"][:-1]  # the next step continues the episode
    return chunk["s_a"][1:, :, a:b][keep] - chunk["a_t"][:-1][keep]


def test_dart_noise_is_added_to_the_executed_action_only(lstm_teacher):
    """--action-noise sigma (DART): the action the robot executes is the label + N(0, sigma^2) per joint
    (read back from the next observation's last_action), the labels stay the teacher's at the states
    visited, and at sigma 0 the rollout is unchanged."""
    base = dataclasses.replace(TrainConfig(), teacher=str(lstm_teacher), teacher_contract="", steps=40,
                               episode_s=2.0, envs=2, learner_envs=2, workers=0, terrains=["flat"])
    plain = Collector(base, [(0, 2)]).rollout(beta=1.0)
    np.testing.assert_array_equal(Collector(base, [(0, 2)]).rollout(beta=1.0)["s_a"], plain["s_a"])
    sigma = 0.2
    chunk = Collector(dataclasses.replace(base, action_noise=sigma), [(0, 2)]).rollout(beta=1.0)
    np.testing.assert_array_equal(chunk["a_t"][0], plain["a_t"][0])  # the same first state, the same label
    noise = executed_minus_label(chunk, base)
    assert noise.size >= 600
    assert abs(noise.mean()) < 0.03 and abs(noise.std() - sigma) < 0.03
    assert np.abs(executed_minus_label(plain, base)).max() < 1e-5


@pytest.mark.parametrize("threshold, teacher_acts", [(1e-9, True), (1e9, False)])
def test_takeover_executes_the_teachers_action_where_the_student_parts_from_it(lstm_teacher, threshold, teacher_acts):
    """--takeover (HG-DAgger): at beta 0 a student whose action parts from the label by more than the
    threshold hands over to the teacher, whose action is executed (read back from the next
    observation's last_action); above every error the student keeps acting."""
    cfg = dataclasses.replace(TrainConfig(), teacher=str(lstm_teacher), teacher_contract="", steps=30, episode_s=2.0,
                              envs=2, learner_envs=2, workers=0, terrains=["flat"], takeover=threshold,
                              takeover_steps=5)
    chunk = Collector(cfg, [(0, 2)]).rollout(beta=0.0)
    gap = np.abs(executed_minus_label(chunk, cfg)).max()
    assert bool(gap < 1e-5) == teacher_acts
    assert chunk["taken"] == (cfg.steps * cfg.envs if teacher_acts else 0)
