"""Evaluation runs: episodes of random velocity commands, metrics per episode and summarized, provenance.

Seeds: episode i of a run with seed K draws every random stream (commands, noise) from
SeedSequence([K, i]), so an episode's numbers do not depend on which other episodes run or where.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from cmr_deploy.core import smoke
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import sha256_file
from cmr_deploy.core.portable import portable_path
from cmr_deploy.evaluate.metrics import RecordBatch, episode_metrics, summarize
from cmr_deploy.evaluate.provenance import contract_source, git_commit, robot_provenance, unpinned, versions
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.evaluate.schema import SCHEMA_VERSION
from cmr_deploy.policy.commands import heading_hold, mode_schedule
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig, G1Env
from cmr_deploy.sim.terrain import GOAL, HEADINGS, make_terrain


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
    names = ("commands", "noise", "init", "perturb")  # a new name goes last: the others' streams stay
    return {n: np.random.default_rng(s) for n, s in zip(names, ss.spawn(len(names)))}


class _Slots:
    """The episodes running on an environment's instances: which episode each instance holds, its
    spawn direction, commands and noise stream; an instance that finishes takes the next index."""

    def __init__(self, env: G1Env, policy: OnnxPolicy, cfg: RunConfig, indices: list[int]):
        self.env, self.policy, self.cfg = env, policy, cfg
        self.n_steps = max(1, int(round(cfg.duration / env.dt)))
        self.queue = list(indices)[::-1]  # next episode at the end
        n = env.n
        self.index = np.full(n, -1)
        self.active = np.zeros(n, dtype=bool)
        self.direction = np.zeros(n)
        self.cmds = np.zeros((n, self.n_steps + 1, 3))  # one more step: an idle instance's t is n_steps
        self.noise: list[np.random.Generator] = [np.random.default_rng(0)] * n
        self.rec = RecordBatch(n, self.n_steps, env.n_joints, env.n_actions)

    def start(self, i: int) -> bool:
        """Instance i begins the next queued episode (False when none is left).

        Spawn (stream "init"): the traverse direction is one of the terrain's HEADINGS, the initial
        yaw that direction + U(-spawn_yaw_jitter, spawn_yaw_jitter), each joint default +
        U(-spawn_joint_jitter, spawn_joint_jitter)."""
        self.active[i] = bool(self.queue)
        if not self.queue:
            return False
        env, cfg = self.env, self.cfg
        index = self.queue.pop()
        rngs = episode_rngs(cfg.seed, index)
        init = rngs["init"]
        direction = HEADINGS[int(init.integers(len(HEADINGS)))]
        yaw0 = direction + init.uniform(-cfg.spawn_yaw_jitter, cfg.spawn_yaw_jitter)
        env.reset(i, yaw0, init.uniform(-cfg.spawn_joint_jitter, cfg.spawn_joint_jitter, env.n_joints))
        if cfg.mode == "forward":
            self.cmds[i] = (cfg.forward_speed, 0.0, 0.0)
        else:
            self.cmds[i, :-1] = mode_schedule(
                cfg.mode, rngs["commands"], self.n_steps, max(1, int(round(cfg.resample / env.dt))), cfg.commands,
                cfg.stand_share,
            )
            self.cmds[i, -1] = self.cmds[i, -2]
        self.policy.reset(i)
        env.perturb_episode(i, rngs["perturb"])
        self.index[i], self.direction[i], self.noise[i] = index, direction, rngs["noise"]
        self.rec.start(i, env.base_qpos[i], direction)
        return True

    def command(self, live=None) -> np.ndarray:
        """The step's (n, 3) commands: the mode's schedule (forward: with the heading hold), or `live`'s."""
        if live is not None:
            return np.asarray(live.command(self.env), float).reshape(1, 3)
        cmd = self.cmds[np.arange(self.env.n), self.rec.t]
        if self.cfg.mode == "forward":
            cmd[:, 2] = heading_hold(self.env.heading(), self.direction, self.cfg.commands.yaw)
        return cmd


def run_episodes(
    env: G1Env,
    policy: OnnxPolicy,
    cfg: RunConfig,
    indices: list[int],
    on_step: Callable | None = None,
    recorder=None,
    record_as: tuple[int, str, str | None] | None = None,
    on_result: Callable[[EpisodeResult], None] | None = None,
    live=None,
) -> list[EpisodeResult]:
    """Episodes `indices` of `cfg.duration` seconds on the env's n instances (the policy is bound
    for n), results in the order of `indices`; a fall or a non-finite action ends one early and its instance takes
    the next index. Forward mode commands (forward_speed, 0, heading hold on the traverse direction).

    With n = 1 (a single episode at a time): `on_step(env, obs, action, latent)` is called after
    every step with views of the policy's buffers (valid until the next step: copy what you keep);
    `recorder` (a RerunRecorder) gets the episode as (entity index, tab label, terrain key)
    `record_as` (default: index, a label from cfg) and its steps, and what it has is flushed even if
    the episode is interrupted. `on_result` is called as each episode ends. `live` (n = 1: a person at the
    viewer, or a replay of one, `evaluate.drive`) gives each step's command, `live.command(env)` (vx, vy,
    yaw), in place of the mode's, and ends the episode early when `live.ended()`.
    """
    if (on_step is not None or recorder is not None or live is not None) and env.n != 1:
        raise CmrError("per-step callbacks and recording run one episode at a time (an environment of n = 1)")
    if policy.n != env.n:
        policy.set_batch(env.n)
    sl = _Slots(env, policy, cfg, indices)
    dt, n_steps, rec = env.dt, sl.n_steps, sl.rec
    results: dict[int, EpisodeResult] = {}
    buffer = policy.input

    def begin(i: int) -> None:
        if sl.start(i) and recorder is not None:
            k = sl.index[i]
            key, label, terrain_key = record_as or (k, episode_label(policy.path.stem, cfg, k), None)
            recorder.begin_episode(key, env, n_steps, policy.latent_dim, label=label, terrain=terrain_key)

    def finish(i: int, fell: bool, failure: str | None) -> None:
        r = sl.rec.episode(i)
        m = episode_metrics(r, dt, fell or failure is not None, GOAL)
        res = EpisodeResult(index=int(sl.index[i]), metrics=m, fell=fell, failure=failure)
        results[res.index] = res
        if recorder is not None:
            recorder.end_episode(record_as[0] if record_as else res.index, env, res, r)
        if on_result is not None:
            on_result(res)
        begin(i)

    for i in range(env.n):
        begin(i)
    running, all_active = bool(sl.active.any()), bool(sl.active.all())
    try:
        while running:
            if STOP.is_set():
                raise KeyboardInterrupt
            cmd = sl.command(live)
            obs = env.observe(cmd, sl.noise, out=buffer)
            action, latent = policy.run()
            # the common step: every instance active, every action finite (NaN or inf anywhere makes a sum non-finite)
            every = all_active and bool(np.isfinite(action.sum()))
            finite = None if every else np.isfinite(action.sum(axis=1))
            moving = None if every else sl.active & finite  # None: all
            env.step(action, moving)
            rec.add(moving, cmd, env.base_qpos, env.base_qvel, env.joint_torque, env.joint_vel, action)
            if every or moving[0]:
                _observe_first(env, obs, action, latent, recorder, on_step)
            fallen, over = env.fallen(), (rec.t >= n_steps) | (live is not None and live.ended())
            if every:
                if not (fallen | over).any():
                    continue
                finite = moving = np.ones(env.n, dtype=bool)
            fell = fallen & moving
            _end(sl, finite, fell, over & moving & ~fell, dt, finish)
            running, all_active = bool(sl.active.any()), bool(sl.active.all())
    finally:
        if recorder is not None and sl.active[0]:  # interrupted: flush what the recorder has
            recorder.end_episode(record_as[0] if record_as else int(sl.index[0]), env, None, sl.rec.episode(0))
    return [results[i] for i in indices]


def _observe_first(env: G1Env, obs, action, latent, recorder, on_step) -> None:
    """Instance 0's step to the recorder and the per-step callback (both run with n = 1)."""
    z = None if latent is None else latent[0]
    if recorder is not None:
        recorder.step(env, z)
    if on_step is not None:
        on_step(env, obs[0], action[0], z)


def _end(sl: _Slots, finite: np.ndarray, fell: np.ndarray, over: np.ndarray, dt: float, finish) -> None:
    """End each instance whose action was non-finite, that fell, or whose episode ran its course."""
    t = sl.rec.t
    for i in np.flatnonzero(sl.active & ~finite).tolist():
        finish(i, False, f"non-finite action at t={t[i] * dt:.2f} s")
    for i in np.flatnonzero(fell).tolist():
        finish(i, True, f"fall at t={t[i] * dt:.2f} s")
    for i in np.flatnonzero(over).tolist():
        finish(i, False, None)


def run_episode(
    env: G1Env,
    policy: OnnxPolicy,
    cfg: RunConfig,
    index: int,
    on_step: Callable | None = None,
    recorder=None,
    record_as: tuple[int, str, str | None] | None = None,
    live=None,
) -> EpisodeResult:
    """Episode `index` alone (an environment and policy of n = 1); see `run_episodes`."""
    return run_episodes(env, policy, cfg, [index], on_step, recorder, record_as, live=live)[0]


def episode_label(policy: str, cfg: RunConfig, index: int) -> str:
    """How recordings name an episode: policy / terrain and difficulty / noise / seed and episode."""
    terrain = cfg.terrain if cfg.terrain == "flat" else f"{cfg.terrain} d{cfg.difficulty:g}"
    return f"{policy} / {terrain} / noise {cfg.noise.label} / {cfg.mode} / seed {cfg.seed} ep {index}"


def provenance(policy: OnnxPolicy, cfg: RunConfig, robot: Path) -> dict:
    return {
        "policy": portable_path(policy.path),  # repository-relative, or the bare name: no machine's paths
        "policy_sha256": sha256_file(policy.path),
        "robot": robot_provenance(robot),
        "contract": policy.contract.to_dict(),  # the content; where it came from is contract_source
        "contract_source": contract_source(policy.contract_source),
        "config": asdict(cfg),
        "seed": cfg.seed,
        "terrain": {"name": cfg.terrain, "difficulty": cfg.difficulty, "goal": GOAL},
        "commands": cfg.mode,
        "noise": asdict(cfg.noise),
        "versions": versions(),
        "unpinned": unpinned(),  # pinned libraries installed at another version than pyproject.toml's pin
        "smoke": smoke.active(),  # CMR_SMOKE: a smoke run's numbers, no measurement
        "git_commit": git_commit(),
    }


def make_env(contract, cfg: RunConfig, env_cfg: EnvConfig | None = None, n: int = 1) -> G1Env:
    """The environment a run configuration describes: its terrain (seeded by the run's seed) and
    noise, with n instances."""
    env_cfg = replace(env_cfg or EnvConfig(), perturb=cfg.perturb)
    return G1Env(contract, make_terrain(cfg.terrain, cfg.difficulty, cfg.seed), env_cfg, cfg.noise, n)


BATCH = 16  # episodes run at once in one process (per-step Python and policy costs shared)


def batch_size(policy: OnnxPolicy, episodes: int, recorder=None, batch: int = BATCH) -> int:
    """Instances per environment: one when recording or when the policy cannot batch, else up to `batch`."""
    if recorder is not None or not policy.batchable:
        return 1
    return max(1, min(batch, episodes))


def evaluate(
    policy: OnnxPolicy,
    cfg: RunConfig,
    env_cfg: EnvConfig | None = None,
    progress: Callable[[int], None] | None = None,
    recorder=None,
    batch: int = BATCH,
) -> dict:
    """Run `cfg.episodes` episodes, up to `batch` at once (their results are the ones they have alone);
    return {"summary", "episodes", "provenance"}."""
    cfg.check()
    env_cfg = env_cfg or EnvConfig()
    n = batch_size(policy, cfg.episodes, recorder, batch)
    env = make_env(policy.contract, cfg, env_cfg, n)
    results = run_episodes(
        env,
        policy,
        cfg,
        list(range(cfg.episodes)),
        recorder=recorder,
        on_result=(lambda r: progress(1)) if progress else None,
    )
    result = result_of(policy, cfg, env, env_cfg, results)
    if recorder is not None:
        recorder.summary(result)
    return result


def result_of(policy: OnnxPolicy, cfg: RunConfig, env: G1Env, env_cfg: EnvConfig, results: list) -> dict:
    """A single run's results: {"schema_version", "summary", "episodes", "notes", "provenance"}."""
    return {
        "schema_version": SCHEMA_VERSION,
        "summary": summarize([r.metrics for r in results]),
        "episodes": [{"index": r.index, **r.metrics, "failure": r.failure} for r in results],
        "notes": env.robot.notes,
        "provenance": provenance(policy, cfg, Path(env_cfg.robot)),
    }
