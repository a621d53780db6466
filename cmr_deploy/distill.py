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
import sys
import time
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
    envs: int = 16  # total, split over workers
    workers: int = 2
    steps: int = 24  # rollout steps per env per iteration
    buffer_samples: int = 200_000
    batch: int = 512
    updates: int = 2  # minibatches per iteration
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
class _Slot:
    """One environment of a worker, with the teacher's and the twin student's observation builders."""

    def __init__(self, cfg: TrainConfig, student_c, teacher_c, index: int):
        from cmr_deploy.env import G1Env
        from cmr_deploy.noise import NoiseConfig
        from cmr_deploy.observation import ObservationBuilder
        from cmr_deploy.terrain import make_terrain

        ss = np.random.SeedSequence([cfg.seed, 0xD1, index])
        self.rng, self.rng_a, self.rng_b = (np.random.default_rng(s) for s in ss.spawn(3))
        name = cfg.terrains[index % len(cfg.terrains)]
        diff = float(self.rng.uniform(0.0, cfg.max_difficulty))
        self.alpha_percept, self.alpha_proprio_max = cfg.train_alpha_percept, cfg.train_alpha_proprio_max
        self.env = G1Env(
            student_c, make_terrain(name, diff, cfg.seed + index), noise=NoiseConfig(alpha_percept=self.alpha_percept)
        )
        self.teacher_obs = ObservationBuilder(teacher_c)
        self.twin = ObservationBuilder(student_c)
        self.n_steps = int(round(cfg.episode_s / self.env.dt))
        self.reset()

    def reset(self) -> None:
        from cmr_deploy.commands import CommandRanges, sample_schedule
        from cmr_deploy.noise import NoiseConfig, ObservationNoise

        if self.alpha_proprio_max > 0.0:  # a new proprioceptive noise level per episode
            a = float(self.rng.uniform(0.0, self.alpha_proprio_max))
            self.env.noise = ObservationNoise(NoiseConfig(alpha_proprio=a, alpha_percept=self.alpha_percept))
        self.env.reset()
        self.teacher_obs.reset()
        self.twin.reset()
        self.cmds = sample_schedule(self.rng, self.n_steps, int(round(4.0 / self.env.dt)), CommandRanges())
        self.t = 0

    def observe(self):
        env = self.env
        vals = env.sense(self.cmds[self.t])
        t_obs = self.teacher_obs.build(vals)
        s_a = env.obs_builder.build(env.perceive(vals, self.rng_a))
        s_b = self.twin.build(env.perceive(vals, self.rng_b))
        return t_obs, s_a, s_b, env.base.lin_vel_body.astype(np.float32), self.cmds[self.t]


def _worker(conn, cfg_dict: dict, first_slot: int, n_slots: int) -> None:
    """Persistent rollout process: holds its envs; each request rolls them `steps` steps."""
    torch.set_num_threads(1)
    cfg = TrainConfig(**cfg_dict)
    from cmr_deploy.policy import OnnxPolicy

    teacher_c = contract_mod.load_toml(cfg.teacher_contract)
    student_c = contract_mod.cmr_observation(teacher_c, history=cfg.history)
    teacher = OnnxPolicy(cfg.teacher, teacher_c)
    model = ActorCritic(ArchConfig.from_contract(cfg.method, student_c)).eval()
    slots = [_Slot(cfg, student_c, teacher_c, first_slot + i) for i in range(n_slots)]
    while True:
        msg = conn.recv()
        if msg is None:
            break
        state, beta = msg
        model.load_state_dict(state)
        T, E = cfg.steps, len(slots)
        D, A = student_c.obs_dim, len(student_c.action_joints)
        s_a = np.zeros((T, E, D), np.float32)
        s_b = np.zeros((T, E, D), np.float32)
        a_t = np.zeros((T, E, A), np.float32)
        v = np.zeros((T, E, 3), np.float32)
        done = np.zeros((T, E), bool)
        falls, err = 0, 0.0
        for t in range(T):
            obs = [sl.observe() for sl in slots]
            for e, (to, sa, sb, vel, _) in enumerate(obs):
                s_a[t, e], s_b[t, e], v[t, e] = sa, sb, vel
                a_t[t, e] = teacher(to)[0]
            with torch.inference_mode():
                a_s = model.act_mean(torch.from_numpy(s_a[t]))[0].numpy()
            act = beta * a_t[t] + (1.0 - beta) * a_s
            for e, sl in enumerate(slots):
                sl.env.step(act[e])
                err += float(np.linalg.norm(obs[e][4][:2] - sl.env.base.heading_velocity()[:2]))
                sl.t += 1
                fell = sl.env.fallen()
                if fell or sl.t >= sl.n_steps:
                    falls += int(fell)
                    done[t, e] = True
                    sl.reset()
        conn.send(
            {
                "s_a": s_a,
                "s_b": s_b,
                "a_t": a_t,
                "v": v,
                "done": done,
                "falls": falls,
                "episodes": int(done.sum()),
                "err": err / (T * E),
            }
        )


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

    def sample(self, rng: np.random.Generator, batch: int) -> dict[str, torch.Tensor]:
        T, E = self.done.shape[1:]
        c = rng.integers(0, self.n, batch * 2)
        t = rng.integers(0, T - 1, batch * 2)
        e = rng.integers(0, E, batch * 2)
        ok = ~self.done[c, t, e]  # s_t and s_t+1 belong to the same episode
        c, t, e = c[ok][:batch], t[ok][:batch], e[ok][:batch]
        return {
            "s": torch.from_numpy(self.s_a[c, t, e]),
            "s2": torch.from_numpy(self.s_b[c, t, e]),
            "s_next": torch.from_numpy(self.s_a[c, t + 1, e]),
            "s2_next": torch.from_numpy(self.s_b[c, t + 1, e]),
            "a": torch.from_numpy(self.a_t[c, t, e]),
            "v": torch.from_numpy(self.v[c, t, e]),
        }


# ------------------------------------------------------------------------------------------ losses
def method_loss(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> tuple[torch.Tensor, dict]:
    """Total loss and its terms for one minibatch."""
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
    total = sum(terms.values())
    return total, {k: float(v.detach()) for k, v in terms.items()}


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
    for p in (cfg.teacher, cfg.teacher_contract):
        if Path(p).is_dir():
            raise CmrError(f"{p}: is a folder, expected a file")
        if not Path(p).is_file():
            raise CmrError(f"file not found: {p}")
    teacher_c = contract_mod.load_toml(cfg.teacher_contract)
    student_c = contract_mod.cmr_observation(teacher_c, history=cfg.history)
    torch.manual_seed(cfg.seed)
    model = ActorCritic(ArchConfig.from_contract(cfg.method, student_c))
    if cfg.init:
        _load_init(model, cfg.init, student_c)
    model.log_std.requires_grad_(False)  # distillation regresses the mean; std stays at its initial value
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr)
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
    per = [cfg.envs // cfg.workers + (1 if w < cfg.envs % cfg.workers else 0) for w in range(cfg.workers)]
    ctx = mp.get_context("spawn")
    pipes, procs, first = [], [], 0
    for n in per:
        a, b = ctx.Pipe()
        p = ctx.Process(target=_worker, args=(b, dataclasses.asdict(cfg), first, n), daemon=True)
        p.start()
        pipes.append(a)
        procs.append(p)
        first += n
    T, D, A = cfg.steps, student_c.obs_dim, len(student_c.action_joints)
    chunks = max(2, cfg.buffer_samples // (T * max(per)))
    buffers = [ChunkBuffer(max(1, chunks // cfg.workers), T, n, D, A) for n in per]
    rng = np.random.default_rng(cfg.seed)
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    t_start = time.time() - wall0
    last_log, window = {}, []
    it = it0
    try:
        for it in range(it0, cfg.iterations):
            beta = beta_at(it, cfg)
            state = {k: v.detach().clone() for k, v in model.state_dict().items()}
            t0 = time.perf_counter()
            for pipe in pipes:
                pipe.send((state, beta))
            results = [pipe.recv() for pipe in pipes]
            t1 = time.perf_counter()
            for buf, r in zip(buffers, results):
                buf.add(r)
            new = sum(r["s_a"].shape[0] * r["s_a"].shape[1] for r in results)
            samples += new
            model.train()
            logs = []
            for _ in range(cfg.updates):
                parts = [buf.sample(rng, cfg.batch // len(buffers)) for buf in buffers]
                batch = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
                loss, terms = method_loss(model, batch, cfg)
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
                opt.step()
                logs.append(terms)
            window.append((sum(r["falls"] for r in results), sum(r["episodes"] for r in results)))
            falls, eps = (sum(x) for x in zip(*window[-50:]))  # over the last 50 iterations
            last_log = {k: float(np.mean([lg[k] for lg in logs])) for k in logs[0]}
            last_log.update(
                beta=beta,
                fall_rate=falls / eps if eps else float("nan"),
                track_err=float(np.mean([r["err"] for r in results])),
                rollout_s=t1 - t0,
                update_s=time.perf_counter() - t1,
            )
            # throughput of each phase alone: environment samples collected per second of rollout,
            # training samples (minibatch rows) consumed per second of update
            last_log["collect_per_s"] = new / max(last_log["rollout_s"], 1e-9)
            last_log["update_per_s"] = cfg.updates * cfg.batch / max(last_log["update_s"], 1e-9)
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
        for pipe in pipes:
            try:
                pipe.send(None)
            except (BrokenPipeError, OSError):
                pass
        for p in procs:
            p.join(timeout=10)
    wall = time.time() - t_start
    infos = {
        "method": cfg.method,
        "iterations": it + 1,
        "samples": samples,
        "wall_s": round(wall, 1),
        "final": last_log,
        "config": dataclasses.asdict(cfg),
        "command": " ".join(sys.argv),
        "history": json.dumps(history),
    }
    infos = portable_infos(infos)  # no folder of this machine in the artifact
    model.eval()
    checkpoint.save(out, model, student_c, None, it + 1, infos)
    _save_state(state_path, model, opt, student_c, it + 1, samples, wall, history, cfg)
    return infos


def _load_init(model: ActorCritic, path: str, student_c) -> None:
    """Copy the weights of a checkpoint of the same method and contract into `model` (fine-tuning)."""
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
        steps=4,
        buffer_samples=64,
        batch=4,
        updates=1,
        save_every=0,
        log_every=1,
        episode_s=1.0,
    )
