"""DAgger from a recurrent teacher (unitree_rl_gym's LSTM shape): each environment carries its own
teacher state, zeroed with its episode; the teacher-driven rollout is what the teacher does alone."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import ROOT

torch = pytest.importorskip("torch")

from test_foreign import PolicyExporterLSTM, export_ok, mlp  # noqa: E402

from cmr_deploy.core import contract as C  # noqa: E402
from cmr_deploy.evaluate.sim2sim import RunConfig, evaluate  # noqa: E402
from cmr_deploy.learn.distill import TrainConfig  # noqa: E402
from cmr_deploy.learn.distill_rollout import Collector, DistillGroup  # noqa: E402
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
                              episode_s=0.5, envs=2, learner_envs=2, workers=0, terrains=["flat"])  # fmt: skip
    collector = Collector(cfg, [(0, 2)])
    chunk = collector.rollout(beta=1.0)
    assert chunk["done"].sum() >= 4  # episodes ended (25 steps each, or falls) and restarted
    teacher_c = teacher_contract(cfg.teacher, "")
    student_c = C.cmr_observation(teacher_c, history=cfg.history)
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
