"""Noise model: bounds and mean, the cases' channels, case II vs case III."""

from __future__ import annotations

import numpy as np
import pytest

from cmr_deploy.core.errors import CmrError
from cmr_deploy.sim.noise import PROPRIO_SCALES, NoiseConfig, ObservationNoise


def clean():
    return {
        "dof_pos": np.zeros(29),
        "dof_vel": np.zeros(29),
        "base_ang_vel": np.zeros(3),
        "projected_gravity": np.array([0.0, 0.0, -1.0]),
        "command": np.array([0.5, 0.0, 0.1]),
        "last_action": np.ones(29),
    }


def noisy_proprio(noise: ObservationNoise, v: dict, rng) -> dict:
    """One instance's proprioceptive noise: values as (1, d), draws from `rng`."""
    batch = {k: x[None] for k, x in v.items()}
    u = noise.draw([rng], noise.draw_size({k: x.size for k, x in v.items()}, 0))
    noise.proprio(batch, u)
    v.update({k: x[0] for k, x in batch.items()})
    return v


def noisy_heights(noise: ObservationNoise, h: np.ndarray, rng) -> np.ndarray:
    """One instance's perception noise on a (rows, cols) scan."""
    return noise.heights(h[None], noise.draw([rng], h.size + 2))[0]


def test_bounds_and_mean():
    noise = ObservationNoise(NoiseConfig(alpha_proprio=2.0))
    rng = np.random.default_rng(0)
    draws = []
    for _ in range(2000):
        v = clean()
        noisy_proprio(noise, v, rng)
        draws.append(v["dof_vel"])
    d = np.array(draws)
    bound = PROPRIO_SCALES["dof_vel"] * 2.0
    assert np.abs(d).max() <= bound and np.abs(d).max() > 0.99 * bound
    assert abs(d.mean()) < 0.02 * bound  # zero mean (std of the mean ~ 0.0026 * bound)
    assert d.std() == pytest.approx(bound / np.sqrt(3), rel=0.02)  # uniform on [-b, b]


def test_commands_and_actions_never_noised():
    v = clean()
    noisy_proprio(ObservationNoise(NoiseConfig.from_case("V")), v, np.random.default_rng(0))
    np.testing.assert_array_equal(v["command"], clean()["command"])
    np.testing.assert_array_equal(v["last_action"], clean()["last_action"])


def test_case_I_leaves_proprioception_exact():
    v = clean()
    noisy_proprio(ObservationNoise(NoiseConfig.from_case("I")), v, np.random.default_rng(0))
    for k in clean():
        np.testing.assert_array_equal(v[k], clean()[k])
    h = noisy_heights(ObservationNoise(NoiseConfig.from_case("I")), np.zeros((15, 15)), np.random.default_rng(0))
    assert np.abs(h).max() > 0.01


def test_case_II_is_100x_smaller_than_case_III():
    def deltas(case):
        v = clean()
        n = ObservationNoise(NoiseConfig.from_case(case))
        noisy_proprio(n, v, np.random.default_rng(7))
        h = noisy_heights(n, np.zeros((15, 15)), np.random.default_rng(8))  # flat: extension changes nothing
        return np.concatenate([v["dof_pos"], v["dof_vel"], v["base_ang_vel"], v["projected_gravity"] + [0, 0, 1]]), h

    p2, h2 = deltas("II")
    p3, h3 = deltas("III")
    np.testing.assert_allclose(p2 * 100, p3, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(h2 * 100, h3, rtol=1e-9, atol=1e-12)


def test_height_noise_ranges_and_extension():
    n = ObservationNoise(NoiseConfig(alpha_percept=1.0))
    rng = np.random.default_rng(0)
    flat = np.zeros((15, 15))
    hs = np.array([noisy_heights(n, flat, rng) for _ in range(500)])
    # offset in [-0.05, 0.02] plus per-cell +-0.02
    assert hs.min() >= -0.07 - 1e-12 and hs.max() <= 0.04 + 1e-12
    step = np.zeros((15, 15))
    step[8:] = 0.2
    widened = sum(np.median(noisy_heights(n, step, rng)[7]) > 0.1 for _ in range(400))
    assert 0.5 * 400 < widened < 0.7 * 400  # row 7 takes the step's height in ~60 % of scans


def test_custom_levels_and_errors():
    c = NoiseConfig.custom(1.5, "percept")
    assert (c.alpha_proprio, c.alpha_percept) == (0.0, 1.5)
    with pytest.raises(CmrError, match="unknown channel 'sonar'"):
        NoiseConfig.custom(1.0, "proprio,sonar")
    with pytest.raises(CmrError, match="unknown noise case 'VI'"):
        NoiseConfig.from_case("VI")


def test_extension_is_a_3x3_max_filter():
    from cmr_deploy.sim.noise import _extend

    h = np.random.default_rng(0).normal(size=(15, 15))
    p = np.pad(h, 1, mode="edge")
    naive = np.max([p[i : i + 15, j : j + 15] for i in range(3) for j in range(3)], axis=0)
    np.testing.assert_array_equal(_extend(h), naive)
    np.testing.assert_array_equal(_extend(np.stack([h, -h]))[1], _extend(-h))  # per instance over a batch


def test_proprio_terms_limit_the_noise_to_the_named_terms():
    """cmr-train --noise-terms: only the named terms move; the others stay exact; a wrong name is refused."""
    noise = ObservationNoise(NoiseConfig(alpha_proprio=2.0, proprio_terms=("base_ang_vel", "projected_gravity")))
    v = noisy_proprio(noise, clean(), np.random.default_rng(0))
    for k in ("dof_pos", "dof_vel", "command", "last_action"):
        np.testing.assert_array_equal(v[k], clean()[k])
    for k in ("base_ang_vel", "projected_gravity"):
        assert np.abs(v[k] - clean()[k]).max() > 0
        assert np.abs(v[k] - clean()[k]).max() <= 2.0 * PROPRIO_SCALES[k]
    assert noise.draw_size({k: x.size for k, x in clean().items()}, 0) == 6
    with pytest.raises(CmrError, match="unknown proprioceptive noise term 'imu'"):
        NoiseConfig(alpha_proprio=1.0, proprio_terms=("imu",))
