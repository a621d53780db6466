"""Evaluation campaigns: policies x terrains x noise cases x seeds x episodes, as independent jobs.

Each job is one episode, fully determined by its fields (terrain from the seed, commands and noise
from SeedSequence([seed, episode])), so its numbers do not depend on which process runs it or on
the worker count. Jobs run in this process, in a process pool (`workers`), or on Ray (`executor="ray"`,
the optional `ray` extra), and come back in job order.
"""

from __future__ import annotations

import csv
import io
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cmr_deploy.commands import CommandRanges
from cmr_deploy.errors import CmrError
from cmr_deploy.fileio import atomic_write_bytes, sha256_file
from cmr_deploy.metrics import METRICS, summarize
from cmr_deploy.noise import NoiseConfig

EXECUTORS = ("process", "ray")


@dataclass(frozen=True)
class Job:
    policy: str
    contract: str | None
    robot: str
    terrain: str
    difficulty: float
    noise: NoiseConfig
    seed: int
    episode: int
    duration: float
    resample: float
    commands: CommandRanges = field(default_factory=CommandRanges)

    @property
    def group(self) -> tuple:
        return (self.policy, self.terrain, self.noise.label)


_CACHE: dict = {}


def run_job(job: Job) -> dict:
    """One episode; environments and sessions are cached per process."""
    from cmr_deploy import contract as contract_mod
    from cmr_deploy.env import EnvConfig
    from cmr_deploy.policy import OnnxPolicy
    from cmr_deploy.sim2sim import RunConfig, make_env, run_episode

    pkey = (job.policy, job.contract)
    if pkey not in _CACHE:
        _CACHE[pkey] = OnnxPolicy(job.policy, contract_mod.load_toml(job.contract) if job.contract else None)
    policy = _CACHE[pkey]
    cfg = RunConfig(
        episodes=1,
        duration=job.duration,
        resample=job.resample,
        seed=job.seed,
        commands=job.commands,
        terrain=job.terrain,
        difficulty=job.difficulty,
        noise=job.noise,
    )
    ekey = (pkey, job.robot, job.terrain, job.difficulty, job.seed, job.noise)
    if ekey not in _CACHE:
        _CACHE[ekey] = make_env(policy.contract, cfg, EnvConfig(robot=Path(job.robot)))
    r = run_episode(_CACHE[ekey], policy, cfg, job.episode)
    return {
        "policy": Path(job.policy).stem,
        "terrain": job.terrain,
        "noise": job.noise.label,
        "seed": job.seed,
        "episode": job.episode,
        **r.metrics,
        "failure": r.failure,
    }


def _map(jobs: list[Job], workers: int, executor: str) -> list[dict]:
    if executor == "ray":
        try:
            import ray
        except ImportError:
            raise CmrError("--executor ray needs ray: pip install 'cmr-deploy[ray]'") from None
        if not ray.is_initialized():
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        remote = ray.remote(run_job)
        return ray.get([remote.remote(j) for j in jobs])
    if workers <= 1:
        return [run_job(j) for j in jobs]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(workers, mp_context=mp.get_context("forkserver")) as ex:
        return list(ex.map(run_job, jobs))  # chunks of one job: even load, episodes dominate IPC


def make_jobs(
    policies, contract, robot, terrains, noises, seeds, episodes, duration, resample, difficulty, commands=None
) -> list[Job]:
    return [
        Job(
            policy=str(p),
            contract=str(contract) if contract else None,
            robot=str(robot),
            terrain=t,
            difficulty=difficulty,
            noise=n,
            seed=s,
            episode=e,
            duration=duration,
            resample=resample,
            commands=commands or CommandRanges(),
        )
        for p in policies
        for t in terrains
        for n in noises
        for s in seeds
        for e in range(episodes)
    ]


def run_campaign(jobs: list[Job], workers: int = 1, executor: str = "process", progress=None) -> dict:
    """Run every job; summarize per (policy, terrain, noise) over seeds and episodes."""
    if executor not in EXECUTORS:
        raise CmrError(f"unknown executor '{executor}' (known: {', '.join(EXECUTORS)})")
    if workers < 1:
        raise CmrError(f"--workers must be >= 1, found {workers}")
    rows = _map(jobs, workers, executor)
    if progress:
        progress(len(rows))
    groups: dict[tuple, list[dict]] = {}
    for job, row in zip(jobs, rows):
        groups.setdefault(job.group, []).append(row)
    runs = []
    for (pol, terrain, noise), eps in groups.items():
        runs.append(
            {
                "policy": Path(pol).stem,
                "policy_path": pol,
                "terrain": terrain,
                "noise": noise,
                "summary": summarize(eps),
                "episodes": eps,
            }
        )
    return {"runs": runs, "provenance": campaign_provenance(jobs, workers, executor)}


def campaign_provenance(jobs: list[Job], workers: int, executor: str) -> dict:
    from cmr_deploy.sim2sim import git_commit, versions

    pols = sorted({j.policy for j in jobs})
    j0 = jobs[0]
    return {
        "policies": {Path(p).stem: {"path": p, "sha256": sha256_file(p)} for p in pols},
        "contract": j0.contract,
        "robot": j0.robot,
        "terrains": sorted({j.terrain for j in jobs}),
        "difficulty": j0.difficulty,
        "noise": {j.noise.label: asdict(j.noise) for j in jobs},
        "seeds": sorted({j.seed for j in jobs}),
        "episodes_per_seed": max(j.episode for j in jobs) + 1,
        "duration": j0.duration,
        "resample": j0.resample,
        "commands": asdict(j0.commands),
        "workers": workers,
        "executor": executor,
        "versions": versions(),
        "git_commit": git_commit(),
    }


CSV_FIELDS = ("policy", "terrain", "noise", "seed", "episode", *METRICS, "failure")


def as_campaign(result: dict) -> dict:
    """A campaign-shaped result ({"runs", "provenance", "probe"}) from either kind of results file:
    a single run (one policy, terrain and noise case) becomes one run entry."""
    if "runs" in result:
        return result
    p = result["provenance"]
    run = {
        "policy": Path(p["policy"]).stem,
        "policy_path": p["policy"],
        "terrain": p["terrain"]["name"],
        "noise": NoiseConfig(**p["noise"]).label,
        "summary": result["summary"],
        "episodes": [dict(e, seed=p["seed"], episode=e["index"]) for e in result["episodes"]],
    }
    return {"runs": [run], "provenance": p, "probe": result.get("probe", [])}


def episodes_csv(result: dict) -> bytes:
    """One row per episode of a campaign (or of a single run) result."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, extrasaction="ignore")
    w.writeheader()
    for run in as_campaign(result)["runs"]:
        for e in run["episodes"]:
            w.writerow({"policy": run["policy"], "terrain": run["terrain"], "noise": run["noise"], **e})
    return buf.getvalue().encode()


def write_results(path: Path, result: dict) -> Path:
    """JSON at `path` and the per-episode CSV beside it (same stem); both atomic."""
    from cmr_deploy.fileio import atomic_write_json

    atomic_write_json(path, result)
    csv_path = path.with_suffix(".csv")
    atomic_write_bytes(csv_path, episodes_csv(result))
    return csv_path
