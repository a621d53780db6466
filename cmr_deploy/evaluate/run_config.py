"""What one evaluation run does (RunConfig): a module of its own, without the simulator, so that the
commands that take its defaults as their options' (cmr-sim2sim, cmr-verdict, cmr-identify) answer
--help without loading MuJoCo."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.options import check_ranges, option
from cmr_deploy.policy.commands import COMMAND_MODES, MAX_SPEED, CommandRanges
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation
from cmr_deploy.sim.terrain import PAPER_NAMES, TERRAINS

MAX_DURATION = 3600.0  # s: longest episode (and command period) a run accepts
MAX_EPISODES = 100_000


@dataclass
class RunConfig:
    """What one evaluation run does."""

    episodes: int = option(8, "Episodes per seed.", lo=1, hi=MAX_EPISODES)
    duration: float = option(20.0, "Seconds of simulated time per episode.", lo=0.0, hi=MAX_DURATION, lo_open=True)
    resample: float = option(4.0, "Seconds between command draws.", lo=0.0, hi=MAX_DURATION, lo_open=True)
    seed: int = option(0, "Derives every random stream of the run.", lo=0, hi=2**63 - 1)
    commands: CommandRanges = field(default_factory=CommandRanges)
    terrain: str = "flat"
    difficulty: float = 0.5
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    mode: str = "random"  # commands: one of COMMAND_MODES (policy.commands says what each commands)
    stand_share: float = option(
        0.0, "--commands random: the share of draws that are the zero command (standing still), in [0, 1].",
        lo=0.0, hi=1.0,
    )
    forward_speed: float = option(0.5, "vx of --commands forward, m/s.", lo=0.0, hi=MAX_SPEED, lo_open=True)
    spawn_yaw_jitter: float = 0.1  # rad: initial yaw = traverse direction + U(-this, this)
    spawn_joint_jitter: float = 0.05  # rad: initial joint positions = default + U(-this, this) each
    perturb: Perturbation = Perturbation()  # the reality-gap axes (sim.perturb); neutral: none

    def check(self) -> None:
        """Every field in range, named as its CLI option; raises CmrError."""
        check_ranges(self)  # --episodes, --duration, --resample, --seed, --stand-share, --forward-speed
        checks.number("--difficulty", self.difficulty, 0.0, 1.0)
        if self.mode not in COMMAND_MODES:
            raise CmrError(f"--commands must be one of {', '.join(COMMAND_MODES)}, found '{self.mode}'")
        checks.number("spawn_yaw_jitter", self.spawn_yaw_jitter, 0.0, math.pi / 4)
        checks.number("spawn_joint_jitter", self.spawn_joint_jitter, 0.0, 0.5)
        self.commands.check()
        self.perturb.check()
        self.terrain = PAPER_NAMES.get(self.terrain, self.terrain)
        if self.terrain not in TERRAINS:
            raise CmrError(f"unknown terrain '{self.terrain}' (known: {', '.join(TERRAINS)}, or I..VI)")
