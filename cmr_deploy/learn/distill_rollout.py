"""DAgger's rollouts: batched G1 groups with the teacher's and the twin student's observations, and the
Collector that steps them with the teacher (and the student) acting, in the learner's process or a worker's."""

from __future__ import annotations

import time

import numpy as np
import torch

from cmr_deploy.learn.config import TrainConfig
from cmr_deploy.learn.layout import Plan, group_terrains
from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig
from cmr_deploy.learn.student_contract import cmr_observation
from cmr_deploy.learn.teacher import Teacher, teacher_contract
from cmr_deploy.policy.commands import CommandRanges, sample_schedule
from cmr_deploy.policy.observation import ObservationBuilder
from cmr_deploy.sim.env import EnvConfig, G1Env
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation
from cmr_deploy.sim.terrain import make_terrain


class DistillGroup:
    """`n` environments of a worker on one terrain (one batched G1Env), with the teacher's and the
    twin student's observation builders. Each instance runs its own episodes: commands, noise
    streams and (with train_alpha_proprio_max) a proprioceptive noise level drawn per episode."""

    def __init__(self, cfg: TrainConfig, student_c, teacher_c, index: int, n: int, terrain: str):
        ss = np.random.SeedSequence([cfg.seed, 0xD1, index])
        g, *streams = ss.spawn(1 + 2 * n)
        self.rng = np.random.default_rng(g)
        self.rng_a = [np.random.default_rng(s) for s in streams[:n]]
        self.rng_b = [np.random.default_rng(s) for s in streams[n:]]
        self.perturb = Perturbation(**cfg.perturb)  # the reality-gap axes training sees (pushes: recoveries)
        self.rng_p = [np.random.default_rng(s) for s in ss.spawn(n)] if not self.perturb.neutral else []
        self.student_c, self.terrain, self.n = student_c, terrain, n
        self.difficulties = (cfg.min_difficulty, cfg.max_difficulty)  # each patch's difficulty ~ U(min, max)
        self.proprio_max = cfg.train_alpha_proprio_max
        self.stand_share = cfg.stand_share
        self.noise = NoiseConfig(
            alpha_proprio=1.0 if self.proprio_max > 0 else 0.0,
            alpha_percept=cfg.train_alpha_percept,
            proprio_terms=tuple(cfg.train_noise_terms),
        )
        self._build(float(self.rng.uniform(*self.difficulties)), cfg.seed + index)
        self.teacher_obs = ObservationBuilder(teacher_c, n)
        self.twin = ObservationBuilder(student_c, n)
        self.n_steps = int(round(cfg.episode_s / self.env.dt))
        self.cmds = np.zeros((n, self.n_steps, 3))
        self.t = np.zeros(n, dtype=np.int64)
        self.rows = np.arange(n)
        self.physics_s = 0.0  # seconds in env.step (MuJoCo's substeps and the state copy), cumulative
        for i in range(n):
            self.reset(i)

    def _build(self, difficulty: float, terrain_seed: int) -> None:
        self.difficulty = difficulty
        terrain = make_terrain(self.terrain, difficulty, terrain_seed)
        self.env = G1Env(self.student_c, terrain, EnvConfig(perturb=self.perturb), noise=self.noise, n=self.n)
        if self.proprio_max > 0:
            self.env.noise.proprio_gain = np.zeros(self.n)

    def renew(self) -> None:
        """A new patch of this group's terrain (its seed and difficulty ~ U(min, max) drawn from the
        group's stream), every episode restarting on it: without it a group keeps one patch and one
        difficulty for the whole run."""
        self._build(float(self.rng.uniform(*self.difficulties)), int(self.rng.integers(1 << 31)))
        for i in range(self.n):
            self.reset(i)

    def reset(self, i: int) -> None:
        if self.proprio_max > 0.0:  # a new proprioceptive noise level per episode: alpha ~ U(0, max)
            self.env.noise.proprio_gain[i] = self.rng.uniform(0.0, self.proprio_max)
        self.env.reset(i)
        if self.rng_p:
            self.env.perturb_episode(i, self.rng_p[i])
        self.teacher_obs.reset(i)
        self.twin.reset(i)
        self.cmds[i] = sample_schedule(
            self.rng, self.n_steps, int(round(4.0 / self.env.dt)), CommandRanges(), self.stand_share
        )
        self.t[i] = 0

    def command(self) -> np.ndarray:
        return self.cmds[self.rows, self.t]

    def observe(self, cmd: np.ndarray):
        """(teacher obs, student obs s_t, twin obs s'_t, body-frame velocity), each (n, .)."""
        env = self.env
        vals = env.sense(cmd)
        t_obs = self.teacher_obs.build(vals)
        s_a = env.obs_builder.build(env.perceive(vals, self.rng_a))
        s_b = self.twin.build(env.perceive(vals, self.rng_b))
        return t_obs, s_a, s_b, env.base.lin_vel_body

    def step(self, action: np.ndarray, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Act on this step's commands `cmd`; (done, fell, planar tracking error) per instance;
        finished episodes restart."""
        t0 = time.perf_counter()
        self.env.step(action)
        self.physics_s += time.perf_counter() - t0
        err = np.linalg.norm(cmd[:, :2] - self.env.base.heading_velocity()[:, :2], axis=1)
        self.t += 1
        fell = self.env.fallen()
        done = fell | (self.t >= self.n_steps)
        for i in np.flatnonzero(done).tolist():
            self.reset(i)
        return done, fell, err


class Collector:
    """The environment groups of one `layout` plan, the teacher, and the student acting with it;
    `rollout` steps them cfg.steps steps and returns the chunk the learner buffers."""

    def __init__(self, cfg: TrainConfig, plan: Plan, model: ActorCritic | None = None):
        self.cfg = cfg
        teacher_c = teacher_contract(cfg.teacher, cfg.teacher_contract)
        student_c = cmr_observation(teacher_c, history=cfg.history)
        # the teacher on all of this process's environments at once (its recurrent state per environment)
        self.teacher = Teacher(cfg.teacher, teacher_c, sum(n for _, n in plan))
        # a worker's own copy of the student (weights sent with each request), or the learner's model
        arch = ArchConfig.from_contract(cfg.method, student_c, memory=cfg.memory)
        self.model = ActorCritic(arch).eval() if model is None else model
        terrain = group_terrains(cfg)
        self.groups = [DistillGroup(cfg, student_c, teacher_c, k, n, terrain[k]) for k, n in plan]
        self.cuts = np.cumsum([0] + [n for _, n in plan]).tolist()
        self.E, self.D, self.A = self.cuts[-1], student_c.obs_dim, len(student_c.action_joints)
        self.t_obs = np.zeros((self.E, teacher_c.obs_dim), np.float32)
        # the student's GRU state per environment (batch-first), zeroed when its episode restarts
        self.h = np.zeros((self.E, 1, cfg.memory), np.float32)
        self.rollouts = 0  # for renew_terrain
        # DART's action noise: its own stream per collector (a plan's first group names it)
        self.noise_rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 0xDA, plan[0][0] if plan else 0]))
        self.taken = np.zeros(self.E, dtype=np.int64)  # steps left of the teacher's takeover, per environment

    def rollout(self, beta: float, weights: np.ndarray | None = None) -> dict:
        """cfg.steps steps of every environment, the executed action beta * teacher + (1 - beta) *
        student (DAgger's mixture; at beta 1 the student's forward pass is skipped), the teacher's
        alone during a takeover (cfg.takeover), plus N(0, action_noise^2) per joint with
        cfg.action_noise (DART); `weights`: the
        student's parameters as one vector (parameters_to_vector order), for a worker's copy."""
        w0 = time.perf_counter()
        T, E, groups, cuts, t_obs = self.cfg.steps, self.E, self.groups, self.cuts, self.t_obs
        memory = self.cfg.memory > 0
        student_acts = beta < 1.0 or memory  # a memory follows the student's observations whoever acts
        if student_acts and weights is not None:
            torch.nn.utils.vector_to_parameters(torch.from_numpy(weights), self.model.parameters())
        s_a = np.zeros((T, E, self.D), np.float32)
        s_b = np.zeros((T, E, self.D), np.float32)
        a_t = np.zeros((T, E, self.A), np.float32)
        v = np.zeros((T, E, 3), np.float32)
        done = np.zeros((T, E), bool)
        falls, err, p0 = 0, 0.0, sum(g.physics_s for g in groups)
        h0, taken = self.h.copy(), 0  # taken: steps this rollout's takeovers executed
        for t in range(T):
            cmds = [g.command() for g in groups]
            for g, c, a, b in zip(groups, cmds, cuts[:-1], cuts[1:]):
                t_obs[a:b], s_a[t, a:b], s_b[t, a:b], v[t, a:b] = g.observe(c)
            a_t[t] = self.teacher(t_obs)
            with torch.inference_mode():
                if student_acts:
                    obs = torch.from_numpy(s_a[t])
                    if memory:
                        mean, h1 = self.model.act_step(obs, torch.from_numpy(self.h))
                        self.h = h1.numpy().copy()
                    else:
                        mean = self.model.act_mean(obs)[0]
                    mean = mean.numpy()
                    act = beta * a_t[t] + (1.0 - beta) * mean
                    if self.cfg.takeover > 0:  # e = |a_student - a_teacher|^2 / A > threshold: the teacher acts
                        e = ((mean - a_t[t]) ** 2).mean(1)
                        self.taken[e > self.cfg.takeover] = self.cfg.takeover_steps
                        on = self.taken > 0
                        act[on] = a_t[t][on]
                        self.taken[on] -= 1
                        taken += int(on.sum())
                else:
                    act = a_t[t]
            if self.cfg.action_noise > 0:  # a_executed = a + N(0, sigma^2 I): DART's disturbance
                act = act + self.cfg.action_noise * self.noise_rng.standard_normal(act.shape).astype(np.float32)
            for g, c, a, b in zip(groups, cmds, cuts[:-1], cuts[1:]):
                d, f, e = g.step(act[a:b], c)
                done[t, a:b] = d
                if self.teacher.recurrent and d.any():  # restarted episodes: the teacher's state from zero
                    self.teacher.reset(a + np.flatnonzero(d))
                if memory and d.any():  # and the student's
                    self.h[a + np.flatnonzero(d)] = 0.0
                self.taken[a + np.flatnonzero(d)] = 0  # a takeover ends with its episode
                falls += int(f.sum())
                err += float(e.sum())
        self.rollouts += 1
        every = self.cfg.renew_terrain
        for k, (g, a, b) in enumerate(zip(groups, cuts[:-1], cuts[1:])):
            # staggered over the groups, so that their episodes do not all restart at once
            if every and (self.rollouts + k * every // len(groups)) % every == 0:
                g.renew()
                done[T - 1, a:b] = True  # the chunk's last step ends these episodes
                self.teacher.reset(np.arange(a, b))
                self.h[a:b] = 0.0
                self.taken[a:b] = 0
        return {
            "s_a": s_a,
            "s_b": s_b,
            "a_t": a_t,
            "v": v,
            "done": done,
            "h0": h0,
            "falls": falls,
            "episodes": int(done.sum()),
            "taken": taken,  # steps the teacher's takeover executed
            "err": err / (T * E),
            "worker_s": time.perf_counter() - w0,
            "physics_s": sum(g.physics_s for g in groups) - p0,
        }


def worker_collector(cfg_dict: dict, plan: Plan) -> Collector:
    """A rollout worker's Collector (built in the worker process from picklable arguments); each request
    there is (beta, weights)."""
    return Collector(TrainConfig(**cfg_dict), plan)
