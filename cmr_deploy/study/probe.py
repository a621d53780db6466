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

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import NULL_REASON
from cmr_deploy.evaluate.episodes import make_env
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.commands import sample_schedule
from cmr_deploy.policy.observation import ObservationBuilder
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig
from cmr_deploy.sim.noise import PROPRIO_SCALES, NoiseConfig

EPS = 1e-9


def noised(noise: NoiseConfig, contract: PolicyContract) -> bool:
    """Whether `noise` perturbs anything the contract's policy observes (its terms and history terms)."""
    names = {t.name for t in contract.terms} | {t.name for t in (contract.history.terms if contract.history else [])}
    proprio = set(noise.proprio_terms or PROPRIO_SCALES) & names
    return (noise.alpha_proprio > 0 and bool(proprio)) or (noise.alpha_percept > 0 and "height_map" in names)


def check_noise(noise: NoiseConfig, contract: PolicyContract, name: str) -> None:
    """The probe's twin differs from the main run by its noise draw alone: a noise that perturbs nothing the
    policy observes gives every deviation 0 and every factor from 0 steps; refused in one line."""
    if not noised(noise, contract):
        raise CmrError(
            f"--probe: the twin differs from the main run by its observation noise alone; expected noise on what "
            f"{name} observes, found noise {noise.label}: give --noise-case (I-V) or --noise-alpha"
        )


def _pair(policy_path, cfg: RunConfig, env_cfg, contract):
    """The main and twin policies (each with its own state), the environment, the twin's observation builder."""
    cfg.check()
    main, twin = OnnxPolicy(policy_path, contract), OnnxPolicy(policy_path, contract)
    if not main.contract.latent_output:
        raise CmrError(f"policy {policy_path}: no latent output to probe")
    check_noise(cfg.noise, main.contract, Path(policy_path).stem)
    return main, twin, make_env(main.contract, cfg, env_cfg), ObservationBuilder(main.contract)


def _stat(out: dict, key: str, values: list, reduce, why: str) -> None:
    """out[key] = reduce(values), or None with out["<key>_null_reason"] = why when there are none."""
    out[key] = float(reduce(values)) if len(values) else None
    if out[key] is None:
        out[key + NULL_REASON] = why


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
    out = {"policy": Path(policy_path).stem, "terrain": cfg.terrain, "noise": cfg.noise.label}
    _stat(out, "contraction_factor", ratios, np.median, "no step followed one with a nonzero latent deviation")
    _stat(out, "lipschitz_ratio", lips, np.median, "no step's two observations differed")
    _stat(out, "lipschitz_ratio_max", lips, np.max, "no step's two observations differed")
    relative = d_all / spread if spread > EPS else []
    _stat(out, "relative_deviation", relative, np.median, "the latents did not spread (under 2 steps, or one latent)")
    return {
        **out,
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
    out = {"policy": Path(policy_path).stem, "terrain": cfg.terrain, "noise": cfg.noise.label, "mode": "impulse",
           "history": hist}
    unused = "no episode stood through the followed window with a nonzero deviation at the perturbed step"
    _stat(out, "decay_factor", decays, np.median, unused if hist > 1 or not curves else "a history of one frame")
    _stat(out, "area", areas, np.median, unused)
    return {
        **out,
        "response": [float(x) for x in np.mean(curves, axis=0)] if curves else [],
        "episodes_used": len(curves),
        "dt": env.dt,
    }
