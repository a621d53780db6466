"""DAgger's aggregated dataset: a ring of rollout chunks per collector, and minibatches gathered from
them in place (rsl_rl keeps its storage beside its algorithms the same way)."""

from __future__ import annotations

import numpy as np
import torch

from cmr_deploy.core.errors import CmrError


class ChunkBuffer:
    """Ring of rollout chunks [T, E, ...]; samples (t, t+1) pairs that stay inside one episode."""

    def __init__(self, capacity_chunks: int, T: int, E: int, D: int, A: int, H: int = 0):
        self.s_a = np.zeros((capacity_chunks, T, E, D), np.float32)
        self.h0 = np.zeros((capacity_chunks, E, 1, H), np.float32)  # the student's GRU state at each chunk's start
        self.s_b = np.zeros_like(self.s_a)
        self.a_t = np.zeros((capacity_chunks, T, E, A), np.float32)
        self.v = np.zeros((capacity_chunks, T, E, 3), np.float32)
        self.done = np.ones((capacity_chunks, T, E), bool)
        self.n, self.i, self.cap = 0, 0, capacity_chunks

    def add(self, chunk: dict) -> None:
        for k in ("s_a", "s_b", "a_t", "v", "done") + (("h0",) if self.h0.shape[-1] else ()):
            getattr(self, k)[self.i] = chunk[k]
        self.i = (self.i + 1) % self.cap
        self.n = min(self.n + 1, self.cap)

    def pairs(self, rng: np.random.Generator, batch: int) -> tuple[np.ndarray, np.ndarray]:
        """Flat row indices (into [chunk, t, env] order) of `batch` (s_t, s_t+1) pairs that stay inside
        one episode, drawn uniformly: candidates two at a time per row, more while any are short."""
        T, E = self.done.shape[1:]
        if batch and self.done[: self.n, : T - 1].all():
            raise CmrError("training: no step of the buffer continues its episode (episodes shorter than two steps)")
        rows: list[np.ndarray] = []
        need = batch
        while need > 0:
            c = rng.integers(0, self.n, need * 2)
            t = rng.integers(0, T - 1, need * 2)
            e = rng.integers(0, E, need * 2)
            ok = ~self.done[c, t, e]  # s_t and s_t+1 belong to the same episode
            rows.append(((c * T + t) * E + e)[ok][:need])
            need -= len(rows[-1])
        i = np.concatenate(rows)
        return i, i + E  # s_t+1 is the same environment's next step

    def sample_into(self, rng: np.random.Generator, out: dict[str, np.ndarray]) -> None:
        """Fill `out`'s arrays (rows = its share of a minibatch) with pairs from this buffer: s, s2
        (s_t, s'_t), s_next, s2_next (s_t+1, s'_t+1), a (the teacher's label at s_t), v (velocity)."""
        i, j = self.pairs(rng, len(out["s"]))
        s_a, s_b = self.s_a.reshape(-1, self.s_a.shape[-1]), self.s_b.reshape(-1, self.s_b.shape[-1])
        np.take(s_a, i, axis=0, out=out["s"])
        np.take(s_b, i, axis=0, out=out["s2"])
        np.take(s_a, j, axis=0, out=out["s_next"])
        np.take(s_b, j, axis=0, out=out["s2_next"])
        np.take(self.a_t.reshape(-1, self.a_t.shape[-1]), i, axis=0, out=out["a"])
        np.take(self.v.reshape(-1, 3), i, axis=0, out=out["v"])

    def sample_sequences_into(self, rng: np.random.Generator, out: dict[str, np.ndarray]) -> None:
        """Fill `out`'s arrays (axis 1 = its share of a sequence minibatch) with sequences of two consecutive
        chunks of one environment: s, a, done (2T, b, .) and h0 (b, 1, H), the GRU state at the first
        chunk's start."""
        if self.n < 2:
            raise CmrError("training: a student with memory needs two rollout chunks before its first update")
        b = out["s"].shape[1]
        T = self.s_a.shape[1]
        first = (self.i - self.n + rng.integers(0, self.n - 1, b)) % self.cap  # a chunk with a successor
        second = (first + 1) % self.cap
        e = rng.integers(0, self.s_a.shape[2], b)
        for key, src in (("s", self.s_a), ("a", self.a_t), ("done", self.done)):
            out[key][:T] = src[first, :, e].swapaxes(0, 1)
            out[key][T:] = src[second, :, e].swapaxes(0, 1)
        out["h0"][:] = self.h0[first, e]


class Sequences:
    """One sequence minibatch's arrays (time, batch, .), filled in place from the buffers (each its share
    of the batch axis) and seen by torch without a copy."""

    def __init__(self, shares: list[int], T: int, D: int, A: int, H: int):
        n = sum(shares)
        shapes = {"s": (2 * T, n, D), "a": (2 * T, n, A), "h0": (n, 1, H)}
        self.arrays = {k: np.zeros(v, np.float32) for k, v in shapes.items()}
        self.arrays["done"] = np.zeros((2 * T, n), bool)
        self.tensors = {k: torch.from_numpy(v) for k, v in self.arrays.items()}
        cuts = np.cumsum([0, *shares]).tolist()
        spans = list(zip(cuts[:-1], cuts[1:]))
        self.parts = [{k: (v[a:b] if k == "h0" else v[:, a:b]) for k, v in self.arrays.items()} for a, b in spans]

    def fill(self, buffers: list[ChunkBuffer], rng: np.random.Generator) -> dict[str, torch.Tensor]:
        for buf, part in zip(buffers, self.parts):
            buf.sample_sequences_into(rng, part)
        return self.tensors


class Minibatch:
    """One minibatch's arrays, filled in place from the buffers (each its share of rows, in buffer
    order) and seen by torch without a copy."""

    def __init__(self, shares: list[int], D: int, A: int):
        n = sum(shares)
        widths = {"s": D, "s2": D, "s_next": D, "s2_next": D, "a": A, "v": 3}
        self.arrays = {k: np.zeros((n, w), np.float32) for k, w in widths.items()}
        self.tensors = {k: torch.from_numpy(v) for k, v in self.arrays.items()}
        cuts = np.cumsum([0, *shares]).tolist()
        self.parts = [{k: v[a:b] for k, v in self.arrays.items()} for a, b in zip(cuts[:-1], cuts[1:])]

    def fill(self, buffers: list[ChunkBuffer], rng: np.random.Generator) -> dict[str, torch.Tensor]:
        for buf, part in zip(buffers, self.parts):
            buf.sample_into(rng, part)
        return self.tensors
