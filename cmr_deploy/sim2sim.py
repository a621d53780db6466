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

from cmr_deploy import __version__
from cmr_deploy.commands import CommandRanges, sample_schedule
from cmr_deploy.env import EnvConfig, G1Env
from cmr_deploy.errors import CmrError
from cmr_deploy.fileio import sha256_file
from cmr_deploy.metrics import EpisodeRecord, episode_metrics, summarize
from cmr_deploy.noise import NoiseConfig
from cmr_deploy.policy import OnnxPolicy
from cmr_deploy.terrain import PAPER_NAMES, TERRAINS, make_terrain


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

    def check(self) -> None:
        if self.episodes < 1:
            raise CmrError(f"--episodes must be >= 1, found {self.episodes}")
        if not self.duration > 0:
            raise CmrError(f"--duration must be > 0 s, found {self.duration}")
        if not self.resample > 0:
            raise CmrError(f"--resample must be > 0 s, found {self.resample}")
        if not 0.0 <= self.difficulty <= 1.0:
            raise CmrError(f"--difficulty must be in [0, 1], found {self.difficulty}")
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
    env: G1Env, policy: OnnxPolicy, cfg: RunConfig, index: int, on_step: Callable | None = None, recorder=None
) -> EpisodeResult:
    """One episode of `cfg.duration` seconds; a fall or a non-finite action ends it early.

    `on_step(env, obs, action, latent)` is called after every step with views of the policy's
    buffers (valid until the next step: copy what you keep); `recorder` (a RerunRecorder) gets the
    episode's steps, and what it has is flushed even if the episode is interrupted.
    """
    dt = env.dt
    n_steps = max(1, int(round(cfg.duration / dt)))
    rngs = episode_rngs(cfg.seed, index)
    cmds = sample_schedule(rngs["commands"], n_steps, max(1, int(round(cfg.resample / dt))), cfg.commands)
    env.reset()
    policy.reset()
    rec = EpisodeRecord(n_steps, env.n_joints, env.n_actions)
    rec.start(env.base_qpos)
    fell, failure, result = False, None, None
    if recorder is not None:
        recorder.begin_episode(index, env, n_steps, policy.latent_dim)
    noise_rng, buffer, live = rngs["noise"], policy.input, env.record_sources()
    try:
        for t in range(n_steps):
            if STOP.is_set():
                raise KeyboardInterrupt
            cmd = cmds[t]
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
        m = episode_metrics(rec, dt, fell or failure is not None)
        result = EpisodeResult(index=index, metrics=m, fell=fell, failure=failure)
    finally:
        if recorder is not None:
            recorder.end_episode(index, env, result, rec)
    return result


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


def provenance(policy: OnnxPolicy, cfg: RunConfig, robot: Path) -> dict:
    return {
        "policy": str(policy.path),
        "policy_sha256": sha256_file(policy.path),
        "robot": str(robot),
        "robot_sha256": sha256_file(robot),
        "contract": policy.contract.to_dict(),
        "config": asdict(cfg),
        "seed": cfg.seed,
        "terrain": {"name": cfg.terrain, "difficulty": cfg.difficulty},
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
        "summary": summarize([r.metrics for r in results]),
        "episodes": episodes,
        "notes": env.robot.notes,
        "provenance": provenance(policy, cfg, Path(env_cfg.robot)),
    }
    if recorder is not None:
        recorder.summary(result)
    return result
