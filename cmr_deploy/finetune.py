"""PPO fine-tuning of the teacher with the height map: the perceptive teacher, in one file (rsl_rl style).

The actor starts as the blind teacher exactly (`nn.perceptive`: its ONNX weights, plus a height-map
branch whose output layer is zero), with a small trainable action std. Per iteration:
  1. rollout: worker processes step batched G1 groups (`env.G1Env`, one terrain at its curriculum
     level each); the actor samples a ~ N(mu(s), std) on its noisy observation; the reward is
     `rewards.reward` (the legged_gym table); pushes and friction randomize the physics;
  2. update: the asymmetric critic values every state from privileged inputs (the clean observation,
     true base velocity, base height, foot contacts and heights); GAE; `epochs` x `minibatches` PPO
     steps; the actor's step size is KL-adaptive (`nn.ppo`), the critic's fixed (`critic_lr`). The
     first `critic_warmup` iterations train the critic alone, so the actor does not move on an
     untrained baseline. The actor's loss adds an anchor to the blind teacher: anchor_kl x the KL
     from the teacher's action distribution (same std) to the policy's (in `update`). With ~3k
     samples per iteration the surrogate's gradient is mostly noise; without the anchor the policy
     random-walks away from the gait it started with (the second run, checkpoints/README.md); with
     it the policy moves only where the advantages agree. The teacher's own layers learn at
     `trunk_lr_scale` x the actor's rate: 0 (the default) keeps the blind teacher fixed, so the
     policy changes only through the height-map branch (and the std): it can learn to use the map
     but not forget how to walk. (A first run that trained every weight at Adam's step lost its gait
     within 900 iterations: Adam moves every weight by about lr per step, noise gradients included.)
Curriculum per group: after every `n` finished episodes of a group, success rate >= 0.7 promotes it
one difficulty level (the group's terrain is rebuilt), fall rate >= 0.5 demotes it. Success: forward
episodes (hard terrains) reach the terrain's GOAL; random-command episodes (uneven, slope) do not fall.
Episode ends at the time limit are treated as terminal (no bootstrap): a bias on the last ~1/(1 - gamma)
steps of 1000, stated here.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import multiprocessing as mp
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from cmr_deploy import contract as contract_mod
from cmr_deploy.contract import PolicyContract
from cmr_deploy.distill import group_sizes, split_even, stop_workers
from cmr_deploy.errors import CmrError
from cmr_deploy.nn.perceptive import PerceptiveActor, mlp_from_onnx
from cmr_deploy.nn.ppo import PPOConfig, adapt_lr, gae, gaussian_kl, normalize, ppo_loss, value_loss
from cmr_deploy.portable import portable_infos

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
DEFAULT_TEACHER_CONTRACT = ROOT / "tests" / "fixtures" / "teacher_g1_29dof.toml"
FORWARD_TERRAINS = ("stairs_up", "stairs_down", "stepping_stones", "balance_beam")
# group k's terrain is PPO_TERRAINS[k % 8]: with 8 groups, stairs up 3, stairs down 2, the others 1
PPO_TERRAINS = (
    "stairs_up",
    "stairs_down",
    "stepping_stones",
    "uneven",
    "stairs_up",
    "stairs_down",
    "slope",
    "stairs_up",
)
PRIVILEGED = 3 + 1 + 2 + 2  # base linear velocity (body), base height, foot contacts, foot heights


@dataclass
class FinetuneConfig:
    out: str = "checkpoints/teacher_perceptive_g1_29dof.pt"
    teacher: str = str(DEFAULT_TEACHER)
    teacher_contract: str = str(DEFAULT_TEACHER_CONTRACT)
    iterations: int = 100_000
    minutes: float = 0.0
    envs: int = 64
    workers: int = 2
    group: int = 8
    steps: int = 48  # per environment per iteration: 3072 samples with 64 environments
    epochs: int = 5
    minibatches: int = 4
    lr: float = 1e-4  # the actor's initial step size (then KL-adaptive)
    critic_lr: float = 3e-4
    trunk_lr_scale: float = 0.0  # the teacher's layers' step size / the actor's (0: frozen)
    init_std: float = 0.1
    critic_warmup: int = 100
    terrains: list[str] = field(default_factory=lambda: list(PPO_TERRAINS))
    levels: int = 11  # difficulty = level / (levels - 1)
    promote_after: int = 8  # episodes of a group between curriculum decisions
    episode_s: float = 20.0
    forward_speed: tuple[float, float] = (0.3, 0.8)
    push_interval_s: float = 8.0
    push_velocity: float = 0.5  # m/s, U(-this, this) added to the base's planar velocity
    friction: tuple[float, float] = (0.5, 1.25)  # factor on every geom's sliding friction, per group
    alpha_proprio_max: float = 0.0  # U(0, this) per episode: 0 as the students' stage 1, 2 as their stage 2
    alpha_percept: float = 1.0
    seed: int = 0
    save_every: int = 50
    log_every: int = 5
    anchor_kl: float = 0.2  # weight of the KL to the blind teacher's action distribution
    # no entropy bonus: it only widened the std (0.100 -> 0.107 in 270 actor iterations), i.e. more falls
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig(lr_min=1e-6, entropy_coef=0.0))


class PerceptivePolicy(nn.Module):
    """Actor (teacher + height-map branch) on obs = [teacher obs, height map]; critic on privileged inputs."""

    def __init__(self, teacher: nn.Sequential, blind_dim: int, map_dim: int, init_std: float):
        super().__init__()
        self.blind_dim = blind_dim
        self.actor = PerceptiveActor(teacher, map_dim)
        act_dim = teacher[-1].out_features
        self.log_std = nn.Parameter(torch.full((act_dim,), float(np.log(init_std))))
        dims, layers = [blind_dim + map_dim + PRIVILEGED, 512, 256, 128], []
        for a, b in zip(dims[:-1], dims[1:]):
            layers += [nn.Linear(a, b), nn.ELU()]
        self.critic = nn.Sequential(*layers, nn.Linear(dims[-1], 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The deterministic action (what exports)."""
        return self.actor(obs[..., : self.blind_dim], obs[..., self.blind_dim :])

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        mu = self(obs)
        return torch.distributions.Normal(mu, self.log_std.exp().expand_as(mu))

    def value(self, privileged: torch.Tensor) -> torch.Tensor:
        return self.critic(privileged).squeeze(-1)


def layer_spec(net: nn.Sequential) -> list[list]:
    """The teacher MLP's layers as plain data: ["Linear", in, out] or [activation, alpha or None]."""
    spec = []
    for m in net:
        if isinstance(m, nn.Linear):
            spec.append(["Linear", m.in_features, m.out_features])
        else:
            spec.append([type(m).__name__, float(m.alpha) if isinstance(m, nn.ELU) else None])
    return spec


def mlp_from_spec(spec: list[list], where: str) -> nn.Sequential:
    layers: list[nn.Module] = []
    for entry in spec:
        name = entry[0] if isinstance(entry, list) and entry else None
        if name == "Linear" and len(entry) == 3:
            layers.append(nn.Linear(int(entry[1]), int(entry[2])))
        elif name in ("ELU", "ReLU", "Tanh"):
            layers.append(nn.ELU(alpha=entry[1]) if name == "ELU" and entry[1] is not None else getattr(nn, name)())
        else:
            raise CmrError(f"{where}: 'cmr.arch.layers' entry {entry!r} is not a Linear or an activation")
    return nn.Sequential(*layers)


def load_perceptive(obj: dict, where: str) -> tuple[PerceptivePolicy, PolicyContract]:
    """Rebuild a perceptive teacher from its checkpoint dict (`finetune`'s format)."""
    meta = obj["cmr"]
    arch = meta.get("arch") or {}
    for key in ("layers", "map_dim", "blind_dim"):
        if key not in arch:
            raise CmrError(f"{where}: missing key 'cmr.arch.{key}'")
    contract = contract_mod.from_dict(meta["contract"])
    net = mlp_from_spec(arch["layers"], where)
    policy = PerceptivePolicy(net, int(arch["blind_dim"]), int(arch["map_dim"]), 0.1)
    try:
        policy.load_state_dict(obj["model_state_dict"])
    except (KeyError, RuntimeError) as e:
        raise CmrError(f"{where}: weights do not fit the perceptive teacher ({str(e).splitlines()[0]})") from None
    return policy.eval(), contract


def build_policy(cfg: FinetuneConfig) -> tuple[PerceptivePolicy, PolicyContract]:
    teacher_c = contract_mod.load_toml(cfg.teacher_contract)
    pc = contract_mod.perceptive_observation(teacher_c)
    net = mlp_from_onnx(cfg.teacher)
    if net[0].in_features != teacher_c.obs_dim:
        raise CmrError(f"{cfg.teacher}: input {net[0].in_features}, contract {teacher_c.obs_dim}")
    return PerceptivePolicy(net, teacher_c.obs_dim, pc.term_dim("height_map"), cfg.init_std), pc


# ------------------------------------------------------------------------------------------ rollout
class _Group:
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
        from cmr_deploy.env import G1Env
        from cmr_deploy.noise import NoiseConfig
        from cmr_deploy.observation import ObservationBuilder
        from cmr_deploy.rewards import AirTime
        from cmr_deploy.sensors import FootSensor
        from cmr_deploy.terrain import make_terrain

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
        from cmr_deploy.commands import CommandRanges
        from cmr_deploy.terrain import HEADINGS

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
        from cmr_deploy.commands import heading_hold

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
        from cmr_deploy.rewards import RewardInputs, reward
        from cmr_deploy.terrain import GOAL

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


def _worker(conn, cfg_dict: dict, first_group: int, n_envs: int, levels: list[int]) -> None:
    torch.set_num_threads(1)
    cfg = FinetuneConfig(**{**cfg_dict, "ppo": PPOConfig(**cfg_dict["ppo"])})
    policy, contract = build_policy(cfg)
    policy.eval()
    sizes = group_sizes(n_envs, cfg.group)
    groups = [_Group(cfg, contract, first_group + k, n, levels[k]) for k, n in enumerate(sizes)]
    cuts = np.cumsum([0] + sizes).tolist()
    T, E = cfg.steps, n_envs
    rng = torch.Generator().manual_seed(cfg.seed * 1000 + first_group)
    while True:
        msg = conn.recv()
        if msg is None:
            break
        w0 = time.perf_counter()
        policy.load_state_dict(msg)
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
        conn.send(
            {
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
        )


# ------------------------------------------------------------------------------------------ update
def update(
    policy: PerceptivePolicy, opt, batch: dict, cfg: FinetuneConfig, lr: float, actor: bool, teacher: nn.Module
) -> tuple[float, dict]:
    """GAE and `epochs` x `minibatches` PPO steps (value loss only when not `actor`); returns the new lr.
    `teacher`: the blind teacher's MLP (frozen), for the anchor."""
    pc = cfg.ppo
    obs = torch.from_numpy(batch["obs"])
    priv = torch.from_numpy(batch["priv"])
    T, E = batch["rew"].shape
    with torch.no_grad():
        values = policy.value(priv.reshape(-1, priv.shape[-1])).reshape(T + 1, E)
    adv, ret = gae(
        torch.from_numpy(batch["rew"]), values[:T], torch.from_numpy(batch["done"]), values[T], pc.gamma, pc.lam
    )
    flat = {
        "obs": obs.reshape(T * E, -1),
        "priv": priv[:T].reshape(T * E, -1),
        "act": torch.from_numpy(batch["act"]).reshape(T * E, -1),
        "mu": torch.from_numpy(batch["mu"]).reshape(T * E, -1),
        "logp": torch.from_numpy(batch["logp"]).reshape(-1),
        "adv": adv.reshape(-1),
        "ret": ret.reshape(-1),
        "val": values[:T].reshape(-1),
    }
    if actor and cfg.anchor_kl > 0:
        with torch.no_grad():
            flat["mu_teacher"] = teacher(flat["obs"][:, : policy.blind_dim])
    std_old = policy.log_std.detach().exp()
    n = T * E
    logs: dict[str, list[float]] = {}
    for _ in range(cfg.epochs):
        perm = torch.randperm(n)
        for mb in perm.chunk(cfg.minibatches):
            b = {k: v[mb] for k, v in flat.items()}
            value = policy.value(b["priv"])
            if actor:
                dist = policy.distribution(b["obs"])
                loss, terms = ppo_loss(dist, value, b["act"], b["logp"], b["val"], normalize(b["adv"]), b["ret"], pc)
                # anchor = E[KL(N(mu_teacher, std) || N(mu, std))] = E[sum_j (mu_j - mu_teacher_j)^2 / (2 std_j^2)]
                if cfg.anchor_kl > 0:  # (std detached)
                    var = dist.stddev.detach().pow(2)
                    anchor = ((dist.mean - b["mu_teacher"]).pow(2) / (2.0 * var)).sum(-1).mean()
                    loss = loss + cfg.anchor_kl * anchor
                    terms["anchor"] = float(anchor.detach())
                with torch.no_grad():
                    kl = float(gaussian_kl(b["mu"], std_old.expand_as(b["mu"]), dist.mean, dist.stddev))
                lr = adapt_lr(lr, kl, pc)
                terms["kl"] = kl
            else:
                loss = pc.value_coef * value_loss(value, b["val"], b["ret"], pc.clip)
                terms = {"value": float(loss.detach())}
            set_step_sizes(opt, lr, cfg)
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
            opt.step()
            for k, v in terms.items():
                logs.setdefault(k, []).append(v)
    return lr, {k: float(np.mean(v)) for k, v in logs.items()}


def make_optimizer(policy: PerceptivePolicy, cfg: FinetuneConfig) -> torch.optim.Adam:
    """Adam with three groups: the teacher's layers (lr x trunk_lr_scale; none when frozen), the new
    parts of the actor (height-map branch, log std; lr), the critic (critic_lr)."""
    trunk = [*policy.actor.first.parameters(), *policy.actor.rest.parameters()]
    for p in trunk:
        p.requires_grad_(cfg.trunk_lr_scale > 0)
    groups = [
        {"name": "actor", "scale": 1.0, "params": [*policy.actor.branch.parameters(), policy.log_std]},
        {"name": "critic", "scale": 1.0, "params": list(policy.critic.parameters())},
    ]
    if cfg.trunk_lr_scale > 0:
        groups.append({"name": "trunk", "scale": cfg.trunk_lr_scale, "params": trunk})
    opt = torch.optim.Adam(groups, lr=cfg.lr)
    set_step_sizes(opt, cfg.lr, cfg)
    return opt


def set_step_sizes(opt: torch.optim.Adam, lr: float, cfg: FinetuneConfig) -> None:
    """The actor's groups at lr x their scale (the KL-adaptive lr), the critic at its fixed critic_lr."""
    for g in opt.param_groups:
        g["lr"] = g["scale"] * lr if g["name"] != "critic" else cfg.critic_lr


# ------------------------------------------------------------------------------------------ main loop
def finetune(cfg: FinetuneConfig, resume: bool = False, echo=print) -> dict:
    """Run PPO fine-tuning; write the checkpoint (and its resumable state every save_every iterations)."""
    from cmr_deploy.fileio import atomic_write_bytes

    for p in (cfg.teacher, cfg.teacher_contract):
        if not Path(p).is_file():
            raise CmrError(f"file not found: {p}")
    torch.manual_seed(cfg.seed)
    policy, contract = build_policy(cfg)
    # the anchor's reference: the blind teacher as read, never trained (a copy, not a second read)
    teacher = copy.deepcopy(nn.Sequential(policy.actor.first, *policy.actor.rest)).eval().requires_grad_(False)
    opt = make_optimizer(policy, cfg)
    out = Path(cfg.out)
    state_path = out.with_suffix(".state.pt")
    per = split_even(cfg.envs, cfg.workers)
    n_groups = [len(group_sizes(n, cfg.group)) for n in per]
    it0, samples, wall0, lr, history = 0, 0, 0.0, cfg.lr, []
    levels = [[0] * k for k in n_groups]
    src = state_path if state_path.is_file() else out  # the checkpoint holds the same (committed; the state is not)
    if resume and src.is_file():
        from cmr_deploy.nn.checkpoint import read

        st = read(src)
        policy.load_state_dict(st["model_state_dict"])
        opt.load_state_dict(st["optimizer_state_dict"])
        inf = st["infos"]
        it0, samples, wall0, lr = st["iter"], inf["samples"], inf["wall_s"], inf["lr"]
        levels, history = inf["levels"], json.loads(inf["history"])
        echo(f"resumed from {src} at iteration {it0}")
    ctx = mp.get_context("spawn")
    pipes, procs, first = [], [], 0
    cfg_dict = dataclasses.asdict(cfg)
    for w, n in enumerate(per):
        a, b = ctx.Pipe()
        p = ctx.Process(target=_worker, args=(b, cfg_dict, first, n, levels[w]), daemon=True)
        p.start()
        pipes.append(a)
        procs.append(p)
        first += n_groups[w]
    t_start = time.time() - wall0
    it, last = it0, {}
    ended: list = []  # episodes ended since the last log line

    def save(path: Path, it: int) -> None:
        import io

        infos = portable_infos(
            {
                "samples": samples,
                "wall_s": round(time.time() - t_start, 1),
                "lr": lr,
                "levels": levels,
                "history": json.dumps(history),
                "config": dataclasses.asdict(cfg),
                "command": " ".join(sys.argv),
                "final": last,
            }
        )
        buf = io.BytesIO()
        torch.save(
            {
                "model_state_dict": policy.state_dict(),
                "optimizer_state_dict": opt.state_dict(),
                "iter": it,
                "infos": infos,
                "cmr": {"format": 1, "arch": arch, "contract": contract.to_dict()},
            },
            buf,
        )
        atomic_write_bytes(path, buf.getvalue())

    arch = {
        "method": "perceptive-teacher",
        "layers": layer_spec(nn.Sequential(policy.actor.first, *policy.actor.rest)),
        "blind_dim": policy.blind_dim,
        "map_dim": contract.term_dim("height_map"),
    }
    torch.set_num_threads(2)
    try:
        for it in range(it0, cfg.iterations):
            state = {k: v.detach().clone() for k, v in policy.state_dict().items()}
            t0 = time.perf_counter()
            for pipe in pipes:
                pipe.send(state)
            res = [pipe.recv() for pipe in pipes]
            t1 = time.perf_counter()
            batch = {
                k: np.concatenate([r[k] for r in res], axis=1) for k in ("obs", "act", "mu", "logp", "rew", "done")
            }
            batch["priv"] = np.concatenate([r["priv"] for r in res], axis=1)
            samples += batch["rew"].size
            levels = [r["levels"] for r in res]
            policy.train()
            lr, terms = update(policy, opt, batch, cfg, lr, actor=it >= cfg.critic_warmup, teacher=teacher)
            by_terrain: dict[str, list[int]] = {}
            for r in res:
                for name, lv in zip(r["terrains"], r["levels"]):
                    by_terrain.setdefault(name, []).append(lv)
                ended += r["episodes"]
            last = {
                **terms,
                "reward": float(batch["rew"].mean()),
                "done_rate": float(batch["done"].mean()),
                "lr": lr,
                "std": float(policy.log_std.detach().exp().mean()),
                **{f"level_{k}": float(np.mean(v)) for k, v in by_terrain.items()},
                "collect_per_s": batch["rew"].size / max(max(r["worker_s"] for r in res), 1e-9),
                "update_s": time.perf_counter() - t1,
                "rollout_s": t1 - t0,
            }
            wall = time.time() - t_start
            if it % cfg.log_every == 0 or it == cfg.iterations - 1:
                for name in by_terrain:  # success and falls of the episodes ended since the last line
                    mine = [(s, f) for t, _, s, f in ended if t == name]
                    if mine:
                        last[f"success_{name}"] = float(np.mean([s for s, _ in mine]))
                        last[f"falls_{name}"] = float(np.mean([f for _, f in mine]))
                ended = []
                history.append({"iter": it, "samples": samples, "wall_s": round(wall, 1), **last})
                echo(
                    f"[ppo] it {it + 1}/{cfg.iterations} samples {samples} "
                    + " ".join(f"{k} {v:.4g}" for k, v in last.items())
                )
            if cfg.save_every and (it + 1) % cfg.save_every == 0:
                save(state_path, it + 1)
            if cfg.minutes and wall > cfg.minutes * 60:
                echo(f"[ppo] time budget of {cfg.minutes} min reached at iteration {it + 1}")
                break
    finally:
        stop_workers(pipes, procs)
    save(out, it + 1)
    save(state_path, it + 1)
    return {"iterations": it + 1, "samples": samples, "wall_s": round(time.time() - t_start, 1), "final": last}
