"""Campaigns: per-episode numbers independent of the worker count, results JSON + CSV."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from support.helpers import perceptive_contract, run_cli
from support.onnx_models import linear_policy

from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.study.campaign import make_jobs, run_campaign


@pytest.fixture(scope="module")
def two_policies(tmp_path_factory):
    d = tmp_path_factory.mktemp("pol")
    c = perceptive_contract()
    rng = np.random.default_rng(0)
    return [linear_policy(d / f"p{i}.onnx", c, weight=rng.normal(0, 0.02, (c.obs_dim, 29))) for i in range(2)]


def jobs_for(policies):
    noises = [NoiseConfig.from_case("I"), NoiseConfig.from_case("IV")]
    return make_jobs(policies, None, None, ["flat", "uneven"], noises, [0, 1], 2, 0.4, 4.0, [0.5])


def test_worker_count_does_not_change_episodes(two_policies):
    one = run_campaign(jobs_for(two_policies), workers=1)
    two = run_campaign(jobs_for(two_policies), workers=2)
    assert len(one["runs"]) == 2 * 2 * 2
    for a, b in zip(one["runs"], two["runs"]):
        assert a["episodes"] == b["episodes"]
        assert len(a["episodes"]) == 2 * 2  # seeds x episodes


def test_campaign_episode_equals_single_run(two_policies):
    camp = run_campaign(
        make_jobs(
            two_policies[:1], None, DEFAULT_ROBOT, ["uneven"], [NoiseConfig.from_case("IV")], [3], 2, 0.4, 4.0, [0.5]
        )
    )
    single = evaluate(
        OnnxPolicy(two_policies[0]),
        RunConfig(episodes=2, duration=0.4, seed=3, terrain="uneven", noise=NoiseConfig.from_case("IV")),
    )
    for c, s in zip(camp["runs"][0]["episodes"], single["episodes"]):
        assert c["tracking_error"] == s["tracking_error"] and c["joint_power"] == s["joint_power"]


@pytest.mark.process
def test_cli_campaign_writes_json_and_csv(two_policies, tmp_path):
    out = tmp_path / "camp.json"
    r = run_cli(
        "--policy",
        two_policies[0],
        "--policy",
        two_policies[1],
        "--terrain",
        "flat",
        "--terrain",
        "slope",
        "--noise-case",
        "I",
        "--noise-case",
        "III",
        "--episodes",
        1,
        "--duration",
        0.3,
        "--seeds",
        2,
        "--workers",
        2,
        "--metrics-out",
        out,
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(out.read_text())
    assert len(res["runs"]) == 8 and res["provenance"]["workers"] == 2
    rows = list(csv.DictReader(open(tmp_path / "camp.csv")))
    assert len(rows) == 2 * 2 * 2 * 2 * 1
    assert {r["terrain"] for r in rows} == {"flat", "slope"} and {r["noise"] for r in rows} == {"I", "III"}


@pytest.mark.process
def test_ray_executor_matches(two_policies):
    """A local Ray cluster (2 CPUs) gives every episode of the process executor, bit for bit."""
    import ray

    jobs = jobs_for(two_policies[:1])
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        on_ray = run_campaign(jobs, workers=2, executor="ray")
    finally:
        ray.shutdown()
    assert on_ray["runs"] == run_campaign(jobs, workers=2)["runs"]
    assert on_ray["provenance"]["executor"] == "ray"


def test_a_workers_cache_is_bounded(two_policies, tmp_path, monkeypatch):
    """Issue #61: a worker kept every policy and environment it ever built. Now each cache keeps its few most
    recently used (campaign.Lru): a campaign over more environments and policies than that leaves at most
    the bound cached, and its episodes are those of a worker that rebuilds every environment."""
    from cmr_deploy.study import campaign
    from cmr_deploy.study.campaign import jobs as worker  # the caches' module

    lru = campaign.Lru(2)
    for k in ("a", "b", "a", "c"):  # "a" used again before "c" comes: "b" is the one dropped
        lru.get(k, lambda k=k: k.upper())
    assert list(lru.items) == ["a", "c"] and lru.get("a", lambda: "rebuilt") == "A"

    c = perceptive_contract()
    pols = [linear_policy(tmp_path / f"q{i}.onnx", c) for i in range(worker._POLICIES.size + 1)]
    jobs = make_jobs(pols, None, None, ["uneven"], [NoiseConfig()], range(3), 1, 0.1, 4.0, [0.5])
    assert len({(j.policy, j.seed) for j in jobs}) > worker._ENVS.size  # more environments than the bound
    got = run_campaign(jobs)["runs"]
    assert len(worker._ENVS) == worker._ENVS.size and len(worker._POLICIES) == worker._POLICIES.size
    monkeypatch.setattr(worker, "_ENVS", campaign.Lru(1))
    assert run_campaign(jobs)["runs"] == got


@pytest.mark.process
@pytest.mark.slow  # a local Ray cluster starts: 15-25 s here
def test_the_ray_executor_starts_a_local_ray_of_its_own(two_policies):
    """Issue #61: with no Ray running, executor="ray" starts its own (ray.init with --workers CPUs and no
    dashboard) and gives every episode of the process executor; Ray is shut down afterwards."""
    import ray

    jobs = jobs_for(two_policies[:1])[:4]
    assert not ray.is_initialized()
    try:
        on_ray = run_campaign(jobs, workers=2, executor="ray")
        assert ray.is_initialized() and ray.cluster_resources().get("CPU") == 2
    finally:
        ray.shutdown()
    assert not ray.is_initialized()
    assert on_ray["runs"] == run_campaign(jobs, workers=1)["runs"] and on_ray["provenance"]["executor"] == "ray"


def test_a_workers_clip_cache_tells_motion_files_apart(tmp_path):
    """Two clip jobs of one mimic policy that differ only in their motion file, in one worker: each plays
    its own (the cache's key lacked the file, so the second played the first's clip)."""
    from support.onnx_models import mimic_policy

    from cmr_deploy.study.campaign.jobs import CLIP, Job, run_job

    onnx_file, yaml_file, csv3 = mimic_policy(tmp_path / "a", seconds=3.0)
    _, _, csv1 = mimic_policy(tmp_path / "b", seconds=1.0)
    job = Job(policy=str(onnx_file), contract=str(yaml_file), robot=None, terrain="flat", difficulty=0.0,
              noise=NoiseConfig(), seed=0, episode=0, duration=3.0, resample=RunConfig.resample, mode=CLIP,
              motion=str(csv3), motion_fps=60.0)
    long, short = run_job(job), run_job(Job(**{**job.__dict__, "motion": str(csv1)}))
    assert long["episode_length"] - short["episode_length"] == pytest.approx(2.0, abs=0.05)
