"""PPO's rollouts: batched G1 groups on their terrains at their curriculum levels (rewards, pushes,
friction, success bookkeeping), and the collector a rollout worker holds."""

from __future__ import annotations

import time

import numpy as np
import torch

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.learn.config import FinetuneConfig, PPOConfig
from cmr_deploy.learn.finetune import build_policy
from cmr_deploy.learn.layout import group_sizes
from cmr_deploy.learn.nn.perceptive import PRIVILEGED
from cmr_deploy.policy.commands import CommandRanges, heading_hold
from cmr_deploy.policy.observation import ObservationBuilder
from cmr_deploy.sim.env import G1Env
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.rewards import AirTime, RewardInputs, reward
from cmr_deploy.sim.sensors import FootSensor
from cmr_deploy.sim.terrain import GOAL, HEADINGS, make_terrain

FORWARD_TERRAINS = ("stairs_up", "stairs_down", "stepping_stones", "balance_beam")


class PPOGroup:
    """`n` environments on one terrain at one curriculum level, with their episodes' bookkeeping."""

    def __init__(self, cfg: FinetuneConfig, contract: PolicyContract, index: int, n: int, level: int):
        self.cfg, self.contract, self.index, self.n = cfg, contract, index, n
        ss = np.random.SeedSequence([cfg.seed, 0x9E, index])
        g, *streams = ss.spawn(1 + n)
        self.rng = np.random.default_rng(g)
        self.noise_rngs = [np.random.default_rng(s) for s in streams]
        self.terrain_name = cfg.terrains[index % len(cfg.terrains)]
        self.forward = self.terrain_name in FORWARD_TERRAINS
        self.outcomes: list[tuple[bool, bool]] = []  # (success, fell) since the last decision
        self.finished: list[tuple[bool, bool]] = []  # (success, fell) since the last report
        self.build(level)

    def build(self, level: int) -> None:
        cfg, n = self.cfg, self.n
        self.level = int(np.clip(level, 0, cfg.levels - 1))
        difficulty = self.level / max(cfg.levels - 1, 1)
        terrain = make_terrain(self.terrain_name, difficulty, cfg.seed + self.index)
        noise = NoiseConfig(alpha_proprio=1.0, alpha_percept=cfg.alpha_percept)
        self.env = env = G1Env(self.contract, terrain, noise=noise, n=n)
        env.noise.proprio_gain = np.zeros(n)
        env.model.geom_friction[:, 0] *= self.rng.uniform(*cfg.friction)
        self.clean = ObservationBuilder(self.contract, n)  # the critic's noise-free copy
        self.feet = FootSensor(env.model)
        self.air = AirTime(n, 2, env.dt)
        self.n_steps = int(round(cfg.episode_s / env.dt))
        self.push_every = max(1, int(round(cfg.push_interval_s / env.dt)))
        self.t = np.zeros(n, dtype=np.int64)
        self.push_phase = np.zeros(n, dtype=np.int64)
        self.cmds = np.zeros((n, 3))
        self.direction = np.zeros(n)
        self.start = np.zeros((n, 2))
        self.outcomes = []
        for i in range(n):
            self.reset(i)
        self._feet = self.feet.read(env.datas, env.terrain)  # the feet of the current state

    def reset(self, i: int) -> None:
        cfg, r, env = self.cfg, self.rng, self.env
        self.direction[i] = HEADINGS[int(r.integers(len(HEADINGS)))]
        env.reset(i, self.direction[i] + r.uniform(-0.1, 0.1), r.uniform(-0.05, 0.05, env.n_joints))
        env.noise.proprio_gain[i] = r.uniform(0.0, cfg.alpha_proprio_max)
        if self.forward:
            self.cmds[i] = (r.uniform(*cfg.forward_speed), 0.0, 0.0)
        else:
            lo, hi = CommandRanges().as_array().T
            self.cmds[i] = r.uniform(lo, hi)
        self.clean.reset(i)
        self.air.reset(i)
        self.t[i] = 0
        self.push_phase[i] = int(r.integers(self.push_every))  # pushes staggered over the instances
        self.start[i] = env.base_qpos[i, :2]

    def command(self) -> np.ndarray:
        cmd = self.cmds.copy()
        if self.forward:
            cmd[:, 2] = heading_hold(self.env.heading(), self.direction, (-0.5, 0.5))
        return cmd

    def observe(self, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(actor observation (noisy), critic input (clean observation + privileged state))."""
        env = self.env
        vals = env.sense(cmd)
        obs = env.obs_builder.build(env.perceive(vals, self.noise_rngs))
        clean = self.clean.build(env.perceive(vals, None))
        feet = self._feet
        b = env.base
        height = b.pos[:, 2] - env.terrain.height_at(b.pos[:, 0], b.pos[:, 1])
        priv = np.concatenate([b.lin_vel_body, height[:, None], feet["contact"], feet["height"]], axis=1)
        return obs, np.concatenate([clean, priv.astype(np.float32)], axis=1)

    def step(self, action: np.ndarray, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Act and reward; (reward, done, terms) per instance; finished episodes restart."""

        env = self.env
        last = env.last_action.copy()
        env.step(action)
        self.t += 1
        feet = self.feet.read(env.datas, env.terrain)
        first, air = self.air.step(feet["contact"])
        fell = env.fallen()
        b = env.base
        x = RewardInputs(
            command=cmd,
            lin_vel=b.lin_vel_body,
            ang_vel=b.ang_vel_body,
            gravity=b.projected_gravity,
            base_height=b.pos[:, 2] - env.terrain.height_at(b.pos[:, 0], b.pos[:, 1]),
            torque=env.joint_torque,
            qdot=env.joint_vel,
            action=action,
            last_action=last,
            first_contact=first,
            air_time=air,
            contact=feet["contact"],
            foot_height=feet["height"],
            foot_force_xy=feet["force_xy"],
            foot_force_z=feet["force_z"],
            fell=fell,
        )
        r, parts = reward(x, env.dt)
        done = fell | (self.t >= self.n_steps)
        u = np.stack([np.cos(self.direction), np.sin(self.direction)], axis=1)
        progress = np.sum((env.base_qpos[:, :2] - self.start) * u, axis=1)
        for i in np.flatnonzero(done).tolist():
            ok = (progress[i] >= GOAL) if self.forward else not fell[i]
            self.outcomes.append((bool(ok and not fell[i]), bool(fell[i])))
            self.finished.append(self.outcomes[-1])
            self.reset(i)
        # the next observation's feet: this step's unless an instance restarted (pushes move no foot)
        self._feet = self.feet.read(env.datas, env.terrain) if done.any() else feet
        pushed = ((self.t + self.push_phase) % self.push_every == 0) & ~done
        for i in np.flatnonzero(pushed).tolist():
            d = env.datas[i]
            d.qvel[env.vadr : env.vadr + 2] += self.rng.uniform(-self.cfg.push_velocity, self.cfg.push_velocity, 2)
            env._gather(i)
        return r.astype(np.float32), done, parts

    def curriculum(self) -> None:
        """Promote or demote after `promote_after` episodes (see the module docstring)."""
        if len(self.outcomes) < self.cfg.promote_after:
            return
        succ = np.mean([s for s, _ in self.outcomes])
        falls = np.mean([f for _, f in self.outcomes])
        if succ >= 0.7 and self.level < self.cfg.levels - 1:
            self.build(self.level + 1)
        elif falls >= 0.5 and self.level > 0:
            self.build(self.level - 1)
        else:
            self.outcomes = []


class PPOCollector:
    """A worker's environment groups (`first_group`.. on their curriculum `levels`) and its copy of the
    policy; `rollout(state)` loads the learner's weights and samples cfg.steps steps of every group."""

    def __init__(self, cfg: FinetuneConfig, first_group: int, n_envs: int, levels: list[int]):
        self.cfg = cfg
        self.policy, self.contract = build_policy(cfg)
        self.policy.eval()
        sizes = group_sizes(n_envs, cfg.group)
        self.groups = [PPOGroup(cfg, self.contract, first_group + k, n, levels[k]) for k, n in enumerate(sizes)]
        self.cuts = np.cumsum([0] + sizes).tolist()
        self.E = n_envs
        self.rng = torch.Generator().manual_seed(cfg.seed * 1000 + first_group)

    def rollout(self, state: dict) -> dict:
        w0 = time.perf_counter()
        cfg, policy, contract, groups, cuts, rng = (
            self.cfg,
            self.policy,
            self.contract,
            self.groups,
            self.cuts,
            self.rng,
        )
        T, E = cfg.steps, self.E
        policy.load_state_dict(state)
        D, A = contract.obs_dim, len(contract.action_joints)
        obs = np.zeros((T, E, D), np.float32)
        priv = np.zeros((T + 1, E, D + PRIVILEGED), np.float32)
        act = np.zeros((T, E, A), np.float32)
        mu = np.zeros((T, E, A), np.float32)
        logp = np.zeros((T, E), np.float32)
        rew = np.zeros((T, E), np.float32)
        done = np.zeros((T, E), bool)
        parts: dict[str, float] = {}
        for t in range(T):
            cmds = [g.command() for g in groups]
            for g, c, a, b in zip(groups, cmds, cuts[:-1], cuts[1:]):
                obs[t, a:b], priv[t, a:b] = g.observe(c)
            with torch.inference_mode():
                m = policy(torch.from_numpy(obs[t]))
                std = policy.log_std.exp()
                sample = m + std * torch.randn(m.shape, generator=rng)
                logp[t] = torch.distributions.Normal(m, std).log_prob(sample).sum(-1).numpy()
            mu[t], act[t] = m.numpy(), sample.numpy()
            for g, c, a, b in zip(groups, cmds, cuts[:-1], cuts[1:]):
                rew[t, a:b], done[t, a:b], p = g.step(act[t, a:b], c)
                for k, v in p.items():
                    parts[k] = parts.get(k, 0.0) + v / (T * len(groups))
        episodes = []  # (terrain, level, success, fell) of the episodes that ended in this rollout
        for g, a, b in zip(groups, cuts[:-1], cuts[1:]):
            _, priv[T, a:b] = g.observe(g.command())
            episodes += [(g.terrain_name, g.level, s, f) for s, f in g.finished]
            g.finished = []
            g.curriculum()
        return {
            "obs": obs,
            "priv": priv,
            "act": act,
            "mu": mu,
            "logp": logp,
            "rew": rew,
            "done": done,
            "parts": parts,
            "levels": [g.level for g in groups],
            "terrains": [g.terrain_name for g in groups],
            "episodes": episodes,
            "worker_s": time.perf_counter() - w0,
        }


def worker_collector(cfg_dict: dict, first_group: int, n_envs: int, levels: list[int]) -> PPOCollector:
    """A rollout worker's PPOCollector, built in the worker process from picklable arguments."""
    return PPOCollector(
        FinetuneConfig(**{**cfg_dict, "ppo": PPOConfig(**cfg_dict["ppo"])}), first_group, n_envs, levels
    )
