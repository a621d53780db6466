"""The methods' auxiliary losses, each as its equation (paper notation in the comments).

Pairs and samples, as the training tool draws them:
- s_t and s'_t are two observations of the same physical state with independent observation noise
  (the same environment state, two noise draws); s_{t+1}, s'_{t+1} the same one control step later.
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


def contraction(
    z_t: torch.Tensor, z_t_prime: torch.Tensor, z_next: torch.Tensor, z_next_prime: torch.Tensor, kappa: float = 0.1
) -> torch.Tensor:
    """L_Lipschitz = E[ S_{t+1} - kappa^2 S_t ]_+ with S_t = ||phi(s_t) - phi(s'_t)||^2."""
    s_t = (z_t - z_t_prime).pow(2).sum(-1)
    s_next = (z_next - z_next_prime).pow(2).sum(-1)
    return torch.relu(s_next - kappa**2 * s_t).mean()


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
