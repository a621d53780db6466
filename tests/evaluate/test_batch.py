"""Batched environments: an episode's numbers are the ones it has alone, whatever the batch."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from support import ROOT, TEACHER_ONNX, TEACHER_TOML, need

from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.noise import NoiseConfig

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


@pytest.mark.parametrize(
    "terrain, mode, case",
    [("uneven", "random", "IV"), ("stairs_up", "forward", "I")],
)
def test_batched_episodes_equal_single_episodes(terrain, mode, case):
    """The shipped CMR export (height map, history, latent) on 5 episodes: batches of 1, 2 and 4
    (4 refills a finished instance with the fifth episode) give bit-identical per-episode metrics."""
    policy = OnnxPolicy(CMR)
    cfg = RunConfig(episodes=5, duration=1.5, seed=11, terrain=terrain, mode=mode, noise=NoiseConfig.from_case(case))
    runs = {b: evaluate(policy, cfg, batch=b)["episodes"] for b in (1, 2, 4)}
    assert [e["index"] for e in runs[4]] == list(range(5))
    for b in (2, 4):
        for one, many in zip(runs[1], runs[b]):
            assert one == many  # every metric, exactly
    assert len({e["joint_power"] for e in runs[1]}) == 5  # the episodes differ from each other


def test_falls_end_only_their_own_episode(tmp_path):
    """A random linear policy falls at a different time in each episode; batched, each instance ends
    its own episode and takes the next, with the single episodes' results."""
    from support.helpers import contract_for_tests
    from support.onnx_models import linear_policy

    c = contract_for_tests()
    w = np.random.default_rng(0).normal(0.0, 0.05, (c.obs_dim, len(c.action_joints)))
    pol = OnnxPolicy(linear_policy(tmp_path / "random.onnx", c, weight=w))
    cfg = RunConfig(episodes=4, duration=3.0, seed=2, terrain="uneven", noise=NoiseConfig.from_case("III"))
    one = evaluate(pol, cfg, batch=1)["episodes"]
    many = evaluate(pol, cfg, batch=3)["episodes"]
    assert sum(e["failure"] is not None for e in one) >= 2
    assert len({e["episode_length"] for e in one}) >= 2
    assert one == many
    assert np.isfinite([e["episode_length"] for e in many]).all()


def test_campaign_batches_give_the_single_jobs_rows():
    """A campaign runs consecutive jobs of one environment together; each row equals its job run alone."""
    from cmr_deploy.study.campaign import batches, make_jobs, run_job, run_jobs

    jobs = make_jobs([CMR], None, None, ["uneven"], [NoiseConfig.from_case("III")], [3], 3, 1.0, 4.0, [0.4])
    assert [len(c) for c in batches(jobs)] == [3]
    assert [len(c) for c in batches(jobs, 2)] == [2, 1]
    assert run_jobs(jobs) == [run_job(j) for j in jobs]


def test_a_fixed_batch_of_one_is_made_dynamic_only_where_rows_are_unchanged(tmp_path):
    """A model declaring batch 1 (a batch-1 export) batches: its rows equal the row-by-row runs; one
    whose graph pins the batch (a Reshape to (1, A)) stays unbatched with a one-line error at batch 2."""
    from support.helpers import contract_for_tests
    from support.onnx_models import linear_policy

    from cmr_deploy.core.errors import CmrError

    c = contract_for_tests()
    w = np.random.default_rng(1).normal(0.0, 0.1, (c.obs_dim, len(c.action_joints)))
    pol = OnnxPolicy(linear_policy(tmp_path / "fixed.onnx", c, weight=w, latent_dim=4, batch=1))
    assert pol.batchable
    obs = np.random.default_rng(2).normal(0.0, 1.0, (3, c.obs_dim)).astype(np.float32)
    pol.set_batch(3)
    action, latent = pol(obs)
    pol.set_batch(1)
    rows = [pol(obs[i : i + 1]) for i in range(3)]
    assert np.array_equal(action, np.concatenate([r[0] for r in rows]))
    assert np.array_equal(latent, np.concatenate([r[1] for r in rows]))
    pinned = OnnxPolicy(linear_policy(tmp_path / "pinned.onnx", c, weight=w, batch=1, pin_batch=True))
    assert not pinned.batchable
    with pytest.raises(CmrError, match="fixed batch dimension"):
        pinned.set_batch(2)


TEACHER = TEACHER_ONNX


def test_the_batch_one_teacher_batches_with_its_single_episodes_results():
    """The shared teacher declares batch 1; evaluation batches it, each episode bit-identical to alone."""
    need(TEACHER.is_file(), "needs ../shared/teachers")
    from cmr_deploy.core import contract as C

    pol = OnnxPolicy(TEACHER, C.load_toml(TEACHER_TOML))
    assert pol.batchable
    cfg = RunConfig(episodes=5, duration=1.5, seed=11, terrain="uneven", noise=NoiseConfig.from_case("IV"))
    one, many = (evaluate(pol, cfg, batch=b)["episodes"] for b in (1, 4))
    assert one == many
    assert len({e["joint_power"] for e in one}) == 5


def nan_when_backward(path: Path, contract) -> Path:
    """action = 0 x log(commanded vx): zero (the robot stands) while vx > 0, NaN from the step the
    command turns backward or to zero (log of a negative number is NaN, 0 x -inf too)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from cmr_deploy.core.contract import METADATA_KEY

    k = contract.term_slices()["command_lin_vel"][0]
    n_act = len(contract.action_joints)
    inits = [
        numpy_helper.from_array(np.array([k], np.int64), "start"),
        numpy_helper.from_array(np.array([k + 1], np.int64), "end"),
        numpy_helper.from_array(np.array([1], np.int64), "axis"),
        numpy_helper.from_array(np.zeros((1, n_act), np.float32), "W"),
    ]
    nodes = [
        helper.make_node("Slice", ["obs", "start", "end", "axis"], ["vx"]),
        helper.make_node("Log", ["vx"], ["log_vx"]),
        helper.make_node("MatMul", ["log_vx", "W"], ["action"]),
    ]
    graph = helper.make_graph(
        nodes,
        "nan_when_backward",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", contract.obs_dim])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", n_act])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, {METADATA_KEY: contract.to_json()})
    onnx.save(model, str(path))
    return path


def test_non_finite_actions_end_only_their_own_episode(tmp_path):
    """Episodes whose policy output turns NaN (each at its own step, when its command turns
    backward) end there with the reason and time; batched, the others run on, with the single
    episodes' results."""
    from support.helpers import contract_for_tests

    pol = OnnxPolicy(nan_when_backward(tmp_path / "nan.onnx", contract_for_tests()))
    cfg = RunConfig(episodes=6, duration=3.0, resample=1.0, seed=4)
    one = evaluate(pol, cfg, batch=1)["episodes"]
    many = evaluate(pol, cfg, batch=4)["episodes"]
    reasons = [e["failure"] or "" for e in one]
    ended = [r for r in reasons if r.startswith("non-finite action at t=")]
    assert 1 <= len(ended) < len(one)  # some end early, some run their 3 s
    assert len({e["episode_length"] for e in one}) >= 2
    assert json.dumps(one) == json.dumps(many)  # exactly, NaN metrics of a 0 s episode included
