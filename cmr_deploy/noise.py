"""Observation noise of the CMR paper: uniform, per channel, scaled by a global level alpha.

Proprioceptive channels get value + U(-1, 1) * base_scale * alpha, in physical units, before the
contract's observation scales (as legged_gym's noise vector, which is pre-multiplied by the
observation scales, amounts to). Commands, last actions and the gait clock are never noised.

The height map follows BeamDojo's perception noise, read as three perturbations of the scanned
terrain heights (before they become pelvis-relative values):
  - foothold extension: with probability min(1, 0.6 * alpha) per scan, each cell takes the maximum
    height of its 3 x 3 neighbourhood (edges of footholds appear one cell wider);
  - offset: one vertical shift per scan drawn from U(-0.05, 0.02) * alpha m (map misregistration);
  - vertical noise: per cell U(-1, 1) * 0.02 * alpha m.

Noise cases (the paper's evaluation): I alpha 2 on the height map only; II alpha 0.01 on both;
III, IV, V alpha 1, 2, 3 on both. Training noise: alpha 1 on perception only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_deploy import checks
from cmr_deploy.errors import CmrError

# Base scales from the paper's hyperparameter table (physical units of each channel).
PROPRIO_SCALES = {
    "dof_pos": 0.05,  # rad
    "dof_vel": 1.0,  # rad/s
    "base_lin_vel": 0.1,  # m/s
    "base_ang_vel": 0.5,  # rad/s
    "projected_gravity": 0.05,  # unit vector components
}
HEIGHT_VERTICAL = 0.02  # m, per-cell
HEIGHT_OFFSET = (-0.05, 0.02)  # m, per scan
HEIGHT_EXTEND_PROB = 0.6
CASES = {"I": (0.0, 2.0), "II": (0.01, 0.01), "III": (1.0, 1.0), "IV": (2.0, 2.0), "V": (3.0, 3.0)}
CHANNELS = ("proprio", "percept")
MAX_ALPHA = 10.0  # the paper's cases go to 3


@dataclass(frozen=True)
class NoiseConfig:
    """Noise levels: alpha on proprioception and on perception (the height map); 0 means exact."""

    alpha_proprio: float = 0.0
    alpha_percept: float = 0.0
    case: str | None = None

    @classmethod
    def from_case(cls, case: str) -> NoiseConfig:
        if case not in CASES:
            raise CmrError(f"unknown noise case '{case}' (known: {', '.join(CASES)})")
        p, h = CASES[case]
        return cls(alpha_proprio=p, alpha_percept=h, case=case)

    @classmethod
    def custom(cls, alpha: float, on: str) -> NoiseConfig:
        chans = {c.strip() for c in on.split(",") if c.strip()}
        bad = chans - set(CHANNELS)
        if bad:
            raise CmrError(f"--noise-on: unknown channel '{sorted(bad)[0]}' (known: {', '.join(CHANNELS)})")
        if not chans:
            raise CmrError(f"--noise-on: expected a comma-separated list of {', '.join(CHANNELS)}, found '{on}'")
        alpha = checks.number("--noise-alpha", alpha, 0.0, MAX_ALPHA)
        return cls(
            alpha_proprio=alpha if "proprio" in chans else 0.0, alpha_percept=alpha if "percept" in chans else 0.0
        )

    @property
    def label(self) -> str:
        if self.case:
            return self.case
        if self.alpha_proprio == 0 and self.alpha_percept == 0:
            return "none"
        return f"proprio {self.alpha_proprio:g}, percept {self.alpha_percept:g}"


def _extend(h: np.ndarray) -> np.ndarray:
    """3 x 3 maximum filter, separable (rows then columns); edge cells use their existing neighbours."""
    r = h.copy()
    np.maximum(r[1:], h[:-1], out=r[1:])
    np.maximum(r[:-1], h[1:], out=r[:-1])
    c = r.copy()
    np.maximum(c[:, 1:], r[:, :-1], out=c[:, 1:])
    np.maximum(c[:, :-1], r[:, 1:], out=c[:, :-1])
    return c


class ObservationNoise:
    """Applies a NoiseConfig to the clean term values of one step, in place, from one random stream."""

    def __init__(self, cfg: NoiseConfig):
        self.cfg = cfg

    def proprio(self, values: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        """value += U(-1, 1) * base_scale * alpha for every proprioceptive term present."""
        a = self.cfg.alpha_proprio
        if a == 0.0:
            return
        for name, scale in PROPRIO_SCALES.items():
            v = values.get(name)
            if v is not None:
                values[name] = v + rng.uniform(-1.0, 1.0, v.shape) * (scale * a)

    def heights(self, h: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Perturbed terrain heights (extension, offset, per-cell noise) of one scan."""
        a = self.cfg.alpha_percept
        if a == 0.0:
            return h
        u = rng.random(h.size + 2)  # one draw: extension, offset, cells
        if u[0] < min(1.0, HEIGHT_EXTEND_PROB * a):
            h = _extend(h)
        lo, hi = HEIGHT_OFFSET
        offset = lo + (hi - lo) * u[1]  # U(lo, hi)
        cells = (2.0 * u[2:] - 1.0).reshape(h.shape)  # U(-1, 1)
        return h + (offset * a) + cells * (HEIGHT_VERTICAL * a)
