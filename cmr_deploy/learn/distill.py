"""Training the shipped students: DAgger from a teacher ONNX policy, with each method's own losses.

This file holds the algorithm's configuration and losses; the loop is `distill_runner`, the rollouts
`distill_rollout`, the dataset `storage` (rsl_rl's split). Per iteration:
  1. rollout: worker processes step their G1 environments (the same `G1Env` as cmr-sim2sim: robot,
     terrains, command sampling, noise). In every state the teacher acts on its own clean
     observation; the student sees the CMR observation with training noise (alpha 1 on perception
     only, as the paper trains), twice, with independent noise draws (s_t and s'_t). The executed
     action is beta * a_teacher + (1 - beta) * a_student (+ Gaussian noise with `action_noise`; the
     teacher's alone for a while after the student parts from it, with `takeover`), beta decaying
     from 1 to 0; every visited state is labelled with the teacher's action.
  2. update: minibatches from the aggregated dataset (a ring buffer of rollout chunks), loss =
     imitation MSE(mu_student(s_t), a_teacher) (with `hard_weight` k > 0 a weighted mean, each
     sample's weight 1 + k e_i / mean(e), e_i its own squared error: `imitation`) + the method's terms:
       cmr   InfoNCE(phi(s_t), phi(s'_t)) + lambda * contraction over (s_t, s'_t, s_t+1, s'_t+1), s'_t+1
             s'_t's own successor (`successor_twin`; the term's violation rate, mean S_t+1 / S_t and mean S_t logged)
       him   MSE(v_hat, v_true) + InfoNCE(z_t, target(s_t+1))
       lcp   gp_weight * E[|| d log pi(a_teacher | s) / ds ||^2] (action std fixed)
       naive nothing
  With a memory (`memory` > 0: a GRU in the student, any method), the imitation is over sequences of two
  consecutive rollout chunks of one environment (2 x steps control steps) from the GRU state stored
  at the sequence's start: the first chunk re-warms that state (it was computed by older weights), the
  loss is taken over the second; the pair terms as above (`sequence_terms`).
"""

from __future__ import annotations

import os
import shutil

import torch

from cmr_deploy.core.errors import CmrError
from cmr_deploy.learn.config import TrainConfig
from cmr_deploy.learn.nn.losses import (
    contraction,
    contraction_stats,
    gradient_penalty,
    him_loss,
    info_nce,
    policy_gradient_penalty,
)
from cmr_deploy.learn.nn.models import ActorCritic

# the terms that are logged but are not part of the loss (detached diagnostics)
DIAGNOSTICS = ("contraction_violation", "contraction_ratio", "contraction_s")


# ------------------------------------------------------------------------------------------ losses
def loss_of(terms: dict[str, torch.Tensor]) -> torch.Tensor:
    """The loss: the sum of the terms that are not diagnostics."""
    return sum(v for k, v in terms.items() if k not in DIAGNOSTICS)


def successor_twin(s_next: torch.Tensor, s2: torch.Tensor, history: list[int], frames: int) -> torch.Tensor:
    """s'_t+1 as s'_t's own successor: s_t+1 (its newest frame, height map and every other term) with the
    history's older frames s'_t's frames shifted by one (frame-major, newest first; `history` the block's
    [start, stop)), so s'_t's perturbation is carried forward and no new one is drawn at t+1."""
    a, b = history
    w = (b - a) // frames  # one frame's width
    return torch.cat([s_next[..., : a + w], s2[..., a : b - w], s_next[..., b:]], dim=-1)


def imitation(mean: torch.Tensor, a: torch.Tensor, k: float) -> torch.Tensor:
    """The imitation loss over samples (all but the last axis): the mean square for k = 0, else the
    mean of e_i weighted by w_i = 1 + k e_i / mean(e), the weights held constant (detached)."""
    e = (mean - a).pow(2).mean(-1)  # e_i = |mu(s_i) - a_i|^2 / A
    if not k:
        return e.mean()
    w = 1.0 + k * e.detach() / e.detach().mean().clamp_min(1e-12)  # w_i = 1 + k e_i / mean(e)
    return (w * e).sum() / w.sum()  # sum_i w_i e_i / sum_i w_i


def method_terms(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """The loss terms of one minibatch (their sum is the loss), as tensors: the graph `torch.compile`
    takes (no host synchronisation inside)."""
    terms: dict[str, torch.Tensor] = {}
    s = b["s"]
    if cfg.method == "lcp":
        s = s.clone().requires_grad_(True)
    mean, enc = model.act_mean(s)
    terms["imitation"] = imitation(mean, b["a"], cfg.hard_weight)
    if cfg.method in ("cmr", "him"):
        terms.update(encoder_terms(model, b, cfg, enc))
    elif cfg.method == "lcp" and cfg.gp_kind == "policy":
        std = model.log_std.detach().exp()
        terms["gradient_penalty"] = cfg.gp_weight * policy_gradient_penalty(mean, s, std)
    elif cfg.method == "lcp":  # the shipped LCP's variant: the gradient at the teacher's label
        std = model.log_std.detach().exp()
        logp = torch.distributions.Normal(mean, std).log_prob(b["a"]).sum(-1)
        terms["gradient_penalty"] = cfg.gp_weight * gradient_penalty(logp, s)
    return terms


def encoder_terms(
    model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig, enc: torch.Tensor
) -> dict[str, torch.Tensor]:
    """CMR's and HIM's pair terms over b's (s_t, s_t+1) pairs, `enc` the encoder's output at b["s"]."""
    if cfg.method == "cmr":
        z2 = model.encode(b["s2"])
        if cfg.contraction_pairs == "carried":
            s2n = successor_twin(b["s_next"], b["s2"], model.cfg.encoder_in[0], cfg.history)
        else:  # "twin": the twin's own next observation, a fresh draw (the students shipped before #62)
            s2n = b["s2_next"]
        zn, z2n = model.encode(b["s_next"]), model.encode(s2n)
        violation, ratio, s_t = contraction_stats(enc, z2, zn, z2n, cfg.kappa)
        return {
            "infonce": info_nce(enc, z2, cfg.tau),
            "contraction": cfg.lam * contraction(enc, z2, zn, z2n, cfg.kappa, cfg.contraction_form),
            "contraction_violation": violation,
            "contraction_ratio": ratio,
            "contraction_s": s_t,
        }
    target = torch.nn.functional.normalize(model.target(model.actor_sel(b["s_next"])), dim=-1)
    velocity, infonce = him_loss(enc[:, :3], b["v"], enc[:, 3:], target, cfg.tau)
    return {"velocity": velocity, "infonce": infonce}


def sequence_terms(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """The loss terms for a student with memory. b["seq"] is a sequence minibatch: s (T, B, D), a (T, B, A),
    done (T, B), h0 (B, 1, H), T = 2 x steps; the first `steps` steps warm the GRU state, the imitation
    (and LCP's penalty) are over the rest. The pair terms of CMR and HIM involve only their encoders
    (no memory), so they are taken, as without memory, over b's uniformly drawn (s_t, s_t+1) pairs:
    pairs from sequences would set near-identical states of one trajectory as each other's negatives."""
    w, seq = cfg.steps, b["seq"]
    s = seq["s"]
    if cfg.method == "lcp":
        s = s.clone().requires_grad_(True)
    starts = torch.zeros_like(seq["done"])
    starts[1:] = seq["done"][:-1]  # a step after an episode's last starts from zero state
    mean, _ = model.act_sequence(s, seq["h0"], starts)
    terms = {"imitation": imitation(mean[w:], seq["a"][w:], cfg.hard_weight)}
    if cfg.method in ("cmr", "him"):
        terms.update(encoder_terms(model, b, cfg, model.encode(b["s"])))
    elif cfg.method == "lcp":  # the gradient with respect to every observation of the sequence
        std = model.log_std.detach().exp()
        terms["gradient_penalty"] = cfg.gp_weight * policy_gradient_penalty(mean[w:], s, std)
    return terms


def method_loss(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> tuple[torch.Tensor, dict]:
    """Total loss and its terms (floats) for one minibatch."""
    terms = method_terms(model, b, cfg)
    return loss_of(terms), {k: float(v.detach()) for k, v in terms.items()}


def learner_compiled(choice: str, method: str, memory: int = 0) -> bool:
    """Whether the learner's loss graph goes through torch.compile (TrainConfig.compile): "auto"
    where inductor finds a C++ compiler, and not for LCP (its penalty differentiates the graph
    twice: "torch.compile with aot_autograd does not currently support double backward") nor a
    student with memory (its sequence's step-by-step unroll was not tried compiled)."""
    if choice not in ("auto", "on", "off"):
        raise CmrError(f"--compile must be auto, on or off, found '{choice}'")
    compiler = shutil.which(os.environ.get("CXX", "g++")) or shutil.which("clang++")
    if choice == "on" and not compiler:
        raise CmrError("--compile on needs a C++ compiler (g++, clang++ or $CXX), found none")
    return choice != "off" and method != "lcp" and bool(compiler) and not memory


def learner_terms(model: ActorCritic, cfg: TrainConfig, bf16: bool, compiled: bool):
    """minibatch -> its loss terms (tensors), under the learner's precision, compiled or eager."""

    of = sequence_terms if cfg.memory else method_terms

    def terms(b: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            return of(model, b, cfg)

    return torch.compile(terms) if compiled else terms


def learner_bf16(precision: str) -> bool:
    """Whether the learner runs under bfloat16 autocast (TrainConfig.precision)."""
    if precision not in ("auto", "bf16", "fp32"):
        raise CmrError(f"--precision must be auto, bf16 or fp32, found '{precision}'")
    native = torch.cpu._is_avx512_bf16_supported() or torch.cpu._is_amx_tile_supported()
    return precision == "bf16" or (precision == "auto" and native)


def beta_at(it: int, cfg: TrainConfig) -> float:
    """1 for the first beta_hold of training, then linear to 0 at beta_zero, then 0."""
    x = it / max(cfg.iterations, 1)
    if cfg.beta_zero <= 0.0:
        return 0.0
    if x <= cfg.beta_hold:
        return 1.0
    return float(max(0.0, 1.0 - (x - cfg.beta_hold) / max(cfg.beta_zero - cfg.beta_hold, 1e-9)))


def smoke_config(out: str, method: str = "cmr") -> TrainConfig:
    """One short iteration for tests."""
    return TrainConfig(
        method=method,
        out=out,
        iterations=1,
        envs=2,
        workers=1,
        learner_envs=1,  # one environment in a worker, one in the learner's process
        steps=4,
        buffer_samples=64,
        batch=4,
        updates=1,
        save_every=0,
        log_every=1,
        episode_s=1.0,
        compile="off",  # a test's one update would wait ~10 s for inductor
    )
