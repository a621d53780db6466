"""PPO's pure parts: GAE against its definition, the clipped surrogate and value losses, KL, step size."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from cmr_deploy.learn.config import PPOConfig  # noqa: E402
from cmr_deploy.learn.nn.ppo import adapt_lr, gae, gaussian_kl, ppo_loss, surrogate_loss, value_loss  # noqa: E402


def test_gae_matches_the_discounted_sum_of_td_errors():
    g = torch.Generator().manual_seed(0)
    T, N, gamma, lam = 7, 3, 0.9, 0.8
    r, v = torch.randn(T, N, generator=g), torch.randn(T, N, generator=g)
    done = torch.zeros(T, N, dtype=torch.bool)
    done[3, 1] = True  # environment 1's episode ends after step 3
    last = torch.randn(N, generator=g)
    adv, ret = gae(r, v, done, last, gamma, lam)
    for n in range(N):
        for t in range(T):
            want, k = 0.0, 0
            for u in range(t, T):  # A_t = sum_k (gamma lam)^k delta_{t+k}, stopping at the episode's end
                nv = 0.0 if done[u, n] else (v[u + 1, n] if u + 1 < T else last[n])
                want += (gamma * lam) ** k * (r[u, n] + gamma * nv - v[u, n])
                k += 1
                if done[u, n]:
                    break
            assert adv[t, n] == pytest.approx(float(want), abs=1e-5)
    assert torch.allclose(ret, adv + v)


def test_surrogate_is_clipped_and_value_loss_takes_the_larger():
    adv = torch.tensor([1.0, -1.0])
    old = torch.zeros(2)
    big = torch.log(torch.tensor([2.0, 2.0]))  # rho = 2 for both
    # positive advantage: the gain stops at 1 + eps; negative: the unclipped (worse) term counts
    assert surrogate_loss(big, old, adv, 0.2) == pytest.approx(-(1.2 * 1.0 + 2.0 * -1.0) / 2)
    v, v_old, ret = torch.tensor([2.0]), torch.tensor([0.0]), torch.tensor([0.0])
    assert value_loss(v, v_old, ret, 0.2) == pytest.approx(4.0)  # max(4, 0.04)


def test_kl_and_adaptive_step():
    mu, std = torch.zeros(4, 2), torch.ones(4, 2)
    assert gaussian_kl(mu, std, mu, std) == pytest.approx(0.0)
    assert gaussian_kl(mu, std, mu + 1.0, std) == pytest.approx(1.0)  # 2 dims x 0.5
    cfg = PPOConfig(kl_target=0.01)
    assert adapt_lr(1e-3, 0.05, cfg) == pytest.approx(1e-3 / 1.5)
    assert adapt_lr(1e-3, 0.001, cfg) == pytest.approx(1.5e-3)
    assert adapt_lr(1e-3, 0.01, cfg) == 1e-3


def test_ppo_loss_gradient_moves_the_mean_toward_positive_advantages():
    mu = torch.zeros(1, 1, requires_grad=True)
    dist = torch.distributions.Normal(mu, torch.ones(1, 1))
    a = torch.tensor([[1.0]])
    old_lp = dist.log_prob(a).sum(-1).detach()
    loss, terms = ppo_loss(
        dist, torch.zeros(1), a, old_lp, torch.zeros(1), torch.tensor([1.0]), torch.zeros(1), PPOConfig()
    )
    loss.backward()
    assert mu.grad.item() < 0  # descending the loss raises mu toward the rewarded action
    assert set(terms) == {"surrogate", "value", "entropy"}
