"""Contraction probe on a policy whose latent is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import perceptive_contract
from onnx_models import linear_policy

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.episodes import RunConfig
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.study.probe import probe


def test_linear_latent_has_its_gain_as_lipschitz_ratio(tmp_path):
    """latent = c * height_map: under percept-only noise, ||z - z'|| / ||s - s'|| = c exactly."""
    c = perceptive_contract()
    a, b = c.term_slices()["height_map"]
    gain = 0.3
    w2 = np.zeros((c.obs_dim, b - a))
    w2[a:b] = gain * np.eye(b - a)
    path = linear_policy(tmp_path / "lin.onnx", c, latent_weight=w2)
    res = probe(path, RunConfig(episodes=2, duration=0.4, noise=NoiseConfig.from_case("I")))
    assert res["lipschitz_ratio"] == pytest.approx(gain, rel=1e-4)
    assert res["lipschitz_ratio_max"] == pytest.approx(gain, rel=1e-4)
    # noise is drawn afresh each step: successive deviations are of the same size (no contraction)
    assert 0.5 < res["contraction_factor"] < 2.0
    assert len(res["deviation"]) == 20 and all(d > 0 for d in res["deviation"])


def test_no_noise_no_deviation(tmp_path):
    path = linear_policy(tmp_path / "z.onnx", perceptive_contract(), latent_dim=4)
    res = probe(path, RunConfig(episodes=1, duration=0.2, noise=NoiseConfig()))
    assert all(d == 0.0 for d in res["deviation"])


def test_needs_a_latent(tmp_path):
    path = linear_policy(tmp_path / "n.onnx", perceptive_contract())
    with pytest.raises(CmrError, match="no latent output"):
        probe(path, RunConfig(episodes=1, duration=0.1))


def test_impulse_response_of_a_known_history_weighting(tmp_path):
    """latent = sum_k g^k * (angular velocity in history frame k): one perturbed frame moves the latent
    by g^k of its first deviation k steps later, and by nothing once it has left the 3-frame history."""
    from cmr_deploy.study.probe import IMPULSE_AFTER, impulse

    c = perceptive_contract()
    start, _ = c.term_slices()["history"]
    frame = sum(c.term_dim(t.name) for t in c.history.terms)  # frame-major, newest first
    g = 0.5
    w2 = np.zeros((c.obs_dim, 3))
    for k in range(c.history.length):
        w2[start + k * frame : start + k * frame + 3] = g**k * np.eye(3)
    path = linear_policy(tmp_path / "h.onnx", c, latent_weight=w2)
    res = impulse(path, RunConfig(episodes=2, duration=1.0, noise=NoiseConfig.custom(1.0, "proprio")))
    assert res["mode"] == "impulse" and res["history"] == 3 and res["episodes_used"] == 2
    assert len(res["response"]) == 3 + IMPULSE_AFTER
    np.testing.assert_allclose(res["response"][:3], [1.0, g, g * g], rtol=1e-4)
    assert max(res["response"][3:]) < 1e-4
    assert res["decay_factor"] == pytest.approx(g, rel=1e-4)
    assert res["area"] == pytest.approx(1 + g + g * g, rel=1e-3)
