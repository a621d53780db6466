"""Build the policy input from named term values, in the contract's order, with scales, clips and history."""

from __future__ import annotations

import math
import operator

import numpy as np

from cmr_deploy.core.contract import GaitPhase, HeightMap, PolicyContract, Term


class GaitClock:
    """Per-foot gait phases (rad) of n instances: phase_k = offsets + 2 pi k dt / period after k
    walking steps, reported wrapped into [-pi, pi).

    While an instance's command is near zero its phases are held at `stand_value`; when motion
    resumes they restart from their offsets (k = 0). sin and cos of phase_k come from a table over k,
    computed from the same phase_k and grown as k reaches its end (two lookups a step, no trigonometry).
    """

    def __init__(self, cfg: GaitPhase, dt: float, n: int = 1):
        self.cfg = cfg
        self.dphi = 2.0 * math.pi * dt / cfg.period
        self.offsets = np.asarray(cfg.offsets, dtype=float)
        self._stand = np.full_like(self.offsets, cfg.stand_value)
        self._stand_sc = (np.sin(self._stand), np.cos(self._stand))
        self.k = np.zeros(n, dtype=np.int64)
        self.standing = np.zeros(n, dtype=bool)
        self._sin = self._cos = np.zeros((0, self.offsets.size))
        self._k_bound = 0  # >= every k (one more per advance; re-measured when it passes the table)

    def reset(self, i=slice(None)) -> None:
        """Restart instances `i` (all by default)."""
        self.k[i] = 0
        self.standing[i] = False

    def _update(self, command: np.ndarray) -> np.ndarray:
        """Track stand / walk for these (n, 3) commands; (n,) True where standing."""
        th = self.cfg.stand_threshold
        stand = np.hypot(command[:, 0], command[:, 1]) < th
        stand &= np.abs(command[:, 2]) < th
        np.multiply(self.k, self.standing <= stand, out=self.k)  # motion resumes (standing, not stand): k = 0
        self.standing[:] = stand
        return stand

    def _phases(self, k: np.ndarray) -> np.ndarray:
        return self.offsets + k[:, None] * self.dphi

    def observe(self, command: np.ndarray) -> np.ndarray:
        """(n, P) phases (rad, in [-pi, pi)) to show the policies for these commands."""
        stand = self._update(command)
        ph = np.remainder(self._phases(self.k) + math.pi, 2.0 * math.pi) - math.pi
        return np.where(stand[:, None], self._stand, ph)

    def sin_cos(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sin, cos), each (n, P), of the phases `observe` would give (the wrap does not change them)."""
        stand = self._update(command)
        if self._k_bound >= len(self._sin):
            self._k_bound = int(self.k.max())
            if self._k_bound >= len(self._sin):  # grow the table to twice the k reached
                ph = self._phases(np.arange(2 * self._k_bound + 64))
                self._sin, self._cos = np.sin(ph), np.cos(ph)
        s, c = self._sin[self.k], self._cos[self.k]
        if stand.any():
            s[stand], c[stand] = self._stand_sc
        return s, c

    def advance(self, active: np.ndarray | None = None) -> None:
        """One policy step for the walking instances (among `active`, a mask, when given)."""
        self.k += ~self.standing if active is None else active & ~self.standing
        self._k_bound += 1


def height_map_values(relative: np.ndarray, hm: HeightMap, out: np.ndarray | None = None) -> np.ndarray:
    """The height_map term from (n, cells) relative heights, relative = pelvis z - ground z (m), as the
    simulator's scanner and the robot's map topic give them: value = relative - offset, clipped."""
    v = np.subtract(relative, hm.offset, out=out)
    return np.maximum(np.minimum(v, hm.clip[1], out=v), hm.clip[0], out=v)


def tilt(gravity: np.ndarray) -> float | np.ndarray:
    """rad between the pelvis z axis and up, from the projected gravity (pelvis frame, unit): a float for
    one (3,) vector, an array for (..., 3)."""
    t = np.arccos(np.clip(-np.asarray(gravity, dtype=float)[..., 2], -1.0, 1.0))  # cos(tilt) = up . z = -g_z
    return float(t) if t.ndim == 0 else t


def _clip_into(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray) -> None:
    """out = clip(x, lo, hi), lo <= hi, as two ufuncs (np.clip's Python wrapper costs more than both)."""
    np.minimum(x, hi, out=out)
    np.maximum(out, lo, out=out)


def _scale_vector(terms: list[Term], dims: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated per-value scales and symmetric clip bounds (inf where none)."""
    scale = np.concatenate([np.broadcast_to(np.asarray(t.scale, float), (d,)) for t, d in zip(terms, dims)] + [[]])
    clip = np.concatenate([np.full(d, np.inf if t.clip is None else float(t.clip)) for t, d in zip(terms, dims)] + [[]])
    return scale, clip


class ObservationBuilder:
    """Assemble obs = clip(scale * concat(terms)) with an optional stacked history block, for n
    instances at once.

    `values` given to `build` maps each raw term name to its physical value (after noise), an (n, d)
    array; the 'history' term is produced here from past frames of the history's own terms.
    """

    def __init__(self, contract: PolicyContract, n: int = 1):
        self.contract = contract
        self.n = n
        self.terms = contract.terms
        raw_terms = [t for t in self.terms if t.name != "history"]
        self.scale, self.clip = _scale_vector(raw_terms, [contract.term_dim(t.name) for t in raw_terms])
        self._raw = np.zeros((n, self.scale.size))
        self._lo = -self.clip
        self._any_clip = bool(np.isfinite(self.clip).any())
        self._names = [t.name for t in raw_terms]
        # the raw terms' values in order, as a tuple, in one C call
        get = operator.itemgetter(*self._names) if self._names else None
        self._get = get if len(self._names) != 1 else (lambda v, g=get: (g(v),))
        self._hist_at = None  # where the history block sits among the raw terms
        start = 0
        for t in self.terms:
            if t.name == "history":
                self._hist_at = start
            else:
                start += contract.term_dim(t.name)
        self.size = contract.obs_dim
        self.hist = contract.history
        self._fresh = np.ones(n, dtype=bool)
        if self.hist and self._hist_at is not None:
            hdims = [contract.term_dim(t.name) for t in self.hist.terms]
            self.h_scale, self.h_clip = _scale_vector(self.hist.terms, hdims)
            self._h_lo = -self.h_clip
            self._h_any_clip = bool(np.isfinite(self.h_clip).any())
            cols = np.cumsum([0, *hdims]).tolist()
            self._h_cols = list(zip(cols[:-1], cols[1:]))
            self._frame = np.zeros((n, sum(hdims)))
            self.frames = np.zeros((n, self.hist.length, sum(hdims)), dtype=np.float32)  # newest at [:, 0]

    def reset(self, i=slice(None)) -> None:
        """Start instances `i` (all by default) afresh: their next frame fills the whole history."""
        self._fresh[i] = True

    def _history(self, values: dict[str, np.ndarray], out: np.ndarray) -> None:
        """Push this step's frames and write the stacked history blocks into `out` (n, n_hist)."""
        frame = self._frame
        np.concatenate([values[t.name] for t in self.hist.terms], axis=1, out=frame)
        np.multiply(frame, self.h_scale, out=frame)
        if self._h_any_clip:
            _clip_into(frame, self._h_lo, self.h_clip, frame)
        f = self.frames
        f[:, 1:] = f[:, :-1]
        f[:, 0] = frame
        fresh = self._fresh
        if fresh.any():  # at reset the history is the current frame repeated
            f[fresh] = f[fresh, :1]
        stack = f if self.hist.newest_first else f[:, ::-1]
        n = stack.shape[0]
        if self.hist.layout == "frame_major":
            out[:] = stack.reshape(n, -1)
            return
        # term-major: for each term, its values over frames
        k = 0
        for a, b in self._h_cols:
            w = (b - a) * stack.shape[1]
            out[:, k : k + w] = stack[:, :, a:b].reshape(n, -1)
            k += w

    def build(self, values: dict[str, np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
        """The (n, D) float32 observations of one step: written into `out` (e.g. the policy's bound
        input buffer) when given, else a fresh array the caller may keep. Term values are (n, d)."""
        raw = self._raw
        if self._get is not None:
            np.concatenate(self._get(values), axis=1, out=raw)
        if out is None:
            out = np.empty((self.n, self.size), np.float32)
        at = self._hist_at
        if at is None:  # scale straight into the float32 output
            np.multiply(raw, self.scale, out=out)
            if self._any_clip:
                _clip_into(out, self._lo, self.clip, out)
        else:
            np.multiply(raw, self.scale, out=raw)
            if self._any_clip:
                _clip_into(raw, self._lo, self.clip, raw)
            n_hist = self.size - raw.shape[1]
            out[:, :at] = raw[:, :at]
            self._history(values, out[:, at : at + n_hist])
            out[:, at + n_hist :] = raw[:, at:]
        self._fresh[:] = False
        return out
