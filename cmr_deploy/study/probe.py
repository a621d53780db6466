"""Contraction probe: does the policy's latent contract perturbations, as the CMR paper assumes?

Two modes. `probe` (fresh): a new, independent noise draw for s_t and s'_t at every step, so the
deviation cannot shrink along a trajectory by construction (its factor is about 1 for every method);
it measures how sensitive phi is to the noise. `impulse`: s'_t differs from s_t by one noise draw
at a single step only, and the deviation is followed while the history carries it: this is the
contraction the paper's loss asks for.

Paired evaluation: one physics trajectory (driven by the policy on observation s_t), and at every step
a twin observation s'_t of the same physical state with an independent noise draw (its own history).
The latent of each, z_t = phi(s_t) and z'_t = phi(s'_t), gives d_t = ||z_t - z'_t||. Reported:
  contraction_factor = median over steps of d_{t+1} / d_t          (the paper's kappa, empirically)
  lipschitz_ratio    = median over steps of d_t / ||s_t - s'_t||   (sensitivity of phi to the noise)
  deviation          = mean over episodes of d_t, per step           (latent deviation against time)
  relative_deviation = median_t d_t / spread, spread = RMS distance of the main run's latents from
                       their mean: scale-free, so latents of different norms (HIM's z is unit-norm)
                       compare
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.episodes import RunConfig, make_env
from cmr_deploy.policy.commands import sample_schedule
from cmr_deploy.policy.observation import ObservationBuilder
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig

EPS = 1e-9


def _pair(policy_path, cfg: RunConfig, env_cfg, contract):
    """The main and twin policies (each with its own state), the environment, the twin's observation builder."""
    cfg.check()
    main, twin = OnnxPolicy(policy_path, contract), OnnxPolicy(policy_path, contract)
    if not main.contract.latent_output:
        raise CmrError(f"policy {policy_path}: no latent output to probe")
    return main, twin, make_env(main.contract, cfg, env_cfg), ObservationBuilder(main.contract)


def probe(policy_path: str | Path, cfg: RunConfig, env_cfg: EnvConfig | None = None, contract=None) -> dict:
    """Run `cfg.episodes` paired episodes; needs a policy with a latent output."""
    main, twin, env, twin_obs = _pair(policy_path, cfg, env_cfg, contract)
    n_steps = max(1, int(round(cfg.duration / env.dt)))
    dev = np.full((cfg.episodes, n_steps), np.nan)
    ratios, lips, zs = [], [], []
    for ep in range(cfg.episodes):
        ss = np.random.SeedSequence([cfg.seed, ep])
        r_cmd, r_a, r_b = (np.random.default_rng(s) for s in ss.spawn(3))
        cmds = sample_schedule(r_cmd, n_steps, max(1, int(round(cfg.resample / env.dt))), cfg.commands)
        env.reset()
        twin_obs.reset()
        main.reset()
        twin.reset()
        for t in range(n_steps):
            vals = env.sense(cmds[t : t + 1])  # one instance: (1, d) arrays
            s = env.obs_builder.build(env.perceive(vals, [r_a]))
            s2 = twin_obs.build(env.perceive(vals, [r_b]))
            action, z = main(s)
            _, z2 = twin(s2)
            z, z2 = z[0], z2[0]
            zs.append(z)
            d = float(np.linalg.norm(z - z2))  # d_t = ||phi(s_t) - phi(s'_t)||
            dev[ep, t] = d
            ds = float(np.linalg.norm(s - s2))
            if ds > EPS:
                lips.append(d / ds)  # d_t / ||s_t - s'_t||
            if t > 0 and dev[ep, t - 1] > EPS:
                ratios.append(d / dev[ep, t - 1])  # d_{t+1} / d_t
            env.step(action)
            if env.fallen()[0]:
                break
    with warnings.catch_warnings():  # steps after every episode fell are all-NaN columns
        warnings.simplefilter("ignore", RuntimeWarning)
        deviation = np.nanmean(dev, axis=0)
    z_all = np.asarray(zs)
    spread = float(np.sqrt(np.mean(np.sum((z_all - z_all.mean(axis=0)) ** 2, axis=1)))) if len(zs) > 1 else 0.0
    d_all = dev[np.isfinite(dev)]
    relative = float(np.median(d_all) / spread) if spread > EPS and d_all.size else float("nan")
    return {
        "policy": Path(policy_path).stem,
        "terrain": cfg.terrain,
        "noise": cfg.noise.label,
        "contraction_factor": float(np.median(ratios)) if ratios else float("nan"),
        "lipschitz_ratio": float(np.median(lips)) if lips else float("nan"),
        "lipschitz_ratio_max": float(np.max(lips)) if lips else float("nan"),
        "relative_deviation": relative,
        "latent_spread": spread,
        "deviation": [None if not np.isfinite(x) else float(x) for x in deviation],
        "dt": env.dt,
        "episodes": cfg.episodes,
        "mode": "fresh",
    }


IMPULSE_T0 = 50  # policy step of the single perturbed frame (after the gait has settled)
IMPULSE_AFTER = 10  # steps followed beyond the history window


def impulse(policy_path: str | Path, cfg: RunConfig, env_cfg: EnvConfig | None = None, contract=None) -> dict:
    """Impulse response of the latent: s'_t equals the clean s_t except at t0, where its frame takes
    one noise draw of the run's noise level; the twin's history carries that frame for `length`
    steps. d_t = ||phi(s_t) - phi(s'_t)|| is followed from t0 until the frame has left the history
    window and IMPULSE_AFTER steps more. Reported, over episodes that did not fall in the window:
      decay_factor = median over episodes of (d_{t0+H-1} / d_t0)^(1 / (H-1))   (per-step decay while
                     the perturbed frame is still in the history; H the history length)
      area = median of sum_t d_t / d_t0 over the followed window (in steps; 1 = gone after one step)
      response = mean over episodes of d_t / d_t0 against t - t0
    The physics follows the clean observations, so both observations share every state. Each episode
    runs IMPULSE_T0 + H + IMPULSE_AFTER steps whatever cfg.duration."""
    main, twin, env, twin_obs = _pair(policy_path, cfg, env_cfg, contract)
    hist = main.contract.history.length if main.contract.history else 1
    span = hist + IMPULSE_AFTER
    n_steps = IMPULSE_T0 + span
    curves, decays, areas = [], [], []
    for ep in range(cfg.episodes):
        ss = np.random.SeedSequence([cfg.seed, ep, 0x1A7])
        r_cmd, r_noise = (np.random.default_rng(s) for s in ss.spawn(2))
        cmds = sample_schedule(r_cmd, n_steps, max(1, int(round(cfg.resample / env.dt))), cfg.commands)
        env.reset()
        twin_obs.reset()
        main.reset()
        twin.reset()
        d = np.full(span, np.nan)
        for t in range(n_steps):
            vals = env.sense(cmds[t : t + 1])  # one instance: (1, d) arrays
            clean = env.perceive(vals, None)
            s = env.obs_builder.build(clean)
            s2 = twin_obs.build(env.perceive(vals, [r_noise]) if t == IMPULSE_T0 else clean)
            action, z = main(s)
            _, z2 = twin(s2)
            z, z2 = z[0], z2[0]
            if t >= IMPULSE_T0:
                d[t - IMPULSE_T0] = float(np.linalg.norm(z - z2))  # d_t = ||phi(s_t) - phi(s'_t)||
            env.step(action)
            if env.fallen()[0]:
                break
        if not np.all(np.isfinite(d)) or d[0] <= EPS:
            continue
        r = d / d[0]
        curves.append(r)
        areas.append(float(r.sum()))
        if hist > 1:
            decays.append(float(max(r[hist - 1], 0.0) ** (1.0 / (hist - 1))))
    return {
        "policy": Path(policy_path).stem,
        "terrain": cfg.terrain,
        "noise": cfg.noise.label,
        "mode": "impulse",
        "history": hist,
        "decay_factor": float(np.median(decays)) if decays else float("nan"),
        "area": float(np.median(areas)) if areas else float("nan"),
        "response": [float(x) for x in np.mean(curves, axis=0)] if curves else [],
        "episodes_used": len(curves),
        "dt": env.dt,
    }
