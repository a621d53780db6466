"""PPO fine-tuning's loop (rsl_rl's runner): the learner sends its weights, the workers' rollouts come
back, `finetune.update` runs; progress lines, curriculum levels, resumable state and the checkpoint.
See `finetune` for the algorithm."""

from __future__ import annotations

import copy
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.portable import portable_infos
from cmr_deploy.learn import runner, workers
from cmr_deploy.learn.config import FinetuneConfig
from cmr_deploy.learn.finetune import build_policy, make_optimizer, update
from cmr_deploy.learn.layout import group_sizes, split_even
from cmr_deploy.learn.nn import checkpoint
from cmr_deploy.learn.nn.perceptive import layer_spec
from cmr_deploy.learn.ppo_rollout import worker_collector


def exchange(pipes: list, policy: nn.Module) -> list[dict]:
    """Send the policy's weights to every rollout worker; their rollouts, in worker order."""
    state = {k: v.detach().clone() for k, v in policy.state_dict().items()}
    for pipe in pipes:
        pipe.send((state,))
    return [pipe.recv() for pipe in pipes]


def merge(res: list[dict]) -> dict:
    """The workers' rollouts as one batch, environments side by side ([T, E] and [T + 1, E] for priv)."""
    return {k: np.concatenate([r[k] for r in res], axis=1) for k in ("obs", "priv", "act", "mu", "logp", "rew", "done")}


class PpoRun:
    """One PPO fine-tuning run (rsl_rl's runner): the policy, its frozen teacher and optimizer, the
    workers and their groups' curriculum levels; each iteration `collect` (the workers' rollouts, one
    batch), `update` (`finetune.update`), `log`; `save` writes the checkpoint or the resumable state."""

    def __init__(self, cfg: FinetuneConfig, resume: bool, echo):
        cfg.check()
        for p in (cfg.teacher, cfg.teacher_contract):
            if not Path(p).is_file():
                raise CmrError(f"file not found: {p}")
        self.cfg = cfg
        torch.manual_seed(cfg.seed)
        self.policy, self.contract = policy, contract = build_policy(cfg)
        # the anchor's reference: the blind teacher as read, never trained (a copy, not a second read)
        self.teacher = copy.deepcopy(nn.Sequential(policy.actor.first, *policy.actor.rest)).eval().requires_grad_(False)
        self.opt = make_optimizer(policy, cfg)
        self.out = Path(cfg.out)
        self.state_path = runner.state_path(self.out)
        per = split_even(cfg.envs, cfg.workers)
        n_groups = [len(group_sizes(n, cfg.group)) for n in per]
        self.it0, self.samples, wall0, self.lr, history = 0, 0, 0.0, cfg.lr, []
        self.levels = [[0] * k for k in n_groups]
        src = self.state_path if self.state_path.is_file() else self.out  # the checkpoint holds the same
        if resume and src.is_file():
            st = runner.read_state(src, policy, self.opt)
            self.it0, self.samples, wall0, self.lr = st["iter"], st["samples"], st["wall_s"], st["lr"]
            self.levels, history = st["levels"], st["history"]
            echo(f"resumed from {src} at iteration {self.it0}")
        self.progress = runner.Progress("ppo", cfg.iterations, cfg.log_every, cfg.save_every, cfg.minutes, echo,
                                        wall0, history)
        firsts = np.cumsum([0, *n_groups]).tolist()  # each worker's first group index
        cfg_dict = dataclasses.asdict(cfg)
        jobs = [(cfg_dict, firsts[w], n, self.levels[w]) for w, n in enumerate(per)]
        self.pipes, self.procs = workers.start(worker_collector, jobs)
        self.last: dict = {}
        self.ended: list = []  # episodes ended since the last log line
        self.arch = {
            "method": "perceptive-teacher",
            "layers": layer_spec(nn.Sequential(policy.actor.first, *policy.actor.rest)),
            "blind_dim": policy.blind_dim,
            "map_dim": contract.term_dim("height_map"),
        }
        torch.set_num_threads(2)

    def collect(self) -> tuple[list[dict], dict, dict]:
        """The workers' rollouts with the policy as it is now; (their results, one batch, the times)."""
        t0 = time.perf_counter()
        res = exchange(self.pipes, self.policy)
        t1 = time.perf_counter()
        batch = merge(res)
        self.samples += batch["rew"].size
        self.levels = [r["levels"] for r in res]
        return res, batch, {"t0": t0, "t1": t1}

    def update(self, it: int, batch: dict) -> dict:
        """One PPO update (the critic alone during the warm-up); its loss terms."""
        self.policy.train()
        self.lr, terms = update(self.policy, self.opt, batch, self.cfg, self.lr, actor=it >= self.cfg.critic_warmup,
                                teacher=self.teacher)
        return terms

    def log(self, it: int, res: list[dict], batch: dict, terms: dict, times: dict) -> None:
        """The losses, reward, step size and curriculum levels per terrain (success and falls of the
        episodes ended since the last line): the progress line and its history."""
        cfg = self.cfg
        by_terrain: dict[str, list[int]] = {}
        for r in res:
            for name, lv in zip(r["terrains"], r["levels"]):
                by_terrain.setdefault(name, []).append(lv)
            self.ended += r["episodes"]
        last = {
            **terms,
            "reward": float(batch["rew"].mean()),
            "done_rate": float(batch["done"].mean()),
            "lr": self.lr,
            "std": float(self.policy.log_std.detach().exp().mean()),
            **{f"level_{k}": float(np.mean(v)) for k, v in by_terrain.items()},
            "collect_per_s": batch["rew"].size / max(max(r["worker_s"] for r in res), 1e-9),
            "update_s": time.perf_counter() - times["t1"],
            "rollout_s": times["t1"] - times["t0"],
        }
        if it % cfg.log_every == 0 or it == cfg.iterations - 1:
            for name in by_terrain:
                mine = [(s, f) for t, _, s, f in self.ended if t == name]
                if mine:
                    last[f"success_{name}"] = float(np.mean([s for s, _ in mine]))
                    last[f"falls_{name}"] = float(np.mean([f for _, f in mine]))
            self.ended = []
        self.last = last
        self.progress.log(it, self.samples, last)

    def save(self, path: Path, iterations: int) -> None:
        infos = portable_infos(
            {
                "samples": self.samples,
                "wall_s": round(self.progress.wall, 1),
                "lr": self.lr,
                "levels": self.levels,
                "history": json.dumps(self.progress.history),
                "config": dataclasses.asdict(self.cfg),
                "command": " ".join(sys.argv),
                "final": self.last,
            }
        )
        checkpoint.save(path, self.policy, self.contract, self.opt, iterations, infos, arch=self.arch)


def finetune(cfg: FinetuneConfig, resume: bool = False, echo=print) -> dict:
    """Run PPO fine-tuning; write the checkpoint (and its resumable state every save_every iterations)."""
    run = PpoRun(cfg, resume, echo)
    it = run.it0
    try:
        for it in range(run.it0, cfg.iterations):
            res, batch, times = run.collect()
            terms = run.update(it, batch)
            run.log(it, res, batch, terms, times)
            if run.progress.state_due(it):
                run.save(run.state_path, it + 1)
            if run.progress.budget_spent(it):
                break
    finally:
        workers.stop(run.pipes, run.procs)
    run.save(run.out, it + 1)
    run.save(run.state_path, it + 1)
    return {"iterations": it + 1, "samples": run.samples, "wall_s": round(run.progress.wall, 1), "final": run.last}
