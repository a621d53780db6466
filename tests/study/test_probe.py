"""Contraction probe on a policy whose latent is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from support.helpers import perceptive_contract
from support.onnx_models import linear_policy

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.run_config import RunConfig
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


def test_a_noise_free_probe_is_refused(tmp_path):
    """Issue #61: without noise on what the policy observes the twin is the main run, every deviation 0 and
    every factor from 0 steps: refused in one line (exit 2) before any episode, by the API and by
    cmr-sim2sim --probe at its default noise (none); height-map noise alone on a blind policy likewise."""
    import dataclasses

    from support.helpers import assert_refused, invoke

    from cmr_deploy.cli.sim2sim import main as sim2sim

    c = perceptive_contract()
    path = linear_policy(tmp_path / "z.onnx", c, latent_dim=4)
    with pytest.raises(CmrError, match="expected noise on what z observes, found noise none"):
        probe(path, RunConfig(episodes=1, duration=0.2, noise=NoiseConfig()))
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", path, "--probe", "--episodes", 1, "--duration", 0.2, "--metrics-out", out])
    assert_refused(r, "--probe", "expected noise on what z observes", "found noise none")
    assert not out.exists()
    blind = dataclasses.replace(c, terms=[t for t in c.terms if t.name != "height_map"], height_map=None)
    bpath = linear_policy(tmp_path / "blind.onnx", blind, latent_dim=4)
    r = invoke(sim2sim, ["--policy", bpath, "--probe", "--noise-case", "I", "--episodes", 1, "--duration", 0.2])
    assert_refused(r, "expected noise on what blind observes", "found noise I")


def test_a_figure_measured_from_nothing_is_null_with_its_reason(tmp_path):
    """A latent that reads only the (never noised) command: every deviation is 0, so the contraction factor
    and the impulse's decay and area have no steps to come from. The results file
    holds each as null with a "<key>_null_reason" beside it, strict JSON (no NaN token), and the command
    prints why."""
    import json

    from support.helpers import invoke

    from cmr_deploy.cli.sim2sim import main as sim2sim

    c = perceptive_contract()
    a, b = c.term_slices()["command"]
    w2 = np.zeros((c.obs_dim, 3))
    w2[a:b] = np.eye(3)
    path = linear_policy(tmp_path / "cmd.onnx", c, latent_weight=w2)
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", path, "--probe", "--noise-case", "I", "--episodes", 1, "--duration", 0.4,
                         "--metrics-out", out])
    assert r.exit_code == 0, r.output
    assert "contraction factor none (no step followed one with a nonzero latent deviation)" in r.output
    text = out.read_text()
    res = json.loads(text, parse_constant=lambda t: pytest.fail(f"a {t} token in the results file"))
    fresh, imp = res["probe"]
    assert fresh["contraction_factor"] is None and "nonzero latent deviation" in fresh["contraction_factor_null_reason"]
    for measured in ("lipschitz_ratio", "relative_deviation"):  # 0, measured: the noise moves nothing it reads
        assert fresh[measured] == 0.0 and f"{measured}_null_reason" not in fresh
    assert imp["decay_factor"] is None and imp["area"] is None and imp["area_null_reason"]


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
