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

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError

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


def check_noise_terms(terms: tuple[str, ...], what: str) -> None:
    """A one-line CmrError "<what> 'name' (known: ...)" for the first of `terms` that is not a
    proprioceptive noise term (PROPRIO_SCALES' names)."""
    bad = [t for t in terms if t not in PROPRIO_SCALES]
    if bad:
        raise CmrError(f"{what} '{bad[0]}' (known: {', '.join(PROPRIO_SCALES)})")


@dataclass(frozen=True)
class NoiseConfig:
    """Noise levels: alpha on proprioception and on perception (the height map); 0 means exact.
    proprio_terms names the proprioceptive terms noised (PROPRIO_SCALES' names); () = all of them."""

    alpha_proprio: float = 0.0
    alpha_percept: float = 0.0
    case: str | None = None
    proprio_terms: tuple[str, ...] = ()

    def __post_init__(self):
        check_noise_terms(self.proprio_terms, "unknown proprioceptive noise term")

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

    @classmethod
    def from_options(cls, cases: tuple[str, ...], alpha: float | None, on: str) -> list[NoiseConfig]:
        """The noise cases of --noise-case, or --noise-alpha's one (on --noise-on's channels), or none."""
        if cases and alpha is not None:
            raise CmrError("give either --noise-case or --noise-alpha, not both")
        if cases:
            return [cls.from_case(c) for c in cases]
        return [cls.custom(alpha, on)] if alpha is not None else [cls()]

    @property
    def exact(self) -> bool:
        """Whether it noises nothing (both alphas 0): a run with it observes the exact values."""
        return self.alpha_proprio == 0 and self.alpha_percept == 0

    @property
    def label(self) -> str:
        if self.case:
            return self.case
        if self.exact:
            return "none"
        return f"proprio {self.alpha_proprio:g}, percept {self.alpha_percept:g}"


def _extend(h: np.ndarray) -> np.ndarray:
    """3 x 3 maximum filter over the last two axes, separable (rows then columns); edge cells use
    their existing neighbours."""
    r = h.copy()
    np.maximum(r[..., 1:, :], h[..., :-1, :], out=r[..., 1:, :])
    np.maximum(r[..., :-1, :], h[..., 1:, :], out=r[..., :-1, :])
    c = r.copy()
    np.maximum(c[..., 1:], r[..., :-1], out=c[..., 1:])
    np.maximum(c[..., :-1], r[..., 1:], out=c[..., :-1])
    return c


class ObservationNoise:
    """Applies a NoiseConfig to the clean term values of n instances, from uniform draws in [0, 1)
    that the caller takes from each instance's own random stream (`draw`), so an instance's noise
    does not depend on how many instances are batched with it."""

    def __init__(self, cfg: NoiseConfig):
        self.cfg = cfg
        self.proprio_gain: np.ndarray | None = None  # (n,) per-instance factor on alpha_proprio (training)

    def proprio_terms(self, dims: dict[str, int]) -> list[tuple[str, int]]:
        """(name, dim) of the noised proprioceptive terms among `dims`, in the order draws are used."""
        if self.cfg.alpha_proprio == 0.0:
            return []
        only = self.cfg.proprio_terms or PROPRIO_SCALES
        return [(k, dims[k]) for k in PROPRIO_SCALES if k in dims and k in only]

    def draw_size(self, dims: dict[str, int], cells: int) -> int:
        """Uniform numbers per instance and step: one per noised proprioceptive value, then the
        height map's extension and offset draws and one per cell."""
        n = sum(d for _, d in self.proprio_terms(dims))
        return n + (cells + 2 if cells and self.cfg.alpha_percept > 0.0 else 0)

    @staticmethod
    def draw(rngs: list[np.random.Generator], size: int) -> np.ndarray:
        """(n, size) uniform [0, 1) numbers, row i from rngs[i]."""
        u = np.empty((len(rngs), size))
        for i, rng in enumerate(rngs):
            rng.random(out=u[i])
        return u

    def proprio(self, values: dict[str, np.ndarray], u: np.ndarray) -> int:
        """value += U(-1, 1) * base_scale * alpha for every proprioceptive term present ((n, d) each),
        U = 2 u - 1 from the leading columns of u; returns the number of columns used."""
        a, k = self.cfg.alpha_proprio, 0
        if self.proprio_gain is not None:
            a = a * self.proprio_gain[:, None]
        for name, d in self.proprio_terms({n: v.shape[-1] for n, v in values.items()}):
            values[name] = values[name] + (2.0 * u[:, k : k + d] - 1.0) * (PROPRIO_SCALES[name] * a)
            k += d
        return k

    def heights(self, h: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Perturbed terrain heights (n, rows, cols) (extension, offset, per-cell noise), from u
        (n, cells + 2): u[:, 0] decides the extension, u[:, 1] the offset, the rest the cells."""
        a = self.cfg.alpha_percept
        if a == 0.0:
            return h
        extend = u[:, 0] < min(1.0, HEIGHT_EXTEND_PROB * a)
        if extend.any():
            h = np.where(extend[:, None, None], _extend(h), h)
        lo, hi = HEIGHT_OFFSET
        offset = lo + (hi - lo) * u[:, 1]  # U(lo, hi)
        cells = (2.0 * u[:, 2:] - 1.0).reshape(h.shape)  # U(-1, 1)
        return h + (offset * a)[:, None, None] + cells * (HEIGHT_VERTICAL * a)
