"""Both trainers' configuration, plain dataclasses that import no torch: DAgger distillation's
(`TrainConfig`, run by `distill_runner`) and PPO fine-tuning's (`FinetuneConfig`, run by
`finetune_runner`, with the algorithm's own `PPOConfig`), and their defaults."""

from __future__ import annotations

from dataclasses import dataclass, field

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.options import check_ranges, option
from cmr_deploy.core.paths import SHARED
from cmr_deploy.core.robot_file import TEACHER_CONTRACT

# the defaults of both trainers: the workplace's blind Holosoma teacher and its complete contract
DEFAULT_TEACHER = SHARED / "teachers" / "ppo_g1_29dof.onnx"
DEFAULT_TEACHER_CONTRACT = TEACHER_CONTRACT  # package data: a wheel finds it

# the students' methods (`nn.models`): the paper's CMR and its three baselines
METHODS = ("cmr", "him", "lcp", "naive")


@dataclass
class TrainConfig:
    method: str = option("cmr", "The student: the paper's CMR or a baseline.", choices=METHODS)
    out: str = "checkpoints/cmr_g1_29dof.pt"
    teacher: str = str(DEFAULT_TEACHER)
    teacher_contract: str = str(DEFAULT_TEACHER_CONTRACT)
    iterations: int = option(3000, "", lo=1, hi=10_000_000)
    # wall-clock budget; 0 = none. Stops after the iteration that crosses it.
    minutes: float = option(0.0, "Wall-clock budget (0: none).", lo=0.0, hi=7 * 24 * 60.0)
    envs: int = option(64, "", lo=1, hi=4096)  # learner_envs in the learner's process, the rest split over the workers
    # rollout processes; the learner's own process steps learner_envs between its updates, so each
    # core runs one process (two processes on two cores, no time-slicing of three); 0: none, the
    # learner's process steps every environment
    workers: int = option(1, "Rollout processes, beside the learner's own environments.", lo=0, hi=256)
    learner_envs: int = option(
        32, "DAgger: environments the learner's process steps itself between its updates (of --envs).", lo=0, hi=4096
    )
    group: int = option(16, "Environments batched on one terrain (one MjModel) in a worker.", lo=1, hi=4096)
    # rollout k+1 runs while update k does (its policy one update older): the cores stay busy
    pipeline: bool = True
    steps: int = option(8, "Rollout steps per environment per iteration.", lo=2, hi=10_000)
    buffer_samples: int = 200_000
    batch: int = option(512, "Minibatch size.", lo=2, hi=1_000_000)
    updates: int = option(4, "Minibatch updates per iteration (with --keep-up: at most).", lo=1, hi=10_000)
    # keep_up: the learner stops an iteration's updates early (after one) when another would make the
    # workers wait for it: cores stay on the physics and the sample reuse follows the machine's
    # arithmetic (timing-dependent, so not bit-reproducible; each iteration's count is logged)
    keep_up: bool = option(
        False,
        "DAgger: stop an iteration's updates early (after one, at most --updates) when another would make the "
        "workers wait (the sample reuse follows the machine; timing-dependent; the count is in the progress lines).",
    )
    # the learner's forward and backward passes: "bf16" under CPU autocast (bfloat16 matrix products,
    # fp32 weights, optimizer and losses' reductions), "fp32", or "auto" (bf16 where the CPU has
    # native bf16 arithmetic: AVX512-BF16 or AMX); the teacher's labels are fp32 always
    precision: str = option(
        "auto",
        "DAgger learner arithmetic: bf16 autocast (fp32 weights and optimizer), fp32, or auto (bf16 where the "
        "CPU has native bf16: AVX512-BF16 or AMX).",
        choices=("auto", "bf16", "fp32"),
    )
    # the learner's loss graph through torch.compile (inductor: fused elementwise kernels, fewer
    # passes over memory; 13.2 against 19.2 ms per CMR update here, ~10 s to compile the first
    # time, a few from inductor's cache): "auto" = where a C++ compiler is found, "on", "off"
    compile: str = option(
        "auto",
        "DAgger learner's loss graph through torch.compile (needs a C++ compiler; auto: where one is found; "
        "never for LCP).",
        choices=("auto", "on", "off"),
    )
    lr: float = option(3e-4, "Adam learning rate.", lo=0.0, hi=1.0, lo_open=True)
    beta_hold: float = 0.05  # fraction of iterations at beta = 1
    beta_zero: float = option(
        0.4, "Fraction of iterations where the teacher's action share reaches 0 (0: pure DAgger from the start).",
        lo=0.0, hi=1.0,
    )
    terrains: list[str] = field(default_factory=lambda: ["flat", "uneven"])
    # each terrain patch's difficulty ~ U(min_difficulty, max_difficulty)
    max_difficulty: float = option(0.6, "Each terrain patch's difficulty is drawn from U(--min-difficulty, this).",
                                   lo=0.0, hi=1.0)
    min_difficulty: float = option(0.0, "DAgger: the least terrain difficulty drawn (at most --max-difficulty).",
                                   lo=0.0, hi=1.0)
    # every this many rollouts each environment group gets a new terrain patch (seed and difficulty
    # drawn again), its episodes restarting; 0: one patch per group for the whole run (the recipes
    # before fair12-v3)
    renew_terrain: int = option(
        0,
        "DAgger: every N iterations each environment group gets a new terrain patch (seed and difficulty drawn "
        "again), its episodes restarting; 0: one patch per group for the whole run.",
        lo=0, hi=1_000_000,
    )
    # reality-gap axes of the training environments (sim.perturb's names and units; pushes make the
    # student meet the states the teacher recovers from); {} = none
    perturb: dict[str, float] = field(default_factory=dict)
    train_alpha_percept: float = 1.0
    # each 4 s command draw is the zero command with this probability (standing at rest, stopping, starting)
    stand_share: float = option(
        0.0, "DAgger: the share of command draws that are the zero command (standing still).", lo=0.0, hi=1.0
    )
    # Proprioceptive training noise: each episode draws alpha_proprio ~ U(0, this). 0 (the default) is
    # the paper's setting (perception only); the shipped CMR was fine-tuned with 2 (see checkpoints/README.md).
    train_alpha_proprio_max: float = option(
        0.0,
        "Proprioceptive training noise: each episode draws alpha ~ U(0, this). 0 is the paper's setting.",
        lo=0.0, hi=10.0, flag="--alpha-proprio",
    )
    train_noise_terms: tuple[str, ...] = ()  # the proprioceptive terms that noise acts on; () = all
    init: str = ""  # start from this checkpoint's weights (fine-tuning); "" = random init
    recipe: str = ""  # the training recipe this run is a stage of (recorded in the checkpoint's infos)
    episode_s: float = 20.0
    history: int = option(
        6, "Frames of proprioceptive history the student sees (the shipped students: 6, 0.12 s at 50 Hz).", lo=1, hi=100
    )
    memory: int = option(
        0, "DAgger: the student's GRU hidden size (0: none). A student with memory exports with its state.",
        lo=0, hi=1024,
    )
    tau: float = 0.04
    kappa: float = option(0.1, "CMR: the contraction factor kappa of the Lipschitz term (paper: 0.1).", lo=0.0, hi=1.0)
    lam: float = option(0.05, "CMR: the Lipschitz term's weight lambda (paper: 0.05).", lo=0.0, hi=1000.0)
    # CMR's pairs (s_t, s'_t) -> (s_t+1, s'_t+1) for the Lipschitz term: "carried" = s'_t+1 is s'_t's own
    # successor, its history carrying s'_t's perturbed frames and its newest frame and height map s_t+1's
    # (the paper's evolution of one difference, issue #62); "twin" = the twin's next observation, a fresh
    # noise draw at every step (stationary pairs: E S_t+1 = E S_t, so the term only shrinks S); the
    # students shipped before issue #62 were trained with "twin" (their recorded configs lack the field)
    contraction_pairs: str = option(
        "carried",
        "CMR: the Lipschitz term's successor pair: carried (s'_t's perturbation carried by its history, no new "
        "draw at t+1) or twin (the twin's next observation, a fresh draw: the shipped students').",
        choices=("carried", "twin"),
    )
    contraction_form: str = option(
        "hinge",
        "CMR: the Lipschitz term's form: hinge (the paper's E[S_t+1 - kappa^2 S_t]_+) or ratio (E[S_t+1 / S_t - "
        "kappa^2]_+, S_t held fixed: met only by contraction, not by a latent that shrinks as a whole).",
        choices=("hinge", "ratio"),
    )
    # fewest falls in experiments/lcp_penalty/lcp_sweep.sh (checkpoints/README.md); shipped LCP: 3e-8
    gp_weight: float = option(1e-6, "LCP: gradient-penalty weight.", lo=0.0, hi=100.0)
    # LCP penalty: "policy" = d log pi(a|s)/ds at actions sampled from the student (LCP's definition);
    # "teacher" = at the teacher's label (how the shipped LCP was trained; it never balanced)
    gp_kind: str = "policy"
    # imitation weighted toward the samples the student copies worst (`imitation`): the rare states
    # before a fall, where the teacher's labels part from the student's actions by ~10x the usual
    # (experiments/pilots_12dof/README.md; a pilot at 2 fell no less); 0 = the plain mean square
    hard_weight: float = option(
        0.0,
        "DAgger: imitation weighted toward the samples copied worst, each weight 1 + K x its squared error over "
        "the minibatch's mean (0: the plain mean square).",
        lo=0.0, hi=1000.0,
    )
    # DART (Laskey et al. 2017): each executed action + N(0, action_noise^2) per joint and step (action
    # units), so that the rollouts visit the states around the student's path that its own errors lead
    # to, each labelled by the teacher; the buffer keeps the states, not the noise. 0 = none
    action_noise: float = option(
        0.0,
        "DAgger: Gaussian noise of this std (action units) added to every executed action in the rollouts (DART), "
        "so the teacher labels the states the student's own errors lead to (0: none).",
        lo=0.0, hi=10.0,
    )
    # the teacher takes over (HG-DAgger's intervention): where the student's action parts from the
    # teacher's label by a mean square over joints above `takeover` (action units^2), the teacher's
    # action is executed for the next `takeover_steps` steps, so the data holds the teacher's
    # recoveries from the states the student gets into (experiments/pilots_12dof/'s takeover check: the
    # teacher recovers from them, the student alone falls); 0 = never
    takeover: float = option(
        0.0,
        "DAgger: where the student's action parts from the teacher's by a mean square over joints above this, the "
        "teacher acts for the next --takeover-steps steps (HG-DAgger), so the data holds its recoveries (0: never).",
        lo=0.0, hi=100.0,
    )
    takeover_steps: int = option(50, "DAgger: policy steps of each takeover.", lo=1, hi=100_000)
    seed: int = option(0, "", lo=0, hi=2**63 - 1)
    save_every: int = 200
    log_every: int = 10

    def check(self) -> None:
        """Every value in range, one line naming cmr-train's option for it (cmr-train and
        `distill_runner.train` call it before anything starts)."""
        from cmr_deploy.sim.noise import check_noise_terms
        from cmr_deploy.sim.perturb import Perturbation
        from cmr_deploy.sim.terrain import TERRAINS

        check_ranges(self)
        checks.number("--min-difficulty", self.min_difficulty, 0.0, self.max_difficulty)
        if self.envs < self.workers:
            raise CmrError(f"--envs must be >= --workers, found {self.envs} < {self.workers}")
        bad = [t for t in self.terrains if t not in TERRAINS]
        if bad:
            raise CmrError(f"--terrain: unknown terrain '{bad[0]}' (known: {', '.join(TERRAINS)})")
        check_noise_terms(self.train_noise_terms, "--noise-terms: unknown term")
        Perturbation.parse([f"{k}={v}" for k, v in self.perturb.items()])


@dataclass
class PPOConfig:
    gamma: float = 0.99
    lam: float = 0.95
    clip: float = 0.2
    value_coef: float = 1.0
    entropy_coef: float = 0.005
    kl_target: float = 0.01
    lr_min: float = 1e-5
    lr_max: float = 1e-2


# group k's terrain is PPO_TERRAINS[k % 8]: with 8 groups, stairs up 3, stairs down 2, the others 1
PPO_TERRAINS = (
    "stairs_up",
    "stairs_down",
    "stepping_stones",
    "uneven",
    "stairs_up",
    "stairs_down",
    "slope",
    "stairs_up",
)


@dataclass
class FinetuneConfig:
    out: str = "checkpoints/teacher_perceptive_g1_29dof.pt"
    teacher: str = str(DEFAULT_TEACHER)
    teacher_contract: str = str(DEFAULT_TEACHER_CONTRACT)
    iterations: int = option(3000, "", lo=1, hi=10_000_000)
    minutes: float = option(0.0, "Wall-clock budget (0: none).", lo=0.0, hi=7 * 24 * 60.0)
    envs: int = option(64, "", lo=1, hi=4096)
    workers: int = option(2, "Rollout processes.", lo=1, hi=256)
    group: int = 8
    steps: int = 48  # per environment per iteration: 3072 samples with 64 environments
    epochs: int = 5
    minibatches: int = 4
    lr: float = 1e-4  # the actor's initial step size (then KL-adaptive)
    critic_lr: float = 3e-4
    trunk_lr_scale: float = 0.0  # the teacher's layers' step size / the actor's (0: frozen)
    init_std: float = 0.1
    critic_warmup: int = 100
    terrains: list[str] = field(default_factory=lambda: list(PPO_TERRAINS))
    levels: int = 11  # difficulty = level / (levels - 1)
    promote_after: int = 8  # episodes of a group between curriculum decisions
    episode_s: float = 20.0
    forward_speed: tuple[float, float] = (0.3, 0.8)
    push_interval_s: float = 8.0
    push_velocity: float = 0.5  # m/s, U(-this, this) added to the base's planar velocity
    friction: tuple[float, float] = (0.5, 1.25)  # factor on every geom's sliding friction, per group
    # U(0, this) per episode: 0 as the students' stage 1, 2 as their stage 2
    alpha_proprio_max: float = option(0.0, "Proprioceptive training noise alpha ~ U(0, this) per episode.",
                                      lo=0.0, hi=10.0, flag="--alpha-proprio")
    alpha_percept: float = 1.0
    seed: int = option(0, "", lo=0, hi=2**63 - 1)
    save_every: int = 50
    log_every: int = 5
    anchor_kl: float = 0.2  # weight of the KL to the blind teacher's action distribution
    # no entropy bonus: it only widened the std (0.100 -> 0.107 in 270 actor iterations), i.e. more falls
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig(lr_min=1e-6, entropy_coef=0.0))

    def check(self) -> None:
        """Every option in range, one line naming cmr-train's flag (`finetune_runner.finetune` calls it first)."""
        check_ranges(self)
        if self.envs < self.workers:
            raise CmrError(f"--envs must be >= --workers, found {self.envs} < {self.workers}")
