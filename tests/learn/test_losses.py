"""The methods' losses on small cases computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cmr_deploy.learn.nn.losses import contraction, gradient_penalty, info_nce  # noqa: E402


def test_info_nce_three_samples_by_hand():
    z = torch.tensor([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    zp = torch.tensor([[2.0, 0.0], [1.0, 1.0], [0.0, -1.0]])
    tau = 0.5
    zn = z.numpy() / np.linalg.norm(z.numpy(), axis=1, keepdims=True)
    pn = zp.numpy() / np.linalg.norm(zp.numpy(), axis=1, keepdims=True)
    loss = 0.0
    for i in range(3):
        logits = [float(zn[i] @ pn[j]) / tau for j in range(3)]
        loss += -(logits[i] - math.log(sum(math.exp(v) for v in logits)))
    assert info_nce(z, zp, tau).item() == pytest.approx(loss / 3, rel=1e-6)


def test_info_nce_prefers_aligned_positives():
    z = torch.eye(3)
    assert info_nce(z, z, 0.04).item() < 1e-6  # perfect alignment, orthogonal negatives
    assert info_nce(z, z.roll(1, 0), 0.04).item() > 10


def test_contraction_zero_exactly_when_every_pair_contracts_by_kappa():
    rng = np.random.default_rng(0)
    z_t, z_tp = (torch.tensor(rng.normal(size=(5, 4))) for _ in range(2))
    d = z_t - z_tp
    z_next = torch.tensor(rng.normal(size=(5, 4)))
    kappa = 0.1
    # S_{t+1} = kappa^2 S_t exactly: the pair's distance shrinks by kappa
    assert contraction(z_t, z_tp, z_next, z_next - kappa * d, kappa).item() == pytest.approx(0.0, abs=1e-12)
    assert contraction(z_t, z_tp, z_next, z_next - 0.5 * kappa * d, kappa).item() == 0.0
    # one pair contracting less than kappa makes it positive: (1.2^2 - 1) kappa^2 S / N for that pair
    shrink = torch.full((5, 1), kappa, dtype=torch.float64)
    shrink[2] = 1.2 * kappa
    loss = contraction(z_t, z_tp, z_next, z_next - shrink * d, kappa).item()
    s2 = float((d[2] ** 2).sum())
    assert loss == pytest.approx((1.44 - 1.0) * kappa**2 * s2 / 5, rel=1e-9)


def test_gradient_penalty_linear_gaussian_closed_form():
    """||d/ds log N(a; W s, Sigma)||^2 = ||W^T Sigma^-1 (a - W s)||^2."""
    rng = np.random.default_rng(1)
    W = torch.tensor(rng.normal(size=(3, 5)))
    sigma = torch.tensor([0.5, 1.0, 2.0], dtype=torch.float64)
    s = torch.tensor(rng.normal(size=(4, 5)), requires_grad=True)
    a = torch.tensor(rng.normal(size=(4, 3)))
    dist = torch.distributions.Normal(s @ W.T, sigma)
    gp = gradient_penalty(dist.log_prob(a).sum(-1), s)
    g = ((a - s.detach() @ W.T) / sigma**2) @ W  # rows: W^T Sigma^-1 (a - W s)
    assert gp.item() == pytest.approx(float((g**2).sum(-1).mean()), rel=1e-9)


def test_policy_gradient_penalty_estimates_the_jacobian_norm_over_std():
    """For mu = W s, E || d log pi(a|s) / ds ||^2 over a ~ pi = sum_k ||W_k||^2 / std_k^2: the one-sample
    estimate averages to it (20000 states, one action draw each)."""
    from cmr_deploy.learn.nn.losses import policy_gradient_penalty

    torch.manual_seed(0)
    w = torch.randn(3, 5)
    std = torch.tensor([0.5, 1.0, 2.0])
    s = torch.randn(20000, 5, requires_grad=True)
    est = policy_gradient_penalty(s @ w.T, s, std).item()
    exact = float(((w**2).sum(1) / std**2).sum())
    assert est == pytest.approx(exact, rel=0.03)


def test_lcp_with_weight_zero_trains_exactly_like_naive(tmp_path, teacher_onnx):
    """The LCP student is the naive one plus its penalty: at weight 0 the same seed gives the same weights."""
    from dataclasses import replace

    from cmr_deploy.learn.distill import smoke_config
    from cmr_deploy.learn.distill_runner import train
    from cmr_deploy.learn.nn.checkpoint import read

    states = {}
    for method in ("naive", "lcp"):
        cfg = replace(smoke_config(str(tmp_path / f"{method}.pt"), method), gp_weight=0.0, iterations=2)
        train(cfg, echo=lambda s: None)
        states[method] = read(tmp_path / f"{method}.pt")["model_state_dict"]
    assert states["naive"].keys() == states["lcp"].keys()
    for k, v in states["naive"].items():
        assert torch.equal(v, states["lcp"][k]), k


def test_hard_weighted_imitation_by_hand():
    """--hard-weight k: the mean of e_i weighted by 1 + k e_i / mean(e), the weights constant in the gradient;
    k = 0 is the mean square."""
    from cmr_deploy.learn.distill import imitation

    a = torch.zeros(3, 1)
    mean = torch.tensor([[1.0], [-1.0], [2.0]], requires_grad=True)  # e = 1, 1, 4; mean(e) = 2
    assert float(imitation(mean, a, 0.0)) == pytest.approx(2.0)
    loss = imitation(mean, a, 2.0)  # w = 2, 2, 5
    assert float(loss) == pytest.approx((2 * 1 + 2 * 1 + 5 * 4) / 9)
    loss.backward()  # d/d mu_i of sum w_i e_i / sum w = w_i * 2 mu_i / 9
    assert mean.grad.flatten().tolist() == pytest.approx([4 / 9, -4 / 9, 20 / 9])
