"""PPO, the parts that are pure functions of a rollout (rsl_rl's algorithm, in one readable file).

The perceptive teacher's fine-tuning (the perceptive-teacher issue) builds on these; every equation
is here once:
  advantages   GAE:  delta_t = r_t + gamma (1 - done_t) V(s_t+1) - V(s_t),
               A_t = delta_t + gamma lambda (1 - done_t) A_t+1,  returns R_t = A_t + V(s_t)
  surrogate    L_clip = -E[ min(rho_t A_t, clip(rho_t, 1 - eps, 1 + eps) A_t) ],  rho_t = pi(a|s) / pi_old(a|s)
  value        L_V = E[ max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2) ]  (clipped, as rsl_rl)
  entropy      L_H = -E[ H(pi(.|s)) ]
  total        L = L_clip + c_V L_V + c_H L_H
  step size    KL-adaptive: lr / 1.5 when KL(pi_old || pi) > 2 kl_target, lr x 1.5 when < kl_target / 2
Shapes: rollouts are [T, N] (time, environments); `done_t` marks a terminal or truncated step t (the
episode ends after it; truncation bootstraps through `last_value`'s role only at the rollout's end).
"""

from __future__ import annotations

import torch

from cmr_deploy.learn.config import PPOConfig


def gae(
    rewards: torch.Tensor, values: torch.Tensor, dones: torch.Tensor, last_value: torch.Tensor, gamma: float, lam: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """(advantages, returns), each [T, N], from rewards, values, dones [T, N] and V(s_T) [N]."""
    T = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    next_adv = torch.zeros_like(last_value)
    next_value = last_value
    for t in range(T - 1, -1, -1):  # over time only: vectorized over environments
        live = 1.0 - dones[t].float()
        delta = rewards[t] + gamma * live * next_value - values[t]
        next_adv = delta + gamma * lam * live * next_adv
        adv[t] = next_adv
        next_value = values[t]
    return adv, adv + values


def normalize(adv: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Advantages scaled to zero mean and unit std over the minibatch."""
    return (adv - adv.mean()) / (adv.std() + eps)


def surrogate_loss(log_prob: torch.Tensor, old_log_prob: torch.Tensor, adv: torch.Tensor, clip: float) -> torch.Tensor:
    """L_clip = -E[min(rho A, clip(rho, 1 - eps, 1 + eps) A)], rho = exp(log pi - log pi_old)."""
    ratio = torch.exp(log_prob - old_log_prob)
    return -torch.min(ratio * adv, torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * adv).mean()


def value_loss(value: torch.Tensor, old_value: torch.Tensor, returns: torch.Tensor, clip: float) -> torch.Tensor:
    """L_V = E[max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)]."""
    clipped = old_value + torch.clamp(value - old_value, -clip, clip)
    return torch.max((value - returns).pow(2), (clipped - returns).pow(2)).mean()


def gaussian_kl(mu_old: torch.Tensor, std_old: torch.Tensor, mu: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """E over the batch of KL(N(mu_old, std_old) || N(mu, std)), summed over action dimensions."""
    kl = torch.log(std / std_old) + (std_old.pow(2) + (mu_old - mu).pow(2)) / (2.0 * std.pow(2)) - 0.5
    return kl.sum(-1).mean()


def adapt_lr(lr: float, kl: float, cfg: PPOConfig) -> float:
    """KL-adaptive step size: lr / 1.5 above 2 kl_target, lr x 1.5 below kl_target / 2, within [lr_min, lr_max]."""
    if kl > 2.0 * cfg.kl_target:
        lr = lr / 1.5
    elif kl < cfg.kl_target / 2.0:
        lr = lr * 1.5
    return min(max(lr, cfg.lr_min), cfg.lr_max)


def ppo_loss(
    dist: torch.distributions.Normal,
    value: torch.Tensor,
    actions: torch.Tensor,
    old_log_prob: torch.Tensor,
    old_value: torch.Tensor,
    adv: torch.Tensor,
    returns: torch.Tensor,
    cfg: PPOConfig,
) -> tuple[torch.Tensor, dict[str, float]]:
    """L = L_clip + c_V L_V + c_H L_H for one minibatch, with its terms."""
    log_prob = dist.log_prob(actions).sum(-1)
    s = surrogate_loss(log_prob, old_log_prob, adv, cfg.clip)
    v = value_loss(value, old_value, returns, cfg.clip)
    h = dist.entropy().sum(-1).mean()
    total = s + cfg.value_coef * v - cfg.entropy_coef * h
    return total, {"surrogate": float(s.detach()), "value": float(v.detach()), "entropy": float(h.detach())}
