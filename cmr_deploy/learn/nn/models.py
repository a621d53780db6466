"""Actor-critics of the CMR paper and its baselines, built from a policy contract.

All take the flat observation vector of the contract. `actor_in` is every term except `history`
(command, proprioception, height map, last action, gait clock when present); `encoder_in` is the
history block (current and past proprioception, newest first) plus the height map.

- cmr:   phi = MLP[256, 256, 128] ELU (encoder_in) -> latent (32);  actor MLP[512, 256, 128] on
         (actor_in, latent); critic MLP[512, 256, 128] on actor_in; learned action std.
- him:   history estimator MLP[256, 128] (history) -> (v_hat 3, z 16, z L2-normalized); a target
         encoder MLP[128] (actor_in of the next step) -> 16 for its contrastive loss; actor on
         (actor_in, v_hat, z).
- lcp:   plain actor-critic on actor_in, trained with a gradient penalty (see losses).
- naive: plain actor-critic on actor_in.

With `memory` H > 0 (any method) the actor also sees a GRU's state: the GRU (hidden H, one layer)
steps on `memory_in` (the proprioceptive frame: every term but the history and the height map) once
per policy step, its state zeroed at each episode's start, and the actor's input gains that state
(H values). unitree_rl_gym's LSTM teacher carries such a memory; a 6-frame history holds 0.12 s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import nn

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.learn.config import METHODS

ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh, "leaky_relu": nn.LeakyReLU, "selu": nn.SELU}


def mlp(sizes: list[int], activation: str = "elu", last_activation: bool = False) -> nn.Sequential:
    """Linear layers of `sizes` with `activation` between them (and after the last if asked)."""
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2 or last_activation:
            layers.append(ACTIVATIONS[activation]())
    return nn.Sequential(*layers)


@dataclass
class ArchConfig:
    """Everything needed to rebuild a model from a checkpoint."""

    method: str
    obs_dim: int
    act_dim: int
    actor_in: list[list[int]]  # [start, stop) ranges of the observation fed to the actor
    encoder_in: list[list[int]]  # [start, stop) ranges fed to the encoder (cmr) or estimator (him: history)
    latent_dim: int = 32
    encoder_hidden: list[int] = field(default_factory=lambda: [256, 256, 128])
    actor_hidden: list[int] = field(default_factory=lambda: [512, 256, 128])
    critic_hidden: list[int] = field(default_factory=lambda: [512, 256, 128])
    him_hidden: list[int] = field(default_factory=lambda: [256, 128])
    him_latent: int = 16
    activation: str = "elu"
    init_std: float = 0.5
    memory: int = 0  # GRU hidden size (0: no memory, a feed-forward student)
    memory_in: list[list[int]] = field(default_factory=list)  # ranges the GRU steps on

    @classmethod
    def from_contract(cls, method: str, contract: PolicyContract, memory: int = 0, **kw) -> ArchConfig:
        if method not in METHODS:
            raise CmrError(f"unknown method '{method}' (known: {', '.join(METHODS)})")
        sl = contract.term_slices()
        actor_in = [list(v) for k, v in sl.items() if k != "history"]
        if method in ("cmr", "him") and "history" not in sl:
            raise CmrError(f"method '{method}' needs a 'history' term in the contract")
        enc = [list(sl["history"])] if "history" in sl else []
        if method == "cmr":
            if "height_map" not in sl:
                raise CmrError("method 'cmr' needs a 'height_map' term in the contract")
            enc.append(list(sl["height_map"]))
        return cls(
            method=method,
            obs_dim=contract.obs_dim,
            act_dim=len(contract.action_joints),
            actor_in=merge_ranges(actor_in),
            encoder_in=enc,
            memory=memory,
            memory_in=merge_ranges([list(v) for k, v in sl.items() if k not in ("history", "height_map")])
            if memory
            else [],
            **kw,
        )

    def to_dict(self) -> dict:
        return asdict(self)


def merge_ranges(ranges: list[list[int]]) -> list[list[int]]:
    """Join ranges that touch ([0, 3), [3, 9) -> [0, 9)), keeping their order."""
    out: list[list[int]] = []
    for a, b in ranges:
        if out and out[-1][1] == a:
            out[-1][1] = b
        else:
            out.append([a, b])
    return out


def _width(ranges: list[list[int]]) -> int:
    return sum(b - a for a, b in ranges)


class Select(nn.Module):
    """Concatenate [start, stop) ranges of the last axis (export-friendly: slices and one concat)."""

    def __init__(self, ranges: list[list[int]]):
        super().__init__()
        self.ranges = [tuple(r) for r in ranges]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if len(self.ranges) == 1:
            a, b = self.ranges[0]
            return x[..., a:b]
        return torch.cat([x[..., a:b] for a, b in self.ranges], dim=-1)


class ActorCritic(nn.Module):
    """One class for the four methods; `forward(obs) -> (action mean, latent or None)` is what exports."""

    def __init__(self, cfg: ArchConfig):
        super().__init__()
        self.cfg = cfg
        act = cfg.activation
        self.actor_sel = Select(cfg.actor_in)
        n_in = _width(cfg.actor_in)
        extra = 0
        if cfg.method == "cmr":
            self.enc_sel = Select(cfg.encoder_in)
            self.encoder = mlp([_width(cfg.encoder_in), *cfg.encoder_hidden, cfg.latent_dim], act)
            extra = cfg.latent_dim
        elif cfg.method == "him":
            self.enc_sel = Select(cfg.encoder_in)
            self.estimator = mlp([_width(cfg.encoder_in), *cfg.him_hidden, 3 + cfg.him_latent], act)
            self.target = mlp([n_in, cfg.him_hidden[-1], cfg.him_latent], act)
            extra = 3 + cfg.him_latent
        if cfg.memory:
            self.memory_sel = Select(cfg.memory_in)
            self.memory = nn.GRU(_width(cfg.memory_in), cfg.memory)
            extra += cfg.memory
        self.actor = mlp([n_in + extra, *cfg.actor_hidden, cfg.act_dim], act)
        self.critic = mlp([n_in, *cfg.critic_hidden, 1], act)
        self.log_std = nn.Parameter(torch.full((cfg.act_dim,), float(torch.tensor(cfg.init_std).log())))

    @property
    def has_latent(self) -> bool:
        return self.cfg.method in ("cmr", "him")

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """phi(s) for cmr; for him the estimator's output (v_hat, z) with z L2-normalized."""
        if self.cfg.method == "cmr":
            return self.encoder(self.enc_sel(obs))
        out = self.estimator(self.enc_sel(obs))
        v, z = out[..., :3], out[..., 3:]
        return torch.cat([v, nn.functional.normalize(z, dim=-1)], dim=-1)

    def latent(self, obs: torch.Tensor) -> torch.Tensor | None:
        """The latent the runtime records: phi(s) (cmr) or z (him)."""
        if not self.has_latent:
            return None
        e = self.encode(obs)
        return e if self.cfg.method == "cmr" else e[..., 3:]

    def act_mean(
        self, obs: torch.Tensor, memory: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Deterministic action (the exported one) and the encoder output; with a memory, `memory`
        is the GRU's output for this step (`memory_step`), (batch, H)."""
        x = self.actor_sel(obs)
        parts, e = [x], None
        if self.has_latent:
            e = self.encode(obs)
            parts.append(e)
        if self.cfg.memory:
            parts.append(memory)
        return self.actor(torch.cat(parts, dim=-1) if len(parts) > 1 else x), e

    def memory_step(self, obs: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """The GRU's next state h' from this step's observation (batch, D) and its state h (batch, 1, H),
        batch-first as the runtime feeds it back; h' is also this step's memory input to the actor."""
        _, h1 = self.memory(self.memory_sel(obs).unsqueeze(0), h.transpose(0, 1).contiguous())
        return h1.transpose(0, 1)

    def act_step(self, obs: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One policy step of a student with memory: the action mean and the GRU's next state h'
        (batch, 1, H) from obs (batch, D) and state h (batch, 1, H)."""
        h1 = self.memory_step(obs, h)
        return self.act_mean(obs, h1[:, 0])[0], h1

    def act_sequence(
        self, obs: torch.Tensor, h0: torch.Tensor, starts: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Means over a sequence obs (T, batch, D) from state h0 (batch, 1, H), the state zeroed before
        every step where `starts` (T, batch) is true (an episode's first step); (T, batch, A) and the
        encoder outputs (T, batch, .) or None."""
        h, hs = h0, []
        keep = (~starts).to(obs.dtype)[..., None, None]  # (T, batch, 1, 1)
        for t in range(obs.shape[0]):
            h = self.memory_step(obs[t], h * keep[t])
            hs.append(h[:, 0])
        T, B = obs.shape[:2]
        mean, e = self.act_mean(obs.reshape(T * B, -1), torch.stack(hs).reshape(T * B, -1))
        return mean.reshape(T, B, -1), None if e is None else e.reshape(T, B, -1)

    def distribution(self, obs: torch.Tensor) -> torch.distributions.Normal:
        mean, _ = self.act_mean(obs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self.actor_sel(obs)).squeeze(-1)

    def forward(self, obs: torch.Tensor):
        if self.cfg.memory:
            raise CmrError("a student with memory steps with its state: RecurrentStudent(model)(obs, h)")
        action, e = self.act_mean(obs)
        if not self.has_latent:
            return action
        return action, (e if self.cfg.method == "cmr" else e[..., 3:])


class RecurrentStudent(nn.Module):
    """A student with memory as its export steps it: obs (batch, D), h (batch, 1, H) -> action, h'
    (the interface of `foreign.RecurrentActor`, so cmr-export's stateful path takes it)."""

    def __init__(self, model: ActorCritic):
        super().__init__()
        self.model = model

    @property
    def state_names(self) -> list[str]:
        return ["h"]

    @property
    def state_shape(self) -> list[int]:
        return [1, 1, self.model.cfg.memory]

    def forward(self, obs: torch.Tensor, h: torch.Tensor):
        return self.model.act_step(obs, h)
