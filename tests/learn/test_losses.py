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


def test_the_ratio_form_is_met_by_contraction_not_by_a_latent_that_shrinks():
    """Issue #62: the hinge E[S_t+1 - kappa^2 S_t]_+ falls a hundredfold when every latent difference is
    ten times smaller at an unchanged ratio; the ratio form E[S_t+1 / sg(S_t) - kappa^2]_+ does not move,
    is (r^2 - kappa^2) for pairs that keep r of their distance, 0 for pairs that contract by kappa, and
    passes no gradient through S_t."""
    rng = np.random.default_rng(1)
    z_t, z_next = (torch.tensor(rng.normal(size=(6, 4))) for _ in range(2))
    d = torch.tensor(rng.normal(size=(6, 4)))
    kappa, r = 0.1, 0.8

    def both(scale: float) -> tuple[float, float]:
        args = (z_t, z_t - scale * d, z_next, z_next - scale * r * d, kappa)
        return contraction(*args).item(), contraction(*args, form="ratio").item()

    (h1, q1), (h2, q2) = both(1.0), both(0.1)
    assert h2 == pytest.approx(h1 / 100, rel=1e-9) and q2 == pytest.approx(q1, rel=1e-9)
    assert q1 == pytest.approx(r**2 - kappa**2, rel=1e-9)
    assert contraction(z_t, z_t - d, z_next, z_next - 0.5 * kappa * d, kappa, form="ratio").item() == 0.0
    zp, znp = (z_t - d).clone().requires_grad_(True), (z_next - r * d).clone().requires_grad_(True)
    contraction(z_t, zp, z_next, znp, kappa, form="ratio").backward()
    assert zp.grad is None and float(znp.grad.abs().max()) > 0.0  # S_t held fixed, S_t+1 pushed down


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


def _cmr_pair_batch(contract, rng: np.random.Generator, n: int = 3) -> tuple[dict, object]:
    """A CMR student on `contract` and a minibatch of pairs from two observation builders: the main one
    (s_t, s_t+1) and a twin's (s'_t, s'_t+1: the twin's next observation, a fresh draw), the twin's
    values at t equal to the main's, so s'_t = s_t and only the fresh draw at t+1 parts them."""
    from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig
    from cmr_deploy.policy.observation import ObservationBuilder

    main, twin = ObservationBuilder(contract, n), ObservationBuilder(contract, n)
    dims = {t.name: contract.term_dim(t.name) for t in contract.terms if t.name != "history"}
    v0 = {k: rng.normal(size=(n, d)) for k, d in dims.items()}
    v1 = {k: rng.normal(size=(n, d)) for k, d in dims.items()}
    fresh = {k: v + rng.normal(size=v.shape) for k, v in v1.items()}  # the twin's new draw at t+1
    s, s2 = main.build(v0), twin.build(v0)
    s_next, s2_next = main.build(v1), twin.build(fresh)
    b = {k: torch.from_numpy(v) for k, v in dict(s=s, s2=s2, s_next=s_next, s2_next=s2_next).items()}
    b["a"] = torch.zeros(n, len(contract.action_joints))
    torch.manual_seed(0)
    return b, ActorCritic(ArchConfig.from_contract("cmr", contract))


def test_contraction_pairs_carry_the_twin_not_a_fresh_draw(teacher_contract):
    """Issue #62: the Lipschitz term's successor pair is s'_t's own successor. An unperturbed twin at t
    (s'_t = s_t) stays unperturbed at t+1, so the term and S_t+1 are zero; the shipped students' pairs
    ("twin": each step a fresh draw) make S_t+1 > 0 = kappa^2 S_t, every pair a violation."""
    from dataclasses import replace

    from cmr_deploy.learn.config import TrainConfig
    from cmr_deploy.learn.distill import loss_of, method_terms
    from cmr_deploy.learn.student_contract import cmr_observation

    b, model = _cmr_pair_batch(cmr_observation(teacher_contract), np.random.default_rng(3))
    cfg = TrainConfig()
    terms = method_terms(model, b, cfg)
    assert float(terms["contraction"]) == 0.0
    assert float(terms["contraction_violation"]) == 0.0
    old = method_terms(model, b, replace(cfg, contraction_pairs="twin"))
    assert float(old["contraction"]) > 0.0
    assert float(old["contraction_violation"]) == 1.0
    # the diagnostics are logged, not trained: the loss is the sum of the other terms
    assert float(loss_of(old)) == pytest.approx(float(old["imitation"] + old["infonce"] + old["contraction"]))


def test_successor_twin_is_what_a_twin_history_sees_without_a_new_draw(teacher_contract):
    """successor_twin(s_t+1, s'_t) is the twin builder's next observation when it is given the main's values
    at t+1 (no new draw): its history's older frames are s'_t's frames, everything else s_t+1's."""
    from cmr_deploy.learn.distill import successor_twin
    from cmr_deploy.learn.nn.models import ArchConfig
    from cmr_deploy.learn.student_contract import cmr_observation
    from cmr_deploy.policy.observation import ObservationBuilder

    c = cmr_observation(teacher_contract)
    rng = np.random.default_rng(4)
    main, twin = ObservationBuilder(c, 2), ObservationBuilder(c, 2)
    dims = {t.name: c.term_dim(t.name) for t in c.terms if t.name != "history"}
    for _ in range(3):  # a few steps, so the histories hold distinct frames
        v = {k: rng.normal(size=(2, d)) for k, d in dims.items()}
        main.build(v)
        s2 = twin.build({k: x + rng.normal(size=x.shape) for k, x in v.items()})
    v1 = {k: rng.normal(size=(2, d)) for k, d in dims.items()}
    s_next, expected = main.build(v1), twin.build(v1)
    hist = ArchConfig.from_contract("cmr", c).encoder_in[0]
    got = successor_twin(torch.from_numpy(s_next), torch.from_numpy(s2), hist, c.history.length)
    assert torch.equal(got, torch.from_numpy(expected))
    assert not np.array_equal(expected, s_next)  # the carried frames differ: the test can fail


def test_contraction_stats_by_hand():
    from cmr_deploy.learn.nn.losses import contraction_stats

    z = torch.zeros(4, 2)
    zp = torch.tensor([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0], [3.0, 0.0]])  # S_t = 1, 4, 2, 9
    zpn = torch.tensor([[0.05, 0.0], [0.0, 1.0], [0.05, 0.05], [0.0, 0.0]])  # S_t+1 = 0.0025, 1, 0.005, 0
    violation, ratio, s_t = contraction_stats(z, zp, z, zpn, 0.1)  # kappa^2 S_t = 0.01, 0.04, 0.02, 0.09
    assert float(violation) == pytest.approx(0.25)  # only the second (1 > 0.04)
    assert float(ratio) == pytest.approx((0.0025 + 0.25 + 0.0025 + 0.0) / 4)
    assert float(s_t) == pytest.approx((1 + 4 + 2 + 9) / 4)
