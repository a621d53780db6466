"""Evaluation campaigns: policies x terrains x noise cases x seeds x episodes, as independent jobs.

Each job is one episode, fully determined by its fields (terrain from the seed, commands and noise
from SeedSequence([seed, episode])), so its numbers do not depend on which process runs it, on the
worker count or on the episodes batched with it. Consecutive jobs that share an environment (policy,
terrain, seed, noise, commands) run together, up to `episodes.BATCH` at once on one batched
environment (recorded jobs one at a time). Jobs run in this process, in a process pool (`workers`),
or on Ray (`executor="ray"`, the optional `ray` extra), and come back in job order.
"""

from __future__ import annotations

import hashlib
import tempfile
from collections import OrderedDict
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import atomic_write_bytes, sha256_file
from cmr_deploy.core.portable import portable_path
from cmr_deploy.core.progress import bar
from cmr_deploy.evaluate.episodes import BATCH, RunConfig, episode_label
from cmr_deploy.evaluate.metrics import summarize
from cmr_deploy.evaluate.schema import SCHEMA_VERSION
from cmr_deploy.policy.commands import CommandRanges
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation

EXECUTORS = ("process", "ray")
NEUTRAL = Perturbation()


@dataclass(frozen=True)
class Job:
    policy: str
    contract: str | None
    robot: str | None  # None: the default robot, resolved on the node that runs the job
    terrain: str
    difficulty: float
    noise: NoiseConfig
    seed: int
    episode: int
    duration: float
    resample: float
    commands: CommandRanges = field(default_factory=CommandRanges)
    mode: str = "random"
    forward_speed: float = 0.5
    stand_share: float = 0.0  # random mode: the share of zero-command draws
    rrd_part: str | None = None  # record this episode into this .rrd part (see record_campaign)
    recording_id: str | None = None
    record_index: int = 0  # its entity root in the recording: episodes/<record_index>
    perturb: Perturbation = Perturbation()  # the reality-gap axes of this run (sim.perturb)

    @property
    def label(self) -> str:
        """The episode's name in recordings."""
        return episode_label(Path(self.policy).stem, self.run_config(), self.episode)

    @property
    def terrain_key(self) -> str:
        """The terrain's entity name in recordings (world/<key>): one per terrain, difficulty and seed."""
        return f"{self.terrain}_d{self.difficulty:g}_s{self.seed}".replace(".", "p")

    @property
    def group(self) -> tuple:
        return (self.policy, self.terrain, self.difficulty, self.noise.label, self.mode, self.perturb)

    @property
    def batch_key(self) -> tuple | None:
        """Jobs with the same key can share one batched environment (None: this one runs alone)."""
        if self.rrd_part:
            return None
        return (self.policy, self.contract, self.robot, self.run_config())

    def run_config(self) -> RunConfig:
        return RunConfig(
            episodes=1,
            duration=self.duration,
            resample=self.resample,
            seed=self.seed,
            commands=self.commands,
            terrain=self.terrain,
            difficulty=self.difficulty,
            noise=self.noise,
            mode=self.mode,
            forward_speed=self.forward_speed,
            stand_share=self.stand_share,
            perturb=self.perturb,
        )


class Lru:
    """At most `size` values, the least recently used one dropped first (a worker's policies, environments
    and file digests: a long campaign meets many, and consecutive batches reuse the last few)."""

    def __init__(self, size: int):
        self.size = size
        self.items: OrderedDict = OrderedDict()

    def get(self, key, make):
        """The value cached under `key`, else `make()`, cached (dropping the least recently used beyond size)."""
        if key in self.items:
            self.items.move_to_end(key)
            return self.items[key]
        value = make()
        self.items[key] = value
        while len(self.items) > self.size:
            self.items.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self.items)


# per worker process; batches come grouped by environment, so a few of each cover the reuse
# (bench_campaign_memory.py: results/bench_campaign/memory.json, peak RSS over 200 environments)
_POLICIES = Lru(4)  # (policy, contract) -> OnnxPolicy
_ENVS = Lru(8)  # (policy, contract, robot, terrain, difficulty, seed, noise, perturb, batch size) -> G1Env
_FILES = Lru(64)  # ("file", path) -> sha256 of its bytes on this node (Ray)


def _policy(job: Job):
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy

    def make():
        table = read_contract_file(job.contract) if job.contract else None
        return OnnxPolicy(job.policy, table, contract_source=job.contract)

    return _POLICIES.get((job.policy, job.contract), make)


def _env(job: Job, policy, n: int):
    from cmr_deploy.evaluate.episodes import make_env
    from cmr_deploy.sim.env import EnvConfig

    ekey = (job.policy, job.contract, job.robot, job.terrain, job.difficulty, job.seed, job.noise, job.perturb, n)
    env_cfg = EnvConfig(robot=Path(job.robot)) if job.robot else None
    return _ENVS.get(ekey, lambda: make_env(policy.contract, job.run_config(), env_cfg, n))


def _row(job: Job, r) -> dict:
    return {
        "policy": Path(job.policy).stem,
        "terrain": job.terrain,
        "difficulty": job.difficulty,
        "noise": job.noise.label,
        "commands": job.mode,
        "seed": job.seed,
        "episode": job.episode,
        **r.metrics,
        "failure": r.failure,
    }


def run_job(job: Job) -> dict:
    """One episode; environments and sessions are cached per process."""
    from cmr_deploy.evaluate.episodes import run_episode

    policy = _policy(job)
    rec, tag = None, None
    if job.rrd_part:
        from cmr_deploy.evaluate.record import RerunRecorder

        rec = RerunRecorder(rrd=job.rrd_part, recording_id=job.recording_id, send_blueprint=False)
        tag = (job.record_index, job.label, job.terrain_key)
    try:
        r = run_episode(_env(job, policy, 1), policy, job.run_config(), job.episode, recorder=rec, record_as=tag)
    finally:
        if rec is not None:
            rec.close()
    return _row(job, r)


def run_jobs(jobs: list[Job]) -> list[dict]:
    """Jobs of one batch key, on one batched environment (one at a time when the policy cannot batch)."""
    from cmr_deploy.evaluate.episodes import run_episodes

    if len(jobs) == 1 or jobs[0].batch_key is None:
        return [run_job(j) for j in jobs]
    policy = _policy(jobs[0])
    if not policy.batchable:
        return [run_job(j) for j in jobs]
    env = _env(jobs[0], policy, len(jobs))
    results = run_episodes(env, policy, jobs[0].run_config(), [j.episode for j in jobs])
    return [_row(j, r) for j, r in zip(jobs, results)]


def batches(jobs: list[Job], size: int = BATCH) -> list[list[Job]]:
    """Consecutive jobs of one batch key, in runs of at most `size` (job order kept)."""
    out: list[list[Job]] = []
    for j in jobs:
        key = j.batch_key
        if out and key is not None and out[-1][0].batch_key == key and len(out[-1]) < size:
            out[-1].append(j)
        else:
            out.append([j])
    return out


def map_jobs(
    jobs: list[Job], workers: int = 1, executor: str = "process", ray_address: str | None = None, progress: bool = False
) -> list[dict]:
    """Run the jobs, batched (`batches`); rows come back in job order whatever the executor."""
    # with several workers, batches small enough that every worker gets a few: even load
    size = max(1, min(BATCH, -(-len(jobs) // (4 * workers)))) if workers > 1 else BATCH
    chunks = batches(jobs, size)
    with bar(len(jobs), enabled=progress) as pb:
        if executor == "ray":
            return _ray_map(chunks, workers, ray_address, pb)
        if workers <= 1:
            rows = []
            for c in chunks:
                rows.extend(run_jobs(c))
                pb.update(len(c))
            return rows
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("forkserver")) as ex:
            futures = {ex.submit(run_jobs, c): len(c) for c in chunks}
            for f in as_completed(futures):
                pb.update(futures[f])
            return [row for f in futures for row in f.result()]


RAY_RETRIES = 3  # a job whose worker dies is run again (it is deterministic: the same episode comes back)


def _ray_map(chunks: list[list[Job]], workers: int, address: str | None, pb) -> list[dict]:
    """Batches of jobs as Ray tasks. Policy, contract and robot files go to the object store once and are
    written to each worker's cache, so nodes need no shared file system."""
    try:
        import ray
    except ImportError:
        raise CmrError("--executor ray needs ray: pip install 'cmr-deploy[ray]'") from None
    if not ray.is_initialized():
        kw = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        try:
            ray.init(log_to_driver=False, **kw)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise CmrError(f"--ray-address {address}: cannot join the Ray cluster ({one_line(e, 160)})") from None
    paths = {p for c in chunks for j in c for p in (j.policy, j.contract, j.robot) if p}
    files = {p: ray.put(Path(p).read_bytes()) for p in sorted(paths)}
    task = ray.remote(max_retries=RAY_RETRIES)(_run_shipped)
    refs = [task.remote(c, files[c[0].policy], files.get(c[0].contract), files.get(c[0].robot)) for c in chunks]
    size = {r: len(c) for r, c in zip(refs, chunks)}
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        pb.update(sum(size[r] for r in done))
    try:
        return [row for rows in ray.get(refs) for row in rows]
    except ray.exceptions.RayTaskError as e:
        cause = e.cause if isinstance(getattr(e, "cause", None), CmrError) else None
        raise (cause or CmrError(f"a Ray job failed ({one_line(e, 200)})")) from None


def _local_copy(path: str, data: bytes) -> str:
    """A file on this node with `data` and `path`'s name: `path` itself when it holds those bytes,
    else a copy in the node's cache (temporary folder / cmr-deploy-ray / sha256 / name)."""
    digest = hashlib.sha256(data).hexdigest()
    p = Path(path)
    if _FILES.get(("file", path), lambda: sha256_file(p) if p.is_file() else None) == digest:
        return path
    dst = Path(tempfile.gettempdir()) / "cmr-deploy-ray" / digest / p.name
    if not dst.is_file():
        atomic_write_bytes(dst, data)
    return str(dst)


def _run_shipped(chunk: list[Job], policy: bytes, contract: bytes | None, robot: bytes | None) -> list[dict]:
    """A Ray task: run_jobs on this node's copies of the batch's files (one policy, contract and robot)."""
    local = [
        replace(
            job,
            policy=_local_copy(job.policy, policy),
            contract=_local_copy(job.contract, contract) if job.contract else None,
            robot=_local_copy(job.robot, robot) if job.robot else None,
        )
        for job in chunk
    ]
    return run_jobs(local)


def make_jobs(
    policies,
    contract,
    robot,
    terrains,
    noises,
    seeds,
    episodes,
    duration,
    resample,
    difficulties,
    commands=None,
    mode: str = "random",
    forward_speed: float = 0.5,
    perturbs: tuple[Perturbation, ...] = (NEUTRAL,),
    stand_share: float = 0.0,
) -> list[Job]:
    """One job per episode of every policy x terrain x difficulty x noise x perturbation x seed (robot
    None: the default)."""
    return [
        Job(
            policy=str(p),
            contract=str(contract) if contract else None,
            robot=str(robot) if robot else None,
            terrain=t,
            difficulty=float(d),
            noise=n,
            seed=s,
            episode=e,
            duration=duration,
            resample=resample,
            commands=commands or CommandRanges(),
            mode=mode,
            forward_speed=forward_speed,
            stand_share=stand_share,
            perturb=pt,
        )
        for p in policies
        for t in terrains
        for d in difficulties
        for n in noises
        for pt in perturbs
        for s in seeds
        for e in range(episodes)
    ]


def run_campaign(
    jobs: list[Job],
    workers: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: bool = False,
) -> dict:
    """Run every job; summarize per (policy, terrain, difficulty, noise, commands) over seeds and episodes."""
    if executor not in EXECUTORS:
        raise CmrError(f"unknown executor '{executor}' (known: {', '.join(EXECUTORS)})")
    if workers < 1:
        raise CmrError(f"--workers must be >= 1, found {workers}")
    rows = map_jobs(jobs, workers, executor, ray_address, progress)
    groups: dict[tuple, list[dict]] = {}
    for job, row in zip(jobs, rows):
        groups.setdefault(job.group, []).append(row)
    runs = []
    for (pol, terrain, difficulty, noise, mode, perturb), eps in groups.items():
        run = {
            "policy": Path(pol).stem,
            "policy_path": portable_path(pol),  # repository-relative, or the bare name: no machine's paths
            "terrain": terrain,
            "difficulty": difficulty,
            "noise": noise,
            "commands": mode,
            "summary": summarize(eps),
            "episodes": eps,
        }
        if not perturb.neutral:  # the axes away from neutral, by name (sim.perturb)
            run["perturb"] = perturb.changed()
        runs.append(run)
    return {
        "schema_version": SCHEMA_VERSION,
        "runs": runs,
        "provenance": campaign_provenance(jobs, workers, executor),
    }


def record_campaign(jobs: list[Job], rrd: Path, workers: int = 1, progress: bool = False) -> dict:
    """run_campaign with every episode recorded into one .rrd: each job writes its own part (in its
    worker) under one recording id, then the parts and a blueprint with a tab per episode are merged
    (`rerun rrd merge`) and moved into place; an interrupted campaign keeps what it recorded."""
    import shutil
    import subprocess
    import sys
    import uuid

    from cmr_deploy.evaluate.record import EpisodeTab, RerunRecorder, blueprint

    rrd = Path(rrd)
    parts = rrd.with_name(f".{rrd.name}.parts")
    shutil.rmtree(parts, ignore_errors=True)
    parts.mkdir(parents=True)
    rid = str(uuid.uuid4())
    jobs = [
        replace(j, rrd_part=str(parts / f"{k:06d}.rrd"), recording_id=rid, record_index=k) for k, j in enumerate(jobs)
    ]
    result = None
    try:
        result = run_campaign(jobs, workers=workers, progress=progress)
    finally:
        meta = RerunRecorder(rrd=parts / "meta.rrd", recording_id=rid, send_blueprint=False)
        tabs = [EpisodeTab(f"episodes/{j.record_index:03d}", j.label, f"world/{j.terrain_key}") for j in jobs]
        meta.rec.send_blueprint(blueprint(tabs))
        if result is not None:
            meta.campaign_summary(result)
        meta.close()
        # the blueprint first, as in a single run's recording: the viewer applies its 3D eye before the data
        files = [str(parts / "meta.rrd"), *sorted(str(p) for p in parts.glob("0*.rrd"))]
        tmp = rrd.with_name(f".{rrd.name}.partial")
        merged = subprocess.run(
            [sys.executable, "-m", "rerun", "rrd", "merge", *files, "-o", str(tmp)], capture_output=True, text=True
        )
        shutil.rmtree(parts, ignore_errors=True)
        if merged.returncode != 0:
            tmp.unlink(missing_ok=True)
            raise CmrError(f"--rrd {rrd}: merging the episodes' recordings failed ({one_line(merged.stderr, 200)})")
        tmp.replace(rrd)
    return result


def campaign_provenance(jobs: list[Job], workers: int, executor: str) -> dict:
    from cmr_deploy.core import smoke
    from cmr_deploy.evaluate.provenance import contract_source, git_commit, robot_provenance, unpinned, versions

    pols = sorted({j.policy for j in jobs})
    j0 = jobs[0]
    return {
        "policies": {Path(p).stem: {"path": portable_path(p), "sha256": sha256_file(p)} for p in pols},
        "contract_source": contract_source(j0.contract),  # every job's: make_jobs gives them one --contract
        "robot": robot_provenance(j0.robot),
        "terrains": sorted({j.terrain for j in jobs}),
        "difficulties": sorted({j.difficulty for j in jobs}),
        "noise": {j.noise.label: asdict(j.noise) for j in jobs},
        "seeds": sorted({j.seed for j in jobs}),
        "episodes_per_seed": max(j.episode for j in jobs) + 1,
        "duration": j0.duration,
        "resample": j0.resample,
        "commands": sorted({j.mode for j in jobs}),
        "forward_speed": j0.forward_speed,
        "stand_share": j0.stand_share,
        "command_ranges": asdict(j0.commands),
        "workers": workers,
        "executor": executor,
        "versions": versions(),
        "unpinned": unpinned(),  # pinned libraries installed at another version than pyproject.toml's pin
        "smoke": smoke.active(),  # CMR_SMOKE: a smoke run's numbers, no measurement
        "git_commit": git_commit(),
    }
