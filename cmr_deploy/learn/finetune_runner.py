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


def finetune(cfg: FinetuneConfig, resume: bool = False, echo=print) -> dict:
    """Run PPO fine-tuning; write the checkpoint (and its resumable state every save_every iterations)."""
    cfg.check()
    for p in (cfg.teacher, cfg.teacher_contract):
        if not Path(p).is_file():
            raise CmrError(f"file not found: {p}")
    torch.manual_seed(cfg.seed)
    policy, contract = build_policy(cfg)
    # the anchor's reference: the blind teacher as read, never trained (a copy, not a second read)
    teacher = copy.deepcopy(nn.Sequential(policy.actor.first, *policy.actor.rest)).eval().requires_grad_(False)
    opt = make_optimizer(policy, cfg)
    out = Path(cfg.out)
    state_path = runner.state_path(out)
    per = split_even(cfg.envs, cfg.workers)
    n_groups = [len(group_sizes(n, cfg.group)) for n in per]
    it0, samples, wall0, lr, history = 0, 0, 0.0, cfg.lr, []
    levels = [[0] * k for k in n_groups]
    src = state_path if state_path.is_file() else out  # the checkpoint holds the same (committed; the state is not)
    if resume and src.is_file():
        st = runner.read_state(src, policy, opt)
        it0, samples, wall0, lr = st["iter"], st["samples"], st["wall_s"], st["lr"]
        levels, history = st["levels"], st["history"]
        echo(f"resumed from {src} at iteration {it0}")
    progress = runner.Progress("ppo", cfg.iterations, cfg.log_every, cfg.save_every, cfg.minutes, echo, wall0, history)
    firsts = np.cumsum([0, *n_groups]).tolist()  # each worker's first group index
    cfg_dict = dataclasses.asdict(cfg)
    pipes, procs = workers.start(worker_collector, [(cfg_dict, firsts[w], n, levels[w]) for w, n in enumerate(per)])
    it, last = it0, {}
    ended: list = []  # episodes ended since the last log line

    def save(path: Path, it: int) -> None:
        infos = portable_infos(
            {
                "samples": samples,
                "wall_s": round(progress.wall, 1),
                "lr": lr,
                "levels": levels,
                "history": json.dumps(progress.history),
                "config": dataclasses.asdict(cfg),
                "command": " ".join(sys.argv),
                "final": last,
            }
        )
        checkpoint.save(path, policy, contract, opt, it, infos, arch=arch)

    arch = {
        "method": "perceptive-teacher",
        "layers": layer_spec(nn.Sequential(policy.actor.first, *policy.actor.rest)),
        "blind_dim": policy.blind_dim,
        "map_dim": contract.term_dim("height_map"),
    }
    torch.set_num_threads(2)
    try:
        for it in range(it0, cfg.iterations):
            t0 = time.perf_counter()
            res = exchange(pipes, policy)
            t1 = time.perf_counter()
            batch = merge(res)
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
            if it % cfg.log_every == 0 or it == cfg.iterations - 1:
                for name in by_terrain:  # success and falls of the episodes ended since the last line
                    mine = [(s, f) for t, _, s, f in ended if t == name]
                    if mine:
                        last[f"success_{name}"] = float(np.mean([s for s, _ in mine]))
                        last[f"falls_{name}"] = float(np.mean([f for _, f in mine]))
                ended = []
            progress.log(it, samples, last)
            if progress.state_due(it):
                save(state_path, it + 1)
            if progress.budget_spent(it):
                break
    finally:
        workers.stop(pipes, procs)
    save(out, it + 1)
    save(state_path, it + 1)
    return {"iterations": it + 1, "samples": samples, "wall_s": round(progress.wall, 1), "final": last}
