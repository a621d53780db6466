"""A campaign's jobs: one episode each, fully determined by its fields; the worker's bounded caches and
how a batch of jobs runs in one process."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

from cmr_deploy.evaluate.episodes import BATCH, episode_label
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.commands import CommandRanges
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation

NEUTRAL = Perturbation()
CLIP = "clip"  # a job's mode for a motion policy: its clip played (evaluate.motion)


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
    mode: str = RunConfig.mode  # a walker's commands, or "clip": a motion policy's clip, its first `duration` s
    forward_speed: float = RunConfig.forward_speed
    stand_share: float = RunConfig.stand_share  # random mode: the share of zero-command draws
    rrd_part: str | None = None  # record this episode into this .rrd part (see record_campaign)
    recording_id: str | None = None
    record_index: int = 0  # its entity root in the recording: episodes/<record_index>
    perturb: Perturbation = Perturbation()  # the reality-gap axes of this run (sim.perturb)
    motion: str | None = None  # a mimic policy's motion CSV (mode clip), and its rate
    motion_fps: float | None = None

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
        if self.rrd_part or self.mode == CLIP:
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
_CLIPS = Lru(4)  # a motion policy's (env, clip, ids, frames) per setting (evaluate.motion.setup)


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


def clip_run(job: Job):
    """The clip run a job's setting describes (evaluate.motion.ClipRun): its first job.duration s."""
    from cmr_deploy.evaluate.motion import ClipRun

    return ClipRun(episodes=1, seed=job.seed, seconds=job.duration, terrain=job.terrain, difficulty=job.difficulty,
                   noise=None if job.noise.exact else job.noise, perturb=job.perturb,
                   motion=Path(job.motion) if job.motion else None, motion_fps=job.motion_fps)


def _clip_row(job: Job) -> dict:
    """A clip's episode as a campaign row: fall_rate 1 for a fall, the clip's joint error (rad) as its
    tracking error (`tracking_error_lin`, the field the verdict's rule reads), seconds played, power."""
    from cmr_deploy.evaluate import motion

    policy, run = _policy(job), clip_run(job)
    key = (job.policy, job.contract, job.robot, job.terrain, job.difficulty, job.seed, job.noise, job.perturb,
           job.duration, job.motion, job.motion_fps)
    shared = _CLIPS.get(key, lambda: motion.setup(policy, run, Path(job.robot) if job.robot else None))
    m = motion.episode(shared, run, job.episode)
    frames, dt = shared[3], policy.contract.control_dt
    played = frames if m["ended_at_frame"] is None else m["ended_at_frame"]
    err = m["joint_pos_error_rad"]
    return {"policy": Path(job.policy).stem, "terrain": job.terrain, "difficulty": job.difficulty,
            "noise": job.noise.label, "commands": CLIP, "seed": job.seed, "episode": job.episode,
            "fall_rate": 0.0 if m["completed"] else 1.0, "tracking_error_lin": float("nan") if err is None else err,
            "episode_length": run.hold_s + played * dt, "success": float(m["success"]), "distance": 0.0,
            "joint_power": m["joint_power_w"] or 0.0, "clip": m,
            "failure": None if m["completed"] else ("fall" if m["ended"] == "fall" else "tracking lost")}


def run_job(job: Job) -> dict:
    """One episode; environments and sessions are cached per process."""
    from cmr_deploy.evaluate.episodes import run_episode

    if job.mode == CLIP:
        return _clip_row(job)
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
