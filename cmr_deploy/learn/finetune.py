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

import numpy as np
import torch
from torch import nn

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks.source import load_contract_file
from cmr_deploy.learn.config import FinetuneConfig
from cmr_deploy.learn.nn.perceptive import PerceptivePolicy, mlp_from_onnx
from cmr_deploy.learn.nn.ppo import adapt_lr, gae, gaussian_kl, normalize, ppo_loss, value_loss
from cmr_deploy.learn.student_contract import perceptive_observation


def build_policy(cfg: FinetuneConfig) -> tuple[PerceptivePolicy, PolicyContract]:
    teacher_c = load_contract_file(cfg.teacher_contract)
    pc = perceptive_observation(teacher_c)
    net = mlp_from_onnx(cfg.teacher)
    if net[0].in_features != teacher_c.obs_dim:
        raise CmrError(f"{cfg.teacher}: input {net[0].in_features}, contract {teacher_c.obs_dim}")
    return PerceptivePolicy(net, teacher_c.obs_dim, pc.term_dim("height_map"), cfg.init_std), pc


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
