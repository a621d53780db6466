"""The methods' auxiliary losses, each as its equation (paper notation in the comments).

Pairs and samples, as the training tool draws them:
- s_t and s'_t are two observations of the same physical state with independent observation noise
  (the same environment state, two noise draws). s_{t+1} is s_t's successor one control step later and
  s'_{t+1} s'_t's: with the default pairs (`distill.successor_twin`) its history carries s'_t's frames
  and it takes no new draw, so S_{t+1} / S_t is how much of one difference survives a step (issue #62).
- InfoNCE: the positive of s_i is s'_i (its own state, other noise); the negatives are the other
  states of the batch (other environments and times).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def info_nce(z: torch.Tensor, z_pos: torch.Tensor, tau: float = 0.04) -> torch.Tensor:
    """L = -1/N sum_i log( exp(sim(z_i, z_i+) / tau) / sum_j exp(sim(z_i, z_j+) / tau) ), sim = cosine."""
    logits = F.normalize(z, dim=-1) @ F.normalize(z_pos, dim=-1).T / tau  # [i, j] = sim(z_i, z_j+) / tau
    return F.cross_entropy(logits, torch.arange(z.shape[0], device=z.device))


def sq_distance(z: torch.Tensor, z_prime: torch.Tensor) -> torch.Tensor:
    """S = ||phi(s) - phi(s')||^2 per pair."""
    return (z - z_prime).pow(2).sum(-1)


RATIO_FLOOR = 1e-6  # S_t below it (pairs whose noise the encoder already ignores) count as it in "ratio"


def contraction_excess(s_t: torch.Tensor, s_next: torch.Tensor, kappa: float) -> torch.Tensor:
    """[S_{t+1} - kappa^2 S_t]_+ per pair: positive exactly where the pair violates the contraction."""
    return torch.relu(s_next - kappa**2 * s_t)


def contraction(
    z_t: torch.Tensor, z_t_prime: torch.Tensor, z_next: torch.Tensor, z_next_prime: torch.Tensor, kappa: float = 0.1,
    form: str = "hinge",
) -> torch.Tensor:
    """L_Lipschitz = E[ S_{t+1} - kappa^2 S_t ]_+ with S_t = ||phi(s_t) - phi(s'_t)||^2 (form "hinge", the
    paper's). Form "ratio": E[ S_{t+1} / sg(S_t) - kappa^2 ]_+, the same inequality divided by the pair's
    own S_t (held fixed): met only by contraction, where the hinge also falls as the latent's differences
    shrink as a whole at any ratio (issue #62's pilots)."""
    s_t, s_next = sq_distance(z_t, z_t_prime), sq_distance(z_next, z_next_prime)
    if form == "ratio":  # the excess relative to S_t: scale-free, no gradient through the divisor
        return contraction_excess(s_t.detach(), s_next, kappa).div(s_t.detach().clamp_min(RATIO_FLOOR)).mean()
    return contraction_excess(s_t, s_next, kappa).mean()


def contraction_stats(
    z_t: torch.Tensor, z_t_prime: torch.Tensor, z_next: torch.Tensor, z_next_prime: torch.Tensor, kappa: float = 0.1
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The term's diagnostics (detached): the share of pairs that violate it (S_{t+1} > kappa^2 S_t), the
    mean over pairs of S_{t+1} / S_t (kappa^2 where every pair contracts by kappa) and the mean S_t (the
    term also falls when the latent's differences shrink as a whole, at any ratio)."""
    s_t, s_next = sq_distance(z_t, z_t_prime).detach(), sq_distance(z_next, z_next_prime).detach()
    violation = (contraction_excess(s_t, s_next, kappa) > 0).float().mean()
    return violation, (s_next / s_t.clamp_min(1e-12)).mean(), s_t.mean()


def gradient_penalty(log_prob: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
    """LCP: E[ || d log pi(a | s) / d s ||^2 ] (obs must require grad; keeps the graph for backward)."""
    (grad,) = torch.autograd.grad(log_prob.sum(), obs, create_graph=True)
    return grad.pow(2).sum(-1).mean()


def policy_gradient_penalty(mean: torch.Tensor, obs: torch.Tensor, std: torch.Tensor) -> torch.Tensor:
    """LCP on the policy's own actions: E_s E_{a ~ pi(.|s)} || d log pi(a | s) / d s ||^2 for a Gaussian
    pi = N(mu(s), diag std^2): with a = mu + std * v, v ~ N(0, I), the gradient is J^T (v / std), so
    the penalty is || J^T (v / std) ||^2, an unbiased one-sample estimate of sum_k ||dmu_k/ds||^2 / std_k^2
    (one vector-Jacobian product per batch; obs must require grad)."""
    v = torch.randn_like(mean)
    (grad,) = torch.autograd.grad((mean * (v / std)).sum(), obs, create_graph=True)
    return grad.pow(2).sum(-1).mean()


def him_loss(
    v_est: torch.Tensor, v_true: torch.Tensor, z: torch.Tensor, z_target: torch.Tensor, tau: float = 0.04
) -> tuple[torch.Tensor, torch.Tensor]:
    """HIM-style estimator: MSE(v_hat, v) and InfoNCE between the history latent and the
    target encoding of the successor observation (positive: the same trajectory's next step)."""
    return F.mse_loss(v_est, v_true), info_nce(z, z_target, tau)
