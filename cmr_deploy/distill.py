"""Training the shipped students: DAgger from a teacher ONNX policy, with each method's own losses.

The algorithm in one file (rsl_rl style). Per iteration:
  1. rollout: worker processes step their G1 environments (the same `G1Env` as cmr-sim2sim: robot,
     terrains, command sampling, noise). In every state the teacher acts on its own clean
     observation; the student sees the CMR observation with training noise (alpha 1 on perception
     only, as the paper trains), twice, with independent noise draws (s_t and s'_t). The executed
     action is beta * a_teacher + (1 - beta) * a_student, beta decaying from 1 to 0; every visited
     state is labelled with the teacher's action.
  2. update: minibatches from the aggregated dataset (a ring buffer of rollout chunks), loss =
     imitation MSE(mu_student(s_t), a_teacher) + the method's terms:
       cmr   InfoNCE(phi(s_t), phi(s'_t)) + lambda * contraction over (s_t, s'_t, s_t+1, s'_t+1)
       him   MSE(v_hat, v_true) + InfoNCE(z_t, target(s_t+1))
       lcp   gp_weight * E[|| d log pi(a_teacher | s) / ds ||^2] (action std fixed)
       naive nothing
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import os
import shutil
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from cmr_deploy import contract as contract_mod
from cmr_deploy.errors import CmrError
from cmr_deploy.nn import checkpoint
from cmr_deploy.nn.losses import contraction, gradient_penalty, him_loss, info_nce, policy_gradient_penalty
from cmr_deploy.nn.models import METHODS, ActorCritic, ArchConfig
from cmr_deploy.portable import portable_infos

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
DEFAULT_TEACHER_CONTRACT = ROOT / "tests" / "fixtures" / "teacher_g1_29dof.toml"


@dataclass
class TrainConfig:
    method: str = "cmr"
    out: str = "checkpoints/cmr_g1_29dof.pt"
    teacher: str = str(DEFAULT_TEACHER)
    teacher_contract: str = str(DEFAULT_TEACHER_CONTRACT)
    iterations: int = 3000
    minutes: float = 0.0  # wall-clock budget; 0 = none. Stops after the iteration that crosses it.
    envs: int = 64  # total: learner_envs in the learner's process, the rest split over the workers
    # rollout processes; the learner's own process steps learner_envs between its updates, so each
    # core runs one process (two processes on two cores, no time-slicing of three)
    workers: int = 1
    learner_envs: int = 32
    group: int = 16  # environments batched on one terrain (one MjModel) in a worker
    # rollout k+1 runs while update k does (its policy one update older): the cores stay busy
    pipeline: bool = True
    steps: int = 8  # rollout steps per env per iteration
    buffer_samples: int = 200_000
    batch: int = 512
    updates: int = 4  # minibatches per iteration (with keep_up: at most)
    # keep_up: the learner stops an iteration's updates early (after one) when another would make the
    # workers wait for it: cores stay on the physics and the sample reuse follows the machine's
    # arithmetic (timing-dependent, so not bit-reproducible; each iteration's count is logged)
    keep_up: bool = False
    # the learner's forward and backward passes: "bf16" under CPU autocast (bfloat16 matrix products,
    # fp32 weights, optimizer and losses' reductions), "fp32", or "auto" (bf16 where the CPU has
    # native bf16 arithmetic: AVX512-BF16 or AMX); the teacher's labels are fp32 always
    precision: str = "auto"
    # the learner's loss graph through torch.compile (inductor: fused elementwise kernels, fewer
    # passes over memory; 13.2 against 19.2 ms per CMR update here, ~10 s to compile the first
    # time, a few from inductor's cache): "auto" = where a C++ compiler is found, "on", "off"
    compile: str = "auto"
    lr: float = 3e-4
    beta_hold: float = 0.05  # fraction of iterations at beta = 1
    beta_zero: float = 0.4  # fraction of iterations where beta reaches 0
    terrains: list[str] = field(default_factory=lambda: ["flat", "uneven"])
    max_difficulty: float = 0.6
    train_alpha_percept: float = 1.0
    # Proprioceptive training noise: each episode draws alpha_proprio ~ U(0, this). 0 (the default) is
    # the paper's setting (perception only); the shipped CMR was fine-tuned with 2 (see checkpoints/README.md).
    train_alpha_proprio_max: float = 0.0
    init: str = ""  # start from this checkpoint's weights (fine-tuning); "" = random init
    recipe: str = ""  # the training recipe this run is a stage of (recorded in the checkpoint's infos)
    episode_s: float = 20.0
    history: int = 6
    tau: float = 0.04
    kappa: float = 0.1
    lam: float = 0.05
    gp_weight: float = 1e-6  # fewest falls in tools/lcp_sweep.sh (checkpoints/README.md); shipped LCP: 0.002
    # LCP penalty: "policy" = d log pi(a|s)/ds at actions sampled from the student (LCP's definition);
    # "teacher" = at the teacher's label (how the shipped LCP was trained; it never balanced)
    gp_kind: str = "policy"
    seed: int = 0
    save_every: int = 200
    log_every: int = 10


# ------------------------------------------------------------------------------------------ rollout
class _Group:
    """`n` environments of a worker on one terrain (one batched G1Env), with the teacher's and the
    twin student's observation builders. Each instance runs its own episodes: commands, noise
    streams and (with train_alpha_proprio_max) a proprioceptive noise level drawn per episode."""

    def __init__(self, cfg: TrainConfig, student_c, teacher_c, index: int, n: int, terrain: str):
        from cmr_deploy.env import G1Env
        from cmr_deploy.noise import NoiseConfig
        from cmr_deploy.observation import ObservationBuilder
        from cmr_deploy.terrain import make_terrain

        ss = np.random.SeedSequence([cfg.seed, 0xD1, index])
        g, *streams = ss.spawn(1 + 2 * n)
        self.rng = np.random.default_rng(g)
        self.rng_a = [np.random.default_rng(s) for s in streams[:n]]
        self.rng_b = [np.random.default_rng(s) for s in streams[n:]]
        diff = float(self.rng.uniform(0.0, cfg.max_difficulty))
        self.proprio_max = cfg.train_alpha_proprio_max
        noise = NoiseConfig(alpha_proprio=1.0 if self.proprio_max > 0 else 0.0, alpha_percept=cfg.train_alpha_percept)
        self.env = G1Env(student_c, make_terrain(terrain, diff, cfg.seed + index), noise=noise, n=n)
        if self.proprio_max > 0:
            self.env.noise.proprio_gain = np.zeros(n)
        self.teacher_obs = ObservationBuilder(teacher_c, n)
        self.twin = ObservationBuilder(student_c, n)
        self.n_steps = int(round(cfg.episode_s / self.env.dt))
        self.cmds = np.zeros((n, self.n_steps, 3))
        self.t = np.zeros(n, dtype=np.int64)
        self.rows = np.arange(n)
        self.physics_s = 0.0  # seconds in env.step (MuJoCo's substeps and the state copy), cumulative
        for i in range(n):
            self.reset(i)

    def reset(self, i: int) -> None:
        from cmr_deploy.commands import CommandRanges, sample_schedule

        if self.proprio_max > 0.0:  # a new proprioceptive noise level per episode: alpha ~ U(0, max)
            self.env.noise.proprio_gain[i] = self.rng.uniform(0.0, self.proprio_max)
        self.env.reset(i)
        self.teacher_obs.reset(i)
        self.twin.reset(i)
        self.cmds[i] = sample_schedule(self.rng, self.n_steps, int(round(4.0 / self.env.dt)), CommandRanges())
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


Plan = list[tuple[int, int]]  # one process's environment groups: (group index, environments)


def layout(cfg: TrainConfig) -> tuple[list[Plan], Plan]:
    """Which process steps which environment groups: (one plan per rollout worker, the learner's own).
    The learner's cfg.learner_envs come first (groups 0, 1, ...: on flat ground by default, see
    `group_terrains`), then the other environments split evenly over cfg.workers; each process's
    into groups of at most cfg.group. Group k is seeded by its index."""
    check_layout(cfg)
    plans, k = [], 0
    sizes = split_even(cfg.envs - cfg.learner_envs, cfg.workers) if cfg.workers else []
    for n in [cfg.learner_envs, *sizes]:
        groups = group_sizes(n, cfg.group) if n else []
        plans.append([(k + j, g) for j, g in enumerate(groups)])
        k += len(groups)
    return plans[1:], plans[0]


def group_terrains(cfg: TrainConfig) -> list[str]:
    """The terrain of each environment group of `layout`, each terrain on an equal share of the
    environments: in index order, the learner's groups go to the first terrain with room left in its
    share (flat by default: the cheapest physics beside the updates), the workers' to the terrain
    furthest below its share (ties to the earlier one), so a worker's groups interleave the terrains
    and the workers' loads stay even."""
    workers, mine = layout(cfg)
    room = [cfg.envs / len(cfg.terrains)] * len(cfg.terrains)  # environments left in each terrain's share
    out = []
    for plan, learner in [(mine, True), *[(p, False) for p in workers]]:
        for _, n in plan:
            if learner:
                t = next((i for i, r in enumerate(room) if r > 0), 0)
            else:
                t = max(range(len(room)), key=lambda i: (room[i], -i))
            room[t] -= n
            out.append(cfg.terrains[t])
    return out


def check_layout(cfg: TrainConfig) -> None:
    """Environments, workers and the learner's own environments fit together (one-line errors)."""
    if not 0 <= cfg.learner_envs <= cfg.envs:
        raise CmrError(f"--learner-envs must be in [0, {cfg.envs}] (--envs), found {cfg.learner_envs}")
    if cfg.workers < 0:
        raise CmrError(f"--workers must be >= 0, found {cfg.workers}")
    rest = cfg.envs - cfg.learner_envs
    if cfg.workers == 0 and rest:
        raise CmrError(f"--workers 0 needs --learner-envs = --envs ({cfg.envs}), found {cfg.learner_envs}")
    if cfg.workers > rest:
        raise CmrError(f"--envs - --learner-envs must be >= --workers, found {rest} < {cfg.workers}")


def start_workers(cfg: TrainConfig) -> tuple[list, list]:
    """Spawn the rollout processes (`_worker`), one per worker plan of `layout`; (pipes, processes)."""
    ctx = mp.get_context("spawn")
    pipes, procs = [], []
    for plan in layout(cfg)[0]:
        a, b = ctx.Pipe()
        p = ctx.Process(target=_worker, args=(b, dataclasses.asdict(cfg), plan), daemon=True)
        p.start()
        pipes.append(a)
        procs.append(p)
    return pipes, procs


def proportional(total: int, weights: list[int]) -> list[int]:
    """`total` split in proportion to `weights`, summing to `total` (largest remainders first)."""
    exact = [total * w / sum(weights) for w in weights]
    out = [int(x) for x in exact]
    for k in sorted(range(len(out)), key=lambda k: out[k] - exact[k])[: total - sum(out)]:
        out[k] += 1
    return out


def split_even(n: int, parts: int) -> list[int]:
    """n as `parts` counts differing by at most one (the first ones larger)."""
    return [n // parts + (1 if i < n % parts else 0) for i in range(parts)]


def group_sizes(n_envs: int, group: int) -> list[int]:
    """Split a worker's environments into batches of at most `group` (one terrain each)."""
    return split_even(n_envs, -(-n_envs // max(group, 1)))


class Collector:
    """The environment groups of one `layout` plan, the teacher, and the student acting with it;
    `rollout` steps them cfg.steps steps and returns the chunk the learner buffers."""

    def __init__(self, cfg: TrainConfig, plan: Plan, model: ActorCritic | None = None):
        from cmr_deploy.nn.perceptive import mlp_from_onnx

        self.cfg = cfg
        teacher_c = contract_mod.load_toml(cfg.teacher_contract)
        student_c = contract_mod.cmr_observation(teacher_c, history=cfg.history)
        self.teacher = mlp_from_onnx(cfg.teacher).eval()  # the ONNX teacher's weights, batched in torch
        # a worker's own copy of the student (weights sent with each request), or the learner's model
        self.model = ActorCritic(ArchConfig.from_contract(cfg.method, student_c)).eval() if model is None else model
        terrain = group_terrains(cfg)
        self.groups = [_Group(cfg, student_c, teacher_c, k, n, terrain[k]) for k, n in plan]
        self.cuts = np.cumsum([0] + [n for _, n in plan]).tolist()
        self.E, self.D, self.A = self.cuts[-1], student_c.obs_dim, len(student_c.action_joints)
        self.t_obs = np.zeros((self.E, teacher_c.obs_dim), np.float32)

    def rollout(self, beta: float, weights: np.ndarray | None = None) -> dict:
        """cfg.steps steps of every environment, the executed action beta * teacher + (1 - beta) *
        student (DAgger's mixture; at beta 1 the student's forward pass is skipped); `weights`: the
        student's parameters as one vector (parameters_to_vector order), for a worker's copy."""
        w0 = time.perf_counter()
        T, E, groups, cuts, t_obs = self.cfg.steps, self.E, self.groups, self.cuts, self.t_obs
        student_acts = beta < 1.0
        if student_acts and weights is not None:
            torch.nn.utils.vector_to_parameters(torch.from_numpy(weights), self.model.parameters())
        s_a = np.zeros((T, E, self.D), np.float32)
        s_b = np.zeros((T, E, self.D), np.float32)
        a_t = np.zeros((T, E, self.A), np.float32)
        v = np.zeros((T, E, 3), np.float32)
        done = np.zeros((T, E), bool)
        falls, err, p0 = 0, 0.0, sum(g.physics_s for g in groups)
        for t in range(T):
            cmds = [g.command() for g in groups]
            for g, c, a, b in zip(groups, cmds, cuts[:-1], cuts[1:]):
                t_obs[a:b], s_a[t, a:b], s_b[t, a:b], v[t, a:b] = g.observe(c)
            with torch.inference_mode():
                a_t[t] = self.teacher(torch.from_numpy(t_obs)).numpy()
                if student_acts:
                    act = beta * a_t[t] + (1.0 - beta) * self.model.act_mean(torch.from_numpy(s_a[t]))[0].numpy()
                else:
                    act = a_t[t]
            for g, c, a, b in zip(groups, cmds, cuts[:-1], cuts[1:]):
                d, f, e = g.step(act[a:b], c)
                done[t, a:b] = d
                falls += int(f.sum())
                err += float(e.sum())
        return {
            "s_a": s_a,
            "s_b": s_b,
            "a_t": a_t,
            "v": v,
            "done": done,
            "falls": falls,
            "episodes": int(done.sum()),
            "err": err / (T * E),
            "worker_s": time.perf_counter() - w0,
            "physics_s": sum(g.physics_s for g in groups) - p0,
        }


def _worker(conn, cfg_dict: dict, plan: Plan) -> None:
    """Persistent rollout process: holds a Collector; each request (weights, beta) gets one rollout."""
    torch.set_num_threads(1)
    collector = Collector(TrainConfig(**cfg_dict), plan)
    while True:
        msg = conn.recv()
        if msg is None:
            break
        weights, beta = msg
        conn.send(collector.rollout(beta, weights))


# ------------------------------------------------------------------------------------------ buffer
class ChunkBuffer:
    """Ring of rollout chunks [T, E, ...]; samples (t, t+1) pairs that stay inside one episode."""

    def __init__(self, capacity_chunks: int, T: int, E: int, D: int, A: int):
        self.s_a = np.zeros((capacity_chunks, T, E, D), np.float32)
        self.s_b = np.zeros_like(self.s_a)
        self.a_t = np.zeros((capacity_chunks, T, E, A), np.float32)
        self.v = np.zeros((capacity_chunks, T, E, 3), np.float32)
        self.done = np.ones((capacity_chunks, T, E), bool)
        self.n, self.i, self.cap = 0, 0, capacity_chunks

    def add(self, chunk: dict) -> None:
        for k in ("s_a", "s_b", "a_t", "v", "done"):
            getattr(self, k)[self.i] = chunk[k]
        self.i = (self.i + 1) % self.cap
        self.n = min(self.n + 1, self.cap)

    def pairs(self, rng: np.random.Generator, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """Flat row indices (into [chunk, t, env] order) of `batch` (s_t, s_t+1) pairs that stay inside
        one episode, drawn uniformly: candidates two at a time per row, more while any are short."""
        T, E = self.done.shape[1:]
        if batch and self.done[: self.n, : T - 1].all():
            raise CmrError("training: no step of the buffer continues its episode (episodes shorter than two steps)")
        rows: list[np.ndarray] = []
        need = batch
        while need > 0:
            c = rng.integers(0, self.n, need * 2)
            t = rng.integers(0, T - 1, need * 2)
            e = rng.integers(0, E, need * 2)
            ok = ~self.done[c, t, e]  # s_t and s_t+1 belong to the same episode
            rows.append(((c * T + t) * E + e)[ok][:need])
            need -= len(rows[-1])
        i = np.concatenate(rows)
        return i, i + E  # s_t+1 is the same environment's next step

    def sample_into(self, rng: np.random.Generator, out: dict[str, np.ndarray]) -> None:
        """Fill `out`'s arrays (rows = its share of a minibatch) with pairs from this buffer: s, s2
        (s_t, s'_t), s_next, s2_next (s_t+1, s'_t+1), a (the teacher's label at s_t), v (velocity)."""
        i, j = self.pairs(rng, len(out["s"]))
        s_a, s_b = self.s_a.reshape(-1, self.s_a.shape[-1]), self.s_b.reshape(-1, self.s_b.shape[-1])
        np.take(s_a, i, axis=0, out=out["s"])
        np.take(s_b, i, axis=0, out=out["s2"])
        np.take(s_a, j, axis=0, out=out["s_next"])
        np.take(s_b, j, axis=0, out=out["s2_next"])
        np.take(self.a_t.reshape(-1, self.a_t.shape[-1]), i, axis=0, out=out["a"])
        np.take(self.v.reshape(-1, 3), i, axis=0, out=out["v"])


class Minibatch:
    """One minibatch's arrays, filled in place from the buffers (each its share of rows, in buffer
    order) and seen by torch without a copy."""

    def __init__(self, shares: list[int], D: int, A: int):
        n = sum(shares)
        widths = {"s": D, "s2": D, "s_next": D, "s2_next": D, "a": A, "v": 3}
        self.arrays = {k: np.zeros((n, w), np.float32) for k, w in widths.items()}
        self.tensors = {k: torch.from_numpy(v) for k, v in self.arrays.items()}
        cuts = np.cumsum([0, *shares]).tolist()
        self.parts = [{k: v[a:b] for k, v in self.arrays.items()} for a, b in zip(cuts[:-1], cuts[1:])]

    def fill(self, buffers: list[ChunkBuffer], rng: np.random.Generator) -> dict[str, torch.Tensor]:
        for buf, part in zip(buffers, self.parts):
            buf.sample_into(rng, part)
        return self.tensors


# ------------------------------------------------------------------------------------------ losses
def method_terms(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """The loss terms of one minibatch (their sum is the loss), as tensors: the graph `torch.compile`
    takes (no host synchronisation inside)."""
    terms: dict[str, torch.Tensor] = {}
    s = b["s"]
    if cfg.method == "lcp":
        s = s.clone().requires_grad_(True)
    mean, enc = model.act_mean(s)
    terms["imitation"] = (mean - b["a"]).pow(2).mean()
    if cfg.method == "cmr":
        z = enc
        z2 = model.encode(b["s2"])
        zn, z2n = model.encode(b["s_next"]), model.encode(b["s2_next"])
        terms["infonce"] = info_nce(z, z2, cfg.tau)
        terms["contraction"] = cfg.lam * contraction(z, z2, zn, z2n, cfg.kappa)
    elif cfg.method == "him":
        v_hat, z = enc[:, :3], enc[:, 3:]
        target = torch.nn.functional.normalize(model.target(model.actor_sel(b["s_next"])), dim=-1)
        terms["velocity"], terms["infonce"] = him_loss(v_hat, b["v"], z, target, cfg.tau)
    elif cfg.method == "lcp" and cfg.gp_kind == "policy":
        std = model.log_std.detach().exp()
        terms["gradient_penalty"] = cfg.gp_weight * policy_gradient_penalty(mean, s, std)
    elif cfg.method == "lcp":  # the shipped LCP's variant: the gradient at the teacher's label
        std = model.log_std.detach().exp()
        logp = torch.distributions.Normal(mean, std).log_prob(b["a"]).sum(-1)
        terms["gradient_penalty"] = cfg.gp_weight * gradient_penalty(logp, s)
    return terms


def method_loss(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> tuple[torch.Tensor, dict]:
    """Total loss and its terms (floats) for one minibatch."""
    terms = method_terms(model, b, cfg)
    return sum(terms.values()), {k: float(v.detach()) for k, v in terms.items()}


def learner_compiled(choice: str, method: str) -> bool:
    """Whether the learner's loss graph goes through torch.compile (TrainConfig.compile): "auto"
    where inductor finds a C++ compiler, and not for LCP (its penalty differentiates the graph
    twice: "torch.compile with aot_autograd does not currently support double backward")."""
    if choice not in ("auto", "on", "off"):
        raise CmrError(f"--compile must be auto, on or off, found '{choice}'")
    compiler = shutil.which(os.environ.get("CXX", "g++")) or shutil.which("clang++")
    if choice == "on" and not compiler:
        raise CmrError("--compile on needs a C++ compiler (g++, clang++ or $CXX), found none")
    return choice != "off" and method != "lcp" and bool(compiler)


def learner_terms(model: ActorCritic, cfg: TrainConfig, bf16: bool, compiled: bool):
    """minibatch -> its loss terms (tensors), under the learner's precision, compiled or eager."""

    def terms(b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            return method_terms(model, b, cfg)

    return torch.compile(terms) if compiled else terms


def per_second(results: list[dict], seconds: str) -> float:
    """Samples per second of the collectors side by side: sum over them of samples / their `seconds`."""
    return sum(r["a_t"].shape[0] * r["a_t"].shape[1] / max(r[seconds], 1e-9) for r in results)


def learner_bf16(precision: str) -> bool:
    """Whether the learner runs under bfloat16 autocast (TrainConfig.precision)."""
    if precision not in ("auto", "bf16", "fp32"):
        raise CmrError(f"--precision must be auto, bf16 or fp32, found '{precision}'")
    native = torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
    return precision == "bf16" or (precision == "auto" and native)


def another_update(elapsed_s: float, update_s: float, worker_s: float, local_s: float) -> bool:
    """keep_up's rule: one more minibatch still ends before the learner must start its own rollout
    for both sides to finish it together (times since the workers were sent the weights)."""
    # elapsed + update + local <= worker
    return elapsed_s + update_s + local_s <= worker_s


def beta_at(it: int, cfg: TrainConfig) -> float:
    """1 for the first beta_hold of training, then linear to 0 at beta_zero, then 0."""
    x = it / max(cfg.iterations, 1)
    if cfg.beta_zero <= 0.0:
        return 0.0
    if x <= cfg.beta_hold:
        return 1.0
    return float(max(0.0, 1.0 - (x - cfg.beta_hold) / max(cfg.beta_zero - cfg.beta_hold, 1e-9)))


# ------------------------------------------------------------------------------------------ main loop
def train(cfg: TrainConfig, resume: bool = False, echo=print) -> dict:
    """Run DAgger; write the checkpoint (and a resumable state every save_every iterations)."""
    if cfg.method not in METHODS:
        raise CmrError(f"unknown method '{cfg.method}' (known: {', '.join(METHODS)})")
    check_layout(cfg)
    compiled = learner_compiled(cfg.compile, cfg.method)  # a bad choice fails before anything starts
    for p in (cfg.teacher, cfg.teacher_contract):
        if Path(p).is_dir():
            raise CmrError(f"{p}: is a folder, expected a file")
        if not Path(p).is_file():
            raise CmrError(f"file not found: {p}")
    teacher_c = contract_mod.load_toml(cfg.teacher_contract)
    student_c = contract_mod.cmr_observation(teacher_c, history=cfg.history)
    torch.manual_seed(cfg.seed)
    model = ActorCritic(ArchConfig.from_contract(cfg.method, student_c))
    prior: dict = {}  # the init checkpoint's infos: earlier stages of the recipe
    if cfg.init:
        prior = _load_init(model, cfg.init, student_c)
    model.log_std.requires_grad_(False)  # distillation regresses the mean; std stays at its initial value
    # fused: one kernel over all parameters (0.9 ms per CMR step here against 2.0 for the per-tensor loop)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr, fused=True)
    out = Path(cfg.out)
    state_path = out.with_suffix(".state.pt")
    it0, samples, wall0, history = 0, 0, 0.0, []
    if resume and state_path.is_file():
        st = checkpoint.read(state_path)
        model.load_state_dict(st["model_state_dict"])
        opt.load_state_dict(st["optimizer_state_dict"])
        it0, samples, wall0 = st["iter"], st["infos"]["samples"], st["infos"]["wall_s"]
        history = json.loads(st["infos"]["history"])
        echo(f"resumed from {state_path} at iteration {it0}")
    plans, mine = layout(cfg)
    pipes, procs = start_workers(cfg)
    local = Collector(cfg, mine, model) if mine else None
    sizes = [sum(n for _, n in p) for p in plans + ([mine] if mine else [])]  # environments per buffer, as `results`
    T, D, A = cfg.steps, student_c.obs_dim, len(student_c.action_joints)
    cap = max(2, cfg.buffer_samples // (T * cfg.envs))  # chunks per buffer: the same span of iterations in each
    buffers = [ChunkBuffer(cap, T, n, D, A) for n in sizes]
    minibatch = Minibatch(proportional(cfg.batch, sizes), D, A)  # rows per buffer, by its environments
    rng = np.random.default_rng(cfg.seed)
    # pipelined, the learner shares the cores with the workers: one thread, no oversubscription
    torch.set_num_threads(1 if cfg.pipeline else max(1, os.cpu_count() or 1))
    bf16 = learner_bf16(cfg.precision)
    loss_terms = learner_terms(model, cfg, bf16, compiled)
    t_start = time.time() - wall0
    last_log, window = {}, []
    it = it0

    def request(k: int) -> bool:
        # the weights as one flat float32 array (parameters_to_vector order): it pickles as a plain
        # buffer (the CMR student's, there and loaded: 2.2 ms here, against 7.3 for a state dict)
        weights = torch.nn.utils.parameters_to_vector(model.parameters()).detach().numpy()
        for pipe in pipes:
            pipe.send((weights, beta_at(k, cfg)))
        return bool(pipes)

    pending = False
    recent = {k: deque(maxlen=20) for k in ("worker", "local", "update")}  # keep_up's estimates: their medians
    try:
        pending = request(it0)
        for it in range(it0, cfg.iterations):
            beta = beta_at(it, cfg)
            t0 = time.perf_counter()
            own = [local.rollout(beta)] if local else []  # the learner's environments, beside the workers'
            t_local = time.perf_counter()
            results = [pipe.recv() for pipe in pipes] + own
            pending = False
            t1 = time.perf_counter()
            if cfg.pipeline and it + 1 < cfg.iterations:
                pending = request(it + 1)  # the next rollout runs during this update, with the weights before it
            t_sent = time.perf_counter()
            worker_s = max(r["worker_s"] for r in results[: len(pipes)] or results)
            if pipes:
                recent["worker"].append(worker_s)
                recent["local"].append(t_local - t0)
            keep_up = cfg.keep_up and pending and bool(recent["update"])
            est = {k: float(np.median(v)) for k, v in recent.items()} if keep_up else {}
            for buf, r in zip(buffers, results):
                buf.add(r)
            new = sum(r["s_a"].shape[0] * r["s_a"].shape[1] for r in results)
            samples += new
            model.train()
            logs = []
            for u in range(cfg.updates):
                elapsed = time.perf_counter() - t_sent
                if keep_up and u and not another_update(elapsed, est["update"], est["worker"], est["local"]):
                    break
                t_u = time.perf_counter()
                batch = minibatch.fill(buffers, rng)  # written over the last one's arrays: its backward is done
                terms = loss_terms(batch)
                opt.zero_grad()
                sum(terms.values()).backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
                opt.step()
                logs.append(terms)
                recent["update"].append(time.perf_counter() - t_u)
            if not cfg.pipeline and it + 1 < cfg.iterations:
                pending = request(it + 1)
            window.append((sum(r["falls"] for r in results), sum(r["episodes"] for r in results)))
            falls, eps = (sum(x) for x in zip(*window[-50:]))  # over the last 50 iterations
            last_log = {k: float(np.mean([float(lg[k].detach()) for lg in logs])) for k in logs[0]}
            last_log.update(
                beta=beta,
                fall_rate=falls / eps if eps else float("nan"),
                track_err=float(np.mean([r["err"] for r in results])),
                local_s=t_local - t0,
                rollout_s=t1 - t_local,
                worker_s=worker_s,
                update_s=time.perf_counter() - t1,
                updates=len(logs),
            )
            # throughput of each phase alone: environment samples collected per second of rollout
            # (each collector's samples over its own rollout time, summed: the learner's own
            # environments (local_s) and the workers' (worker_s: the slowest's time)), training samples
            # (minibatch rows) consumed per second of update; rollout_s: the learner's wait for the workers
            last_log["collect_per_s"] = per_second(results, "worker_s")
            last_log["update_per_s"] = len(logs) * cfg.batch / max(last_log["update_s"], 1e-9)
            # the physics of the states training visits, as (a) of tools/bench_train.py measures a replay's
            last_log["physics_per_s"] = per_second(results, "physics_s")
            wall = time.time() - t_start
            if it % cfg.log_every == 0 or it == cfg.iterations - 1:
                history.append({"iter": it, "samples": samples, "wall_s": round(wall, 1), **last_log})
                line = " ".join(f"{k} {v:.4g}" for k, v in last_log.items())
                echo(f"[{cfg.method}] it {it + 1}/{cfg.iterations} samples {samples} {samples / wall:.0f}/s {line}")
            if cfg.save_every and (it + 1) % cfg.save_every == 0:
                _save_state(state_path, model, opt, student_c, it + 1, samples, wall, history, cfg)
            if cfg.minutes and wall > cfg.minutes * 60:
                echo(f"[{cfg.method}] time budget of {cfg.minutes} min reached at iteration {it + 1}")
                break
    finally:
        stop_workers(pipes, procs, pending)
    wall = time.time() - t_start
    infos = {
        "method": cfg.method,
        "iterations": it + 1,
        "samples": samples,
        "wall_s": round(wall, 1),
        "final": last_log,
        "config": dataclasses.asdict(cfg),
        "learner_precision": "bf16" if bf16 else "fp32",
        "learner_compiled": compiled,
        "command": " ".join(sys.argv),
        "history": json.dumps(history),
    }
    # all stages together: this run's samples plus those of the checkpoint it started from
    stages = list(
        prior.get("stages")
        or ([] if not prior else [{"command": prior.get("command", "?"), "samples": prior.get("samples", 0)}])
    )
    stages.append({"command": infos["command"], "samples": samples, "wall_s": infos["wall_s"]})
    infos["stages"] = stages
    infos["samples_total"] = int(sum(st["samples"] for st in stages))
    infos["recipe"] = cfg.recipe
    infos = portable_infos(infos)  # no folder of this machine in the artifact
    model.eval()
    checkpoint.save(out, model, student_c, None, it + 1, infos)
    _save_state(state_path, model, opt, student_c, it + 1, samples, wall, history, cfg)
    return infos


def stop_workers(pipes: list, procs: list, pending: bool = False) -> None:
    """Ask every rollout process to exit (taking a rollout still in flight first, so none blocks on
    sending it) and wait for them."""
    for pipe in pipes:
        try:
            if pending and pipe.poll(60):
                pipe.recv()
            pipe.send(None)
        except (BrokenPipeError, OSError):
            pass
    for p in procs:
        p.join(timeout=10)


def _load_init(model: ActorCritic, path: str, student_c) -> dict:
    """Copy the weights of a checkpoint of the same method and contract into `model` (fine-tuning);
    returns the checkpoint's infos."""
    if not Path(path).is_file():
        raise CmrError(f"--init: file not found: {path}")
    st = checkpoint.read(path)
    cmr = st.get("cmr") or {}
    found = (cmr.get("arch") or {}).get("method")
    if found != model.cfg.method:
        raise CmrError(f"--init {path}: method '{found}', expected '{model.cfg.method}'")
    if cmr.get("contract") != student_c.to_dict():
        raise CmrError(f"--init {path}: trained on another observation contract than this student's")
    try:
        model.load_state_dict(st["model_state_dict"])
    except (KeyError, RuntimeError) as e:
        raise CmrError(f"--init {path}: weights do not fit this student ({str(e).splitlines()[0]})") from None
    infos = st.get("infos")
    return infos if isinstance(infos, dict) else {}


def _save_state(path, model, opt, contract, it, samples, wall, history, cfg) -> None:
    infos = {"samples": samples, "wall_s": wall, "history": json.dumps(history), "config": dataclasses.asdict(cfg)}
    infos = portable_infos(infos)
    checkpoint.save(path, model, contract, opt, it, infos)


def smoke_config(out: str, method: str = "cmr") -> TrainConfig:
    """One short iteration for tests."""
    return TrainConfig(
        method=method,
        out=out,
        iterations=1,
        envs=2,
        workers=1,
        learner_envs=1,  # one environment in a worker, one in the learner's process
        steps=4,
        buffer_samples=64,
        batch=4,
        updates=1,
        save_every=0,
        log_every=1,
        episode_s=1.0,
        compile="off",  # a test's one update would wait ~10 s for inductor
    )
