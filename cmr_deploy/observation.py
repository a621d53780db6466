"""Build the policy input from named term values, in the contract's order, with scales, clips and history."""

from __future__ import annotations

import math
import operator

import numpy as np

from cmr_deploy.contract import GaitPhase, PolicyContract, Term


class GaitClock:
    """Per-foot gait phases (rad): phase_k = offsets + 2 pi k dt / period after k walking steps,
    reported wrapped into [-pi, pi).

    While the command is near zero every phase is held at `stand_value`; when motion resumes the
    phases restart from their offsets (k = 0). Advancing is a counter, so the per-step cost is the
    one evaluation in `observe` / `sin_cos`.
    """

    def __init__(self, cfg: GaitPhase, dt: float):
        self.cfg = cfg
        self.dphi = 2.0 * math.pi * dt / cfg.period
        self.offsets = np.asarray(cfg.offsets, dtype=float)
        self._stand = np.full_like(self.offsets, cfg.stand_value)
        self._stand_sc = (np.sin(self._stand), np.cos(self._stand))
        self._sc_cache: list[tuple[np.ndarray, np.ndarray]] = []  # (sin, cos) after k walking steps
        self.reset()

    def reset(self) -> None:
        self.k = 0
        self.standing = False

    def standing_command(self, command: np.ndarray) -> bool:
        th = self.cfg.stand_threshold
        vx, vy, wz = command.tolist()
        return math.hypot(vx, vy) < th and abs(wz) < th

    def _update(self, command: np.ndarray) -> bool:
        """Track stand / walk for this command; True while standing."""
        if self.standing_command(command):
            self.standing = True
        elif self.standing:
            self.standing = False
            self.k = 0
        return self.standing

    def observe(self, command: np.ndarray) -> np.ndarray:
        """Phases (rad, in [-pi, pi)) to show the policy for this command (restarting after a stand)."""
        if self._update(command):
            return self._stand.copy()
        return np.remainder(self.offsets + (self.k * self.dphi + math.pi), 2.0 * math.pi) - math.pi

    def sin_cos(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sin, cos) of the phases `observe` would give (the wrap does not change them); shared
        arrays, computed once per step count k and reused by later episodes."""
        if self._update(command):
            return self._stand_sc
        cache, k = self._sc_cache, self.k
        if k < len(cache):
            return cache[k]
        ph = self.offsets + k * self.dphi
        cache.append((np.sin(ph), np.cos(ph)))  # k only ever grows by one from a cached value
        return cache[-1]

    def advance(self) -> None:
        if not self.standing:
            self.k += 1


def _scale_vector(terms: list[Term], dims: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated per-value scales and symmetric clip bounds (inf where none)."""
    scale = np.concatenate([np.broadcast_to(np.asarray(t.scale, float), (d,)) for t, d in zip(terms, dims)] + [[]])
    clip = np.concatenate([np.full(d, np.inf if t.clip is None else float(t.clip)) for t, d in zip(terms, dims)] + [[]])
    return scale, clip


class ObservationBuilder:
    """Assemble obs = clip(scale * concat(terms)) with an optional stacked history block.

    `values` given to `build` maps each raw term name to its physical value (after noise); the
    'history' term is produced here from past frames of the history's own terms.
    """

    def __init__(self, contract: PolicyContract):
        self.contract = contract
        self.terms = contract.terms
        raw_terms = [t for t in self.terms if t.name != "history"]
        self.scale, self.clip = _scale_vector(raw_terms, [contract.term_dim(t.name) for t in raw_terms])
        self._raw = np.zeros(self.scale.size)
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
        if self.hist and self._hist_at is not None:
            hdims = [contract.term_dim(t.name) for t in self.hist.terms]
            self.h_scale, self.h_clip = _scale_vector(self.hist.terms, hdims)
            self._h_any_clip = bool(np.isfinite(self.h_clip).any())
            cols = np.cumsum([0, *hdims]).tolist()
            self._h_cols = list(zip(cols[:-1], cols[1:]))
            self._frame = np.zeros(sum(hdims))
            self.frames = np.zeros((self.hist.length, sum(hdims)), dtype=np.float32)  # newest at row 0
        self.reset()

    def reset(self) -> None:
        self._fresh = True

    def _history(self, values: dict[str, np.ndarray], out: np.ndarray) -> None:
        """Push this step's frame and write the stacked history block into `out`."""
        frame = self._frame
        np.concatenate([values[t.name] for t in self.hist.terms], out=frame)
        np.multiply(frame, self.h_scale, out=frame)
        if self._h_any_clip:
            np.clip(frame, -self.h_clip, self.h_clip, out=frame)
        if self._fresh:  # at reset the history is the current frame repeated
            self.frames[:] = frame
        else:
            self.frames[1:] = self.frames[:-1]
            self.frames[0] = frame
        stack = self.frames if self.hist.newest_first else self.frames[::-1]
        if self.hist.layout == "frame_major":
            out[:] = stack.reshape(-1)
            return
        # term-major: for each term, its values over frames
        k = 0
        for a, b in self._h_cols:
            n = (b - a) * stack.shape[0]
            out[k : k + n] = stack[:, a:b].reshape(-1)
            k += n

    def build(self, values: dict[str, np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
        """The float32 observation vector for one step: written into `out` (e.g. the policy's bound
        input buffer) when given, else a fresh array the caller may keep. Term values are 1-D arrays."""
        raw = self._raw
        if self._get is not None:
            np.concatenate(self._get(values), out=raw)
        if out is None:
            out = np.empty(self.size, np.float32)
        at = self._hist_at
        if at is None:  # scale straight into the float32 output
            np.multiply(raw, self.scale, out=out)
            if self._any_clip:
                np.clip(out, -self.clip, self.clip, out=out)
        else:
            np.multiply(raw, self.scale, out=raw)
            if self._any_clip:
                np.clip(raw, -self.clip, self.clip, out=raw)
            n_hist = self.size - raw.size
            out[:at] = raw[:at]
            self._history(values, out[at : at + n_hist])
            out[at + n_hist :] = raw[at:]
        self._fresh = False
        return out
