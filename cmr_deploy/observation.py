"""Build the policy input from named term values, in the contract's order, with scales, clips and history."""

from __future__ import annotations

import math

import numpy as np

from cmr_deploy.contract import GaitPhase, PolicyContract, Term


class GaitClock:
    """Per-foot gait phases (rad): phase += 2 pi dt / period each step, wrapped into [-pi, pi).

    While the command is near zero every phase is held at `stand_value`; when motion resumes the
    phases restart from their offsets.
    """

    def __init__(self, cfg: GaitPhase, dt: float):
        self.cfg = cfg
        self.dphi = 2.0 * math.pi * dt / cfg.period
        self.offsets = np.asarray(cfg.offsets, dtype=float)
        self.reset()

    def reset(self) -> None:
        self.phase = self.offsets.copy()
        self.standing = False

    def standing_command(self, command: np.ndarray) -> bool:
        th = self.cfg.stand_threshold
        vx, vy, wz = command.tolist()
        return math.hypot(vx, vy) < th and abs(wz) < th

    def observe(self, command: np.ndarray) -> np.ndarray:
        """Phases to show the policy for this command (restarting after a stand)."""
        if self.standing_command(command):
            self.standing = True
            return np.full_like(self.offsets, self.cfg.stand_value)
        if self.standing:
            self.standing = False
            self.phase = self.offsets.copy()
        return self.phase

    def advance(self) -> None:
        if not self.standing:
            ph = self.phase  # in place: phase = (phase + dphi + pi) mod 2 pi - pi
            ph += self.dphi + math.pi
            np.remainder(ph, 2.0 * math.pi, out=ph)
            ph -= math.pi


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
        self.dims = [contract.term_dim(t.name) for t in self.terms]
        raw_terms = [t for t in self.terms if t.name != "history"]
        self.scale, self.clip = _scale_vector(raw_terms, [contract.term_dim(t.name) for t in raw_terms])
        self._raw = np.zeros(self.scale.size)
        self._any_clip = bool(np.isfinite(self.clip).any())
        self._slices, start = [], 0
        self._hist_at = None  # where the history block sits among the raw terms
        for t in self.terms:
            if t.name == "history":
                self._hist_at = start
                continue
            d = contract.term_dim(t.name)
            self._slices.append((t.name, slice(start, start + d)))
            start += d
        self.hist = contract.history
        if self.hist and self._hist_at is not None:
            hdims = [contract.term_dim(t.name) for t in self.hist.terms]
            self.h_scale, self.h_clip = _scale_vector(self.hist.terms, hdims)
            self.h_dims = hdims
            self.frames = np.zeros((self.hist.length, sum(hdims)), dtype=np.float32)  # newest at row 0
        self.reset()

    def reset(self) -> None:
        self._fresh = True

    def _history(self, values: dict[str, np.ndarray]) -> np.ndarray:
        frame = np.clip(
            np.concatenate([values[t.name] for t in self.hist.terms]) * self.h_scale, -self.h_clip, self.h_clip
        )
        if self._fresh:  # at reset the history is the current frame repeated
            self.frames[:] = frame
        else:
            self.frames[1:] = self.frames[:-1]
            self.frames[0] = frame
        stack = self.frames if self.hist.newest_first else self.frames[::-1]
        if self.hist.layout == "frame_major":
            return stack.reshape(-1)
        # term-major: for each term, its values over frames
        cols = np.cumsum([0, *self.h_dims])
        return np.concatenate([stack[:, a:b].reshape(-1) for a, b in zip(cols[:-1], cols[1:])])

    def build(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The float32 observation vector for one step (a fresh array; the caller may keep it)."""
        raw = self._raw
        for name, sl in self._slices:
            raw[sl] = values[name]
        np.multiply(raw, self.scale, out=raw)
        if self._any_clip:
            np.clip(raw, -self.clip, self.clip, out=raw)
        if self._hist_at is None:
            self._fresh = False
            return raw.astype(np.float32)
        hist = self._history(values)
        self._fresh = False
        at = self._hist_at
        return np.concatenate((raw[:at], hist, raw[at:])).astype(np.float32)
