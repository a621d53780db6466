"""Both trainers' configuration, plain dataclasses that import no torch: DAgger distillation's
(`TrainConfig`, run by `distill_runner`) and PPO fine-tuning's (`FinetuneConfig`, run by
`finetune_runner`, with the algorithm's own `PPOConfig`), and their defaults."""

from __future__ import annotations

from dataclasses import dataclass, field

from cmr_deploy.core.paths import SHARED
from cmr_deploy.core.robot_file import TEACHER_CONTRACT

# the defaults of both trainers: the workplace's blind Holosoma teacher and its complete contract
DEFAULT_TEACHER = SHARED / "teachers" / "ppo_g1_29dof.onnx"
DEFAULT_TEACHER_CONTRACT = TEACHER_CONTRACT  # package data: a wheel finds it

# the students' methods (`nn.models`): the paper's CMR and its three baselines
METHODS = ("cmr", "him", "lcp", "naive")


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
    iterations: int = 100_000
    minutes: float = 0.0
    envs: int = 64
    workers: int = 2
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
    alpha_proprio_max: float = 0.0  # U(0, this) per episode: 0 as the students' stage 1, 2 as their stage 2
    alpha_percept: float = 1.0
    seed: int = 0
    save_every: int = 50
    log_every: int = 5
    anchor_kl: float = 0.2  # weight of the KL to the blind teacher's action distribution
    # no entropy bonus: it only widened the std (0.100 -> 0.107 in 270 actor iterations), i.e. more falls
    ppo: PPOConfig = field(default_factory=lambda: PPOConfig(lr_min=1e-6, entropy_coef=0.0))
