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
       cmr   InfoNCE(phi(s_t), phi(s'_t)) + lambda * contraction over (s_t, s'_t, s_t+1, s'_t+1)
       him   MSE(v_hat, v_true) + InfoNCE(z_t, target(s_t+1))
       lcp   gp_weight * E[|| d log pi(a_teacher | s) / ds ||^2] (action std fixed)
       naive nothing
  With a memory (`memory` > 0: a GRU in the student, any method), the imitation is over windows of two
  consecutive rollout chunks of one environment (2 x steps control steps) from the GRU state stored
  at the window's start: the first chunk re-warms that state (it was computed by older weights), the
  loss is taken over the second; the pair terms as above (`sequence_terms`).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field

import torch

from cmr_deploy.core.errors import CmrError
from cmr_deploy.learn.nn.losses import contraction, gradient_penalty, him_loss, info_nce, policy_gradient_penalty
from cmr_deploy.learn.nn.models import ActorCritic
from cmr_deploy.learn.teacher import DEFAULT_TEACHER, DEFAULT_TEACHER_CONTRACT


@dataclass
class TrainConfig:
    method: str = "cmr"
    out: str = "checkpoints/cmr_g1_29dof.pt"
    teacher: str = str(DEFAULT_TEACHER)
    teacher_contract: str = str(DEFAULT_TEACHER_CONTRACT)
    iterations: int = 3000
    minutes: float = 0.0  # wall-clock budget; 0 = none. Stops after the iteration that crosses it.
    envs: int = 64  # total: learner_envs in the learner's process, the rest split over the workers
    # rollout processes; the learner's own process steps learner_envs between its updates, so each
    # core runs one process (two processes on two cores, no time-slicing of three)
    workers: int = 1
    learner_envs: int = 32
    group: int = 16  # environments batched on one terrain (one MjModel) in a worker
    # rollout k+1 runs while update k does (its policy one update older): the cores stay busy
    pipeline: bool = True
    steps: int = 8  # rollout steps per env per iteration
    buffer_samples: int = 200_000
    batch: int = 512
    updates: int = 4  # minibatches per iteration (with keep_up: at most)
    # keep_up: the learner stops an iteration's updates early (after one) when another would make the
    # workers wait for it: cores stay on the physics and the sample reuse follows the machine's
    # arithmetic (timing-dependent, so not bit-reproducible; each iteration's count is logged)
    keep_up: bool = False
    # the learner's forward and backward passes: "bf16" under CPU autocast (bfloat16 matrix products,
    # fp32 weights, optimizer and losses' reductions), "fp32", or "auto" (bf16 where the CPU has
    # native bf16 arithmetic: AVX512-BF16 or AMX); the teacher's labels are fp32 always
    precision: str = "auto"
    # the learner's loss graph through torch.compile (inductor: fused elementwise kernels, fewer
    # passes over memory; 13.2 against 19.2 ms per CMR update here, ~10 s to compile the first
    # time, a few from inductor's cache): "auto" = where a C++ compiler is found, "on", "off"
    compile: str = "auto"
    lr: float = 3e-4
    beta_hold: float = 0.05  # fraction of iterations at beta = 1
    beta_zero: float = 0.4  # fraction of iterations where beta reaches 0
    terrains: list[str] = field(default_factory=lambda: ["flat", "uneven"])
    max_difficulty: float = 0.6
    min_difficulty: float = 0.0  # each terrain patch's difficulty ~ U(min_difficulty, max_difficulty)
    # every this many rollouts each environment group gets a new terrain patch (seed and difficulty
    # drawn again), its episodes restarting; 0: one patch per group for the whole run (the recipes
    # before fair12-v3)
    renew_terrain: int = 0
    # reality-gap axes of the training environments (sim.perturb's names and units; pushes make the
    # student meet the states the teacher recovers from); {} = none
    perturb: dict[str, float] = field(default_factory=dict)
    train_alpha_percept: float = 1.0
    # Proprioceptive training noise: each episode draws alpha_proprio ~ U(0, this). 0 (the default) is
    # the paper's setting (perception only); the shipped CMR was fine-tuned with 2 (see checkpoints/README.md).
    train_alpha_proprio_max: float = 0.0
    train_noise_terms: tuple[str, ...] = ()  # the proprioceptive terms that noise acts on; () = all
    init: str = ""  # start from this checkpoint's weights (fine-tuning); "" = random init
    recipe: str = ""  # the training recipe this run is a stage of (recorded in the checkpoint's infos)
    episode_s: float = 20.0
    history: int = 6
    memory: int = 0  # the student's GRU hidden size (0: none, a feed-forward student)
    tau: float = 0.04
    kappa: float = 0.1
    lam: float = 0.05
    # fewest falls in experiments/lcp_penalty/lcp_sweep.sh (checkpoints/README.md); shipped LCP: 3e-8
    gp_weight: float = 1e-6
    # LCP penalty: "policy" = d log pi(a|s)/ds at actions sampled from the student (LCP's definition);
    # "teacher" = at the teacher's label (how the shipped LCP was trained; it never balanced)
    gp_kind: str = "policy"
    # imitation weighted toward the samples the student copies worst (`imitation`): the rare states
    # before a fall, where the teacher's labels part from the student's actions by ~10x the usual
    # (experiments/pilots_12dof/README.md; a pilot at 2 fell no less); 0 = the plain mean square
    hard_weight: float = 0.0
    # DART (Laskey et al. 2017): each executed action + N(0, action_noise^2) per joint and step (action
    # units), so that the rollouts visit the states around the student's path that its own errors lead
    # to, each labelled by the teacher; the buffer keeps the states, not the noise. 0 = none
    action_noise: float = 0.0
    # the teacher takes over (HG-DAgger's intervention): where the student's action parts from the
    # teacher's label by a mean square over joints above `takeover` (action units^2), the teacher's
    # action is executed for the next `takeover_steps` steps, so the data holds the teacher's
    # recoveries from the states the student gets into (experiments/pilots_12dof/'s takeover check: the
    # teacher recovers from them, the student alone falls); 0 = never
    takeover: float = 0.0
    takeover_steps: int = 50
    seed: int = 0
    save_every: int = 200
    log_every: int = 10


# ------------------------------------------------------------------------------------------ losses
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
        zn, z2n = model.encode(b["s_next"]), model.encode(b["s2_next"])
        return {
            "infonce": info_nce(enc, z2, cfg.tau),
            "contraction": cfg.lam * contraction(enc, z2, zn, z2n, cfg.kappa),
        }
    target = torch.nn.functional.normalize(model.target(model.actor_sel(b["s_next"])), dim=-1)
    velocity, infonce = him_loss(enc[:, :3], b["v"], enc[:, 3:], target, cfg.tau)
    return {"velocity": velocity, "infonce": infonce}


def sequence_terms(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> dict[str, torch.Tensor]:
    """The loss terms for a student with memory. b["win"] is a window minibatch: s (T, B, D), a (T, B, A),
    done (T, B), h0 (B, 1, H), T = 2 x steps; the first `steps` steps warm the GRU state, the imitation
    (and LCP's penalty) are over the rest. The pair terms of CMR and HIM involve only their encoders
    (no memory), so they are taken, as without memory, over b's uniformly drawn (s_t, s_t+1) pairs:
    pairs from windows would set near-identical states of one trajectory as each other's negatives."""
    w, win = cfg.steps, b["win"]
    s = win["s"]
    if cfg.method == "lcp":
        s = s.clone().requires_grad_(True)
    starts = torch.zeros_like(win["done"])
    starts[1:] = win["done"][:-1]  # a step after an episode's last starts from zero state
    mean, _ = model.act_sequence(s, win["h0"], starts)
    terms = {"imitation": imitation(mean[w:], win["a"][w:], cfg.hard_weight)}
    if cfg.method in ("cmr", "him"):
        terms.update(encoder_terms(model, b, cfg, model.encode(b["s"])))
    elif cfg.method == "lcp":  # the gradient with respect to every observation of the window
        std = model.log_std.detach().exp()
        terms["gradient_penalty"] = cfg.gp_weight * policy_gradient_penalty(mean[w:], s, std)
    return terms


def method_loss(model: ActorCritic, b: dict[str, torch.Tensor], cfg: TrainConfig) -> tuple[torch.Tensor, dict]:
    """Total loss and its terms (floats) for one minibatch."""
    terms = method_terms(model, b, cfg)
    return sum(terms.values()), {k: float(v.detach()) for k, v in terms.items()}


def learner_compiled(choice: str, method: str, memory: int = 0) -> bool:
    """Whether the learner's loss graph goes through torch.compile (TrainConfig.compile): "auto"
    where inductor finds a C++ compiler, and not for LCP (its penalty differentiates the graph
    twice: "torch.compile with aot_autograd does not currently support double backward") nor a
    student with memory (its window's step-by-step unroll was not tried compiled)."""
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
