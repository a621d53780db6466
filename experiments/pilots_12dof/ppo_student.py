"""Pilot: PPO fine-tuning of a shipped 12-DOF student against falls (a signal beyond the teacher's labels).

    python experiments/pilots_12dof/ppo_student.py CKPT OUT.pt [--minutes 30] [--seed 20] [--anchor 0.2]

The imitation levers brought the students to about their teacher's fall rate on bumps, not below it
(README.md here). This asks whether a reward does better on this 2-core machine: the student's own
weights (every layer) are the actor's mean, a Gaussian with a trainable std (init --std, 0.05) around it; a
new privileged critic; the legged_gym reward table (`sim.rewards`, termination -200); `finetune.update`
(PPO, KL-adaptive step, the anchor to the student as it started: anchor x KL(N(mu_0, std) || N(mu,
std))). The rollouts are `ppo_rollout`'s groups (pushes 0.5 m/s every 8 s, friction U(0.8, 1.2)) on
uneven ground at fixed difficulties 0.5-0.8 (no curriculum; one patch per group), with the evaluation's
command schedule (a new random command every 4 s) and noise case I's height-map noise (alpha 2).
Writes OUT.pt in the student's own checkpoint format (cmr-export takes it) and OUT.log's JSON lines.
Only methods without encoder losses keep their training objective whole here (naive; LCP's penalty and
CMR's and HIM's pair losses are not applied): a pilot, not a recipe.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import io
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from cmr_deploy.core.fileio import atomic_write_bytes
from cmr_deploy.learn import workers
from cmr_deploy.learn.config import FinetuneConfig, PPOConfig
from cmr_deploy.learn.finetune import update
from cmr_deploy.learn.finetune_runner import exchange, merge
from cmr_deploy.learn.layout import group_sizes, split_even
from cmr_deploy.learn.nn.checkpoint import load_project, read
from cmr_deploy.learn.nn.models import ActorCritic, mlp
from cmr_deploy.learn.nn.perceptive import PRIVILEGED
from cmr_deploy.learn.ppo_rollout import PPOCollector, PPOGroup
from cmr_deploy.policy.commands import CommandRanges, sample_schedule

LEVELS = (5, 6, 7, 8)  # of 11: difficulty 0.5, 0.6, 0.7, 0.8, one per group (repeated)


class StudentPPO(nn.Module):
    """The student's mean as the actor (all its weights), a std of its own, a privileged critic."""

    def __init__(self, model: ActorCritic, init_std: float):
        super().__init__()
        self.model = model
        D = model.cfg.obs_dim
        self.blind_dim = D  # finetune.update's anchor reads obs[:, :blind_dim]: the whole observation
        self.log_std = nn.Parameter(torch.full((model.cfg.act_dim,), float(np.log(init_std))))
        self.critic = mlp([D + PRIVILEGED, 512, 256, 128, 1], "elu")

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.model.act_mean(obs)[0]

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        mean = self(obs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    def value(self, privileged: torch.Tensor) -> torch.Tensor:
        return self.critic(privileged).squeeze(-1)


class Mean(nn.Module):
    """A frozen copy of the student's mean: the anchor's reference."""

    def __init__(self, model: ActorCritic):
        super().__init__()
        self.model = copy.deepcopy(model).eval().requires_grad_(False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.model.act_mean(obs)[0]


def build(ckpt: str, init_std: float) -> tuple[StudentPPO, object, dict]:
    obj = read(ckpt)
    model, contract = load_project(obj, ckpt)
    return StudentPPO(model.train(), init_std), contract, obj


class ScheduleGroup(PPOGroup):
    """PPOGroup with the evaluation's command schedule: a new random command every 4 s."""

    def reset(self, i: int) -> None:
        super().reset(i)
        if getattr(self, "sched", None) is None:  # PPOGroup.build resets before a subclass could allocate
            self.sched, self.rows = np.zeros((self.n, self.n_steps, 3)), np.arange(self.n)
        self.sched[i] = sample_schedule(self.rng, self.n_steps, int(round(4.0 / self.env.dt)), CommandRanges())

    def command(self) -> np.ndarray:
        return self.sched[self.rows, self.t]  # t < n_steps: step restarts an episode at its last step

    def curriculum(self) -> None:  # fixed difficulty
        self.outcomes = []


class StudentCollector(PPOCollector):
    """PPOCollector over the student (from `ckpt`) on ScheduleGroups (the package's collector has no
    hooks for a variant: this pilot builds its own, as PPOCollector.__init__ does)."""

    def __init__(self, cfg: FinetuneConfig, first_group: int, n_envs: int, levels: list[int], ckpt: str):
        self.cfg = cfg
        self.policy, self.contract, _ = build(ckpt, cfg.init_std)
        self.policy.eval()
        sizes = group_sizes(n_envs, cfg.group)
        self.groups = [ScheduleGroup(cfg, self.contract, first_group + k, n, levels[k]) for k, n in enumerate(sizes)]
        self.cuts = np.cumsum([0] + sizes).tolist()
        self.E = n_envs
        self.rng = torch.Generator().manual_seed(cfg.seed * 1000 + first_group)


def worker(cfg_dict: dict, first_group: int, n_envs: int, levels: list[int], ckpt: str) -> StudentCollector:
    cfg = FinetuneConfig(**{**cfg_dict, "ppo": PPOConfig(**cfg_dict["ppo"])})
    return StudentCollector(cfg, first_group, n_envs, levels, ckpt)


def _progress(it: int, samples: int, wall_s: float, batch: dict, lr: float, policy, terms: dict, ended: list) -> dict:
    """One progress line: the iteration, the reward, the step size and std, the loss terms, falls per level."""
    falls: dict = {}
    for _, lv, _, f in ended:
        falls.setdefault(lv, []).append(f)
    return {
        "iter": it,
        "samples": samples,
        "wall_s": round(wall_s, 1),
        "reward": float(batch["rew"].mean()),
        "lr": lr,
        "std": float(policy.log_std.detach().exp().mean()),
        **terms,
        **{f"falls_d{lv / 10:.1f}": f"{int(sum(v))}/{len(v)}" for lv, v in sorted(falls.items())},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt")
    ap.add_argument("out")
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=20)
    ap.add_argument("--anchor", type=float, default=0.2)
    ap.add_argument("--lr", type=float, default=1e-5)
    ap.add_argument("--std", type=float, default=0.05)
    ap.add_argument("--push", type=float, default=0.5)
    a = ap.parse_args()
    cfg = FinetuneConfig(
        out=a.out,
        envs=64,
        workers=2,
        group=8,
        steps=48,
        lr=a.lr,
        init_std=a.std,
        critic_warmup=50,
        terrains=["uneven"],
        levels=11,
        promote_after=1 << 30,
        push_interval_s=8.0,
        push_velocity=a.push,
        friction=(0.8, 1.2),
        alpha_proprio_max=0.0,
        alpha_percept=2.0,
        seed=a.seed,
        anchor_kl=a.anchor,
        ppo=PPOConfig(lr_min=1e-7, entropy_coef=0.0),
    )
    torch.manual_seed(cfg.seed)
    policy, _, obj = build(a.ckpt, cfg.init_std)
    teacher = Mean(policy.model)
    opt = torch.optim.Adam(
        [
            {"name": "actor", "scale": 1.0, "params": [*policy.model.parameters(), policy.log_std]},
            {"name": "critic", "scale": 1.0, "params": list(policy.critic.parameters())},
        ],
        lr=cfg.lr,
    )
    per = split_even(cfg.envs, cfg.workers)
    n_groups = [len(group_sizes(n, cfg.group)) for n in per]
    firsts = np.cumsum([0, *n_groups]).tolist()
    levels = [[LEVELS[(firsts[w] + k) % len(LEVELS)] for k in range(n)] for w, n in enumerate(n_groups)]
    cfg_dict = dataclasses.asdict(cfg)
    pipes, procs = workers.start(worker, [(cfg_dict, firsts[w], n, levels[w], a.ckpt) for w, n in enumerate(per)])
    log = Path(a.out).with_suffix(".log").open("w")
    t0, lr, it, samples = time.time(), cfg.lr, 0, 0
    ended: list = []
    torch.set_num_threads(2)
    try:
        while time.time() - t0 < a.minutes * 60:
            res = exchange(pipes, policy)
            batch = merge(res)
            samples += batch["rew"].size
            for r in res:
                ended += r["episodes"]
            policy.train()
            lr, terms = update(policy, opt, batch, cfg, lr, actor=it >= cfg.critic_warmup, teacher=teacher)
            it += 1
            if it % 10 == 0:
                line = _progress(it, samples, time.time() - t0, batch, lr, policy, terms, ended)
                ended = []
                log.write(json.dumps(line) + "\n")
                log.flush()
                print(json.dumps(line), flush=True)
    finally:
        workers.stop(pipes, procs)
        log.close()
    _save(a, obj, policy, it, samples)


def _save(a, obj: dict, policy, it: int, samples: int) -> None:
    """The fine-tuned student as a checkpoint of the shape it came in, the pilot's options in its infos."""
    out = dict(obj)
    out["model_state_dict"] = policy.model.state_dict()
    out["optimizer_state_dict"] = {}
    infos = dict(obj.get("infos", {}))
    options = {k: v for k, v in vars(a).items() if k not in ("ckpt", "out")}  # no path of this machine
    infos["ppo_pilot"] = json.dumps({"from": Path(a.ckpt).name, "iterations": it, "samples": samples, **options})
    out["infos"] = infos
    buf = io.BytesIO()
    torch.save(out, buf)
    atomic_write_bytes(Path(a.out), buf.getvalue())
    print(f"wrote {a.out}: {it} iterations, {samples} samples")


if __name__ == "__main__":
    main()
