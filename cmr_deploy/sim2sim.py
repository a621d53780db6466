"""Evaluation runs: episodes of random velocity commands, metrics per episode and summarized, provenance.

Seeds: episode i of a run with seed K draws every random stream (commands, noise) from
SeedSequence([K, i]), so an episode's numbers do not depend on which other episodes run or where.
"""

from __future__ import annotations

import contextlib
import math
import platform
import signal
import subprocess
import sys
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from cmr_deploy import __version__, checks
from cmr_deploy.commands import COMMAND_MODES, MAX_SPEED, CommandRanges, heading_hold, sample_schedule
from cmr_deploy.env import EnvConfig, G1Env
from cmr_deploy.errors import CmrError
from cmr_deploy.fileio import sha256_file
from cmr_deploy.metrics import EpisodeRecord, episode_metrics, summarize
from cmr_deploy.noise import NoiseConfig
from cmr_deploy.policy import OnnxPolicy
from cmr_deploy.robot import DEFAULT_ROBOT
from cmr_deploy.schema import SCHEMA_VERSION
from cmr_deploy.terrain import GOAL, HEADINGS, PAPER_NAMES, TERRAINS, make_terrain

MAX_DURATION = 3600.0  # s: longest episode (and command period) a run accepts
MAX_EPISODES = 100_000


@dataclass
class RunConfig:
    """What one evaluation run does."""

    episodes: int = 8
    duration: float = 20.0  # s of simulated time per episode
    resample: float = 4.0  # s between command draws
    seed: int = 0
    commands: CommandRanges = field(default_factory=CommandRanges)
    terrain: str = "flat"
    difficulty: float = 0.5
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    mode: str = "random"  # commands: "random" (uniform draws) or "forward" (straight, heading hold)
    forward_speed: float = 0.5  # m/s, vx of forward mode
    spawn_yaw_jitter: float = 0.1  # rad: initial yaw = traverse direction + U(-this, this)
    spawn_joint_jitter: float = 0.05  # rad: initial joint positions = default + U(-this, this) each

    def check(self) -> None:
        """Every field in range, named as its CLI option; raises CmrError."""
        checks.integer("--episodes", self.episodes, 1, MAX_EPISODES)
        checks.number("--duration", self.duration, 0.0, MAX_DURATION, lo_open=True)
        checks.number("--resample", self.resample, 0.0, MAX_DURATION, lo_open=True)
        checks.integer("--seed", self.seed, 0, 2**63 - 1)
        checks.number("--difficulty", self.difficulty, 0.0, 1.0)
        if self.mode not in COMMAND_MODES:
            raise CmrError(f"--commands must be one of {', '.join(COMMAND_MODES)}, found '{self.mode}'")
        checks.number("--forward-speed", self.forward_speed, 0.0, MAX_SPEED, lo_open=True)
        checks.number("spawn_yaw_jitter", self.spawn_yaw_jitter, 0.0, math.pi / 4)
        checks.number("spawn_joint_jitter", self.spawn_joint_jitter, 0.0, 0.5)
        self.commands.check()
        self.terrain = PAPER_NAMES.get(self.terrain, self.terrain)
        if self.terrain not in TERRAINS:
            raise CmrError(f"unknown terrain '{self.terrain}' (known: {', '.join(TERRAINS)}, or I..VI)")


@dataclass
class EpisodeResult:
    index: int
    metrics: dict[str, float]
    fell: bool
    failure: str | None  # reason the episode ended early (fall, non-finite action), else None


STOP = threading.Event()  # set by the CLI's SIGINT handler; the episode loop stops at the next step


@contextlib.contextmanager
def stop_on_sigint():
    """Ctrl-C sets STOP instead of raising inside native code (onnxruntime, MuJoCo, Rerun), where a
    KeyboardInterrupt can be swallowed; the episode loop then raises it itself. A second Ctrl-C
    interrupts at once."""

    def handler(signum, frame):
        if STOP.is_set():
            raise KeyboardInterrupt
        STOP.set()

    previous = signal.signal(signal.SIGINT, handler)
    STOP.clear()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        STOP.clear()


def episode_rngs(seed: int, index: int) -> dict[str, np.random.Generator]:
    """Independent named random streams of one episode."""
    ss = np.random.SeedSequence([seed, index])
    names = ("commands", "noise", "init")
    return {n: np.random.default_rng(s) for n, s in zip(names, ss.spawn(len(names)))}


def run_episode(
    env: G1Env,
    policy: OnnxPolicy,
    cfg: RunConfig,
    index: int,
    on_step: Callable | None = None,
    recorder=None,
    record_as: tuple[int, str, str | None] | None = None,
) -> EpisodeResult:
    """One episode of `cfg.duration` seconds; a fall or a non-finite action ends it early.

    Spawn (stream "init"): the traverse direction is one of the terrain's HEADINGS, the initial yaw
    that direction + U(-spawn_yaw_jitter, spawn_yaw_jitter), each joint default + U(-spawn_joint_jitter,
    spawn_joint_jitter). Forward mode commands (forward_speed, 0, heading hold on the traverse direction).

    `on_step(env, obs, action, latent)` is called after every step with views of the policy's
    buffers (valid until the next step: copy what you keep); `recorder` (a RerunRecorder) gets the
    episode as (entity index, tab label, terrain key) `record_as` (default: index, a label from cfg) and
    episode's steps, and what it has is flushed even if the episode is interrupted.
    """
    dt = env.dt
    n_steps = max(1, int(round(cfg.duration / dt)))
    rngs = episode_rngs(cfg.seed, index)
    init = rngs["init"]
    direction = HEADINGS[int(init.integers(len(HEADINGS)))]
    yaw0 = direction + init.uniform(-cfg.spawn_yaw_jitter, cfg.spawn_yaw_jitter)
    env.reset(yaw0, init.uniform(-cfg.spawn_joint_jitter, cfg.spawn_joint_jitter, env.n_joints))
    forward = cfg.mode == "forward"
    if forward:
        cmds = np.zeros((n_steps, 3))
        cmds[:, 0] = cfg.forward_speed
        yaw_range = cfg.commands.yaw
    else:
        cmds = sample_schedule(rngs["commands"], n_steps, max(1, int(round(cfg.resample / dt))), cfg.commands)
    policy.reset()
    rec = EpisodeRecord(n_steps, env.n_joints, env.n_actions)
    rec.start(env.base_qpos, direction)
    fell, failure, result = False, None, None
    if recorder is not None:
        k, label, terrain_key = record_as or (index, episode_label(policy.path.stem, cfg, index), None)
        recorder.begin_episode(k, env, n_steps, policy.latent_dim, label=label, terrain=terrain_key)
    noise_rng, buffer, live = rngs["noise"], policy.input, env.record_sources()
    try:
        for t in range(n_steps):
            if STOP.is_set():
                raise KeyboardInterrupt
            cmd = cmds[t]
            if forward:
                cmd[2] = heading_hold(env.heading(), direction, yaw_range)
            obs = env.observe(cmd, noise_rng, out=buffer)
            action, latent = policy.run()
            if not math.isfinite(float(action.sum())):  # NaN or inf anywhere makes the sum non-finite
                failure = f"non-finite action at t={t * dt:.2f} s"
                break
            env.step(action)
            if live is not None:
                rec.add(cmd, *live, action)
            else:
                rec.add(cmd, env.base_qpos, env.base_qvel, env.joint_torque, env.joint_vel, action)
            if recorder is not None:
                recorder.step(env, latent)
            if on_step is not None:
                on_step(env, obs, action, latent)
            if env.fallen():
                fell, failure = True, f"fall at t={(t + 1) * dt:.2f} s"
                break
        m = episode_metrics(rec, dt, fell or failure is not None, GOAL)
        result = EpisodeResult(index=index, metrics=m, fell=fell, failure=failure)
    finally:
        if recorder is not None:
            recorder.end_episode(record_as[0] if record_as else index, env, result, rec)
    return result


def episode_label(policy: str, cfg: RunConfig, index: int) -> str:
    """How recordings name an episode: policy / terrain and difficulty / noise / seed and episode."""
    terrain = cfg.terrain if cfg.terrain == "flat" else f"{cfg.terrain} d{cfg.difficulty:g}"
    return f"{policy} / {terrain} / noise {cfg.noise.label} / {cfg.mode} / seed {cfg.seed} ep {index}"


def git_commit() -> str | None:
    """The commit of the source tree this package runs from, when it is a git checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5
        )
        if out.returncode != 0:
            return None
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, str]:
    """Versions of the libraries that decide the numbers."""
    import mujoco
    import onnxruntime

    return {
        "cmr_deploy": __version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "onnxruntime": onnxruntime.__version__,
        "platform": platform.platform(),
    }


def robot_provenance(robot: str | Path | None) -> dict:
    """The robot file as results record it: the default robot by its name in the package (no path of
    this machine), another by the path given; with its sha256."""
    path = Path(robot) if robot else DEFAULT_ROBOT
    shown = f"cmr_deploy default ({DEFAULT_ROBOT.name})" if path.resolve() == DEFAULT_ROBOT.resolve() else str(path)
    return {"file": shown, "sha256": sha256_file(path)}


def provenance(policy: OnnxPolicy, cfg: RunConfig, robot: Path) -> dict:
    return {
        "policy": str(policy.path),
        "policy_sha256": sha256_file(policy.path),
        "robot": robot_provenance(robot),
        "contract": policy.contract.to_dict(),
        "config": asdict(cfg),
        "seed": cfg.seed,
        "terrain": {"name": cfg.terrain, "difficulty": cfg.difficulty, "goal": GOAL},
        "commands": cfg.mode,
        "noise": asdict(cfg.noise),
        "versions": versions(),
        "git_commit": git_commit(),
    }


def make_env(contract, cfg: RunConfig, env_cfg: EnvConfig | None = None) -> G1Env:
    """The environment a run configuration describes: its terrain (seeded by the run's seed) and noise."""
    return G1Env(contract, make_terrain(cfg.terrain, cfg.difficulty, cfg.seed), env_cfg or EnvConfig(), cfg.noise)


def evaluate(
    policy: OnnxPolicy,
    cfg: RunConfig,
    env_cfg: EnvConfig | None = None,
    progress: Callable[[int], None] | None = None,
    recorder=None,
) -> dict:
    """Run `cfg.episodes` episodes; return {"summary", "episodes", "provenance"}."""
    cfg.check()
    env_cfg = env_cfg or EnvConfig()
    env = make_env(policy.contract, cfg, env_cfg)
    results = []
    for i in range(cfg.episodes):
        results.append(run_episode(env, policy, cfg, i, recorder=recorder))
        if progress:
            progress(1)
    episodes = [{"index": r.index, **r.metrics, "failure": r.failure} for r in results]
    result = {
        "schema_version": SCHEMA_VERSION,
        "summary": summarize([r.metrics for r in results]),
        "episodes": episodes,
        "notes": env.robot.notes,
        "provenance": provenance(policy, cfg, Path(env_cfg.robot)),
    }
    if recorder is not None:
        recorder.summary(result)
    return result
