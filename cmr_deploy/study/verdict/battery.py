"""The standard battery a policy's verdict rests on: what is run, at which levels, and what it must pass.

Checks (each a grid of levels ordered away from the nominal, and the level it is required to pass):
- tracking: random commands on flat, uneven and slope (difficulty 0.5) under the paper's noise cases
  I-V, each against the same terrain without noise;
- forward: straight traverses (0.5 m/s) over the terrains with levels, difficulty searched 0 -> 1,
  required 0.5; failure there is a fall or not reaching the goal (sim.terrain.GOAL);
- axis: each reality-gap axis (sim.perturb) on flat under noise I, each side of neutral searched
  outward, required at a level a G1 plausibly shows (`REQUIRED`: a DDS hop and a motor loop of latency,
  gains within 20 %, a degree of IMU attitude, ...), against the unperturbed run;
- model: the unperturbed run on a second robot model (`--second-robot`), against the project's model;
- start: a robot run's first and last seconds on flat ground under noise I (20 s episodes): standing at a
  zero command from the spawn pose (an episode fails by falling or by drifting more than STAND_DRIFT m/s:
  the base's net planar displacement over the episode / its length; joint power reported), stopping
  from the range's fastest forward command, turning in place both ways, and command steps (zero and a
  draw in turn); each fails an episode that falls.

A motion-tracking policy's battery (`clip_battery`) plays its clip (its first `Plan.duration` s, after the
hold at frame 0) instead of commands: tracking under noise cases I-V on flat ground against the clip
without noise (its tracking error the clip's joint error, rad), the same reality-gap axes and levels,
and the second model; no traverses or start checks, which are a walker's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.sim.perturb import Perturbation

TRACK_TERRAINS = ("flat", "uneven", "slope")
NOISES = ("I", "II", "III", "IV", "V")
FORWARD_TERRAINS = ("stairs_up", "stairs_down", "stepping_stones", "balance_beam")
DIFFICULTIES = tuple(round(0.1 * k, 1) for k in range(11))
PUSH_INTERVAL_S = 2.0  # s between pushes on the push_mps axis
FORWARD_DURATION = 20.0  # s per traverse: 4 m of course at 0.5 m/s with room to spare
START_MODES = ("stand", "stop", "turn", "steps")  # cmr-sim2sim's --commands of a run's first and last seconds
QUICK_START = ("stand", "stop")
START_DURATION = 20.0  # s per episode: at least 20 s of standing, as a robot stands after arming
STAND_DRIFT = 0.05  # m/s: the most net drift of the base a standing episode may show

# axis -> (levels below neutral, levels above), each ordered away from neutral; the required level of each side
AXES: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "action_latency_ms": ((), (10, 20, 30, 40, 50, 60, 70, 80, 90, 100)),
    "obs_delay_ms": ((), (10, 20, 30, 40, 50, 60, 70, 80, 90, 100)),
    "kp_scale": ((0.9, 0.8, 0.7, 0.6, 0.5, 0.4), (1.1, 1.2, 1.3, 1.4, 1.6, 1.8, 2.0)),
    "kd_scale": ((0.8, 0.6, 0.4, 0.2), (1.5, 2.0, 2.5, 3.0, 4.0)),
    "effort_scale": ((0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3), ()),
    "foot_friction": ((0.8, 0.6, 0.5, 0.4, 0.3, 0.2), ()),  # absolute; neutral: the model's own 1.0
    "added_mass_kg": ((), (2.5, 5.0, 7.5, 10.0, 15.0, 20.0)),
    "com_offset_x_m": ((-0.025, -0.05, -0.075, -0.1), (0.025, 0.05, 0.075, 0.1)),
    "gyro_bias_rad_s": ((), (0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)),
    "orientation_bias_rad": ((), (0.01, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15)),
    "push_mps": ((), (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)),
    "joint_damping": ((), (0.25, 0.5, 1.0, 1.5, 2.0, 3.0)),
    "joint_frictionloss": ((), (0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5)),
    "armature_scale": ((0.5, 0.25, 0.0), (1.25, 1.5, 2.0, 2.5, 3.0)),
}
REQUIRED: dict[str, tuple[float | None, float | None]] = {
    "action_latency_ms": (None, 20),
    "obs_delay_ms": (None, 20),
    "kp_scale": (0.8, 1.2),
    "kd_scale": (0.6, 1.5),
    "effort_scale": (0.8, None),
    "foot_friction": (0.5, None),
    "added_mass_kg": (None, 2.5),
    "com_offset_x_m": (-0.025, 0.025),
    "gyro_bias_rad_s": (None, 0.1),
    "orientation_bias_rad": (None, 0.02),
    "push_mps": (None, 0.5),
    "joint_damping": (None, 0.5),
    "joint_frictionloss": (None, 0.3),
    "armature_scale": (0.5, 1.5),
}
QUICK_NOISES = ("I", "III", "V")
QUICK_FORWARD = ("stairs_up", "stepping_stones")
QUICK_AXES = ("action_latency_ms", "obs_delay_ms", "kp_scale", "kd_scale", "orientation_bias_rad", "push_mps")


@dataclass(frozen=True)
class Setting:
    """Where a level's episodes run (hashable: episodes are shared between checks that name one)."""

    terrain: str = "flat"
    difficulty: float = 0.5
    noise: str = "I"  # a noise case, or "none"
    mode: str = "random"  # commands: random draws or a forward traverse
    duration: float = 0.0  # s per episode; 0: the plan's (tracking and axes)
    perturb: Perturbation = Perturbation()
    second_robot: bool = False  # on the --second-robot model

    def label(self) -> str:
        p = ", ".join(f"{k}={v:g}" for k, v in self.perturb.changed().items())
        model = ", second model" if self.second_robot else ""
        return f"{self.terrain} d{self.difficulty:g}, noise {self.noise}, {self.mode}{', ' + p if p else ''}{model}"


@dataclass(frozen=True)
class Check:
    """One verdict: a grid of levels (ordered away from nominal), the level required, and its reference."""

    name: str
    kind: str  # tracking | forward | axis | model | start
    axis: str  # what the levels are: a perturbation axis, "difficulty", "noise" or "robot model"
    levels: tuple = ()
    required: object = None
    settings: tuple[Setting, ...] = ()  # one per level
    reference: Setting | None = None  # tracking is judged against it (None: falls only)
    side: str = ""  # low | high, for an axis

    @property
    def required_index(self) -> int:
        return self.levels.index(self.required)


def _axis(axis: str, side: str, levels: tuple, required, base: Setting) -> Check:
    extra = {"push_interval_s": PUSH_INTERVAL_S} if axis == "push_mps" else {}
    settings = tuple(replace(base, perturb=Perturbation(**{axis: float(v), **extra})) for v in levels)
    return Check(f"{axis} ({side})", "axis", axis, levels, required, settings, base, side)


def battery(quick: bool = False, second_robot: bool = False, axes: tuple[str, ...] | None = None) -> list[Check]:
    """The checks in the order the report lists them (`--quick`: fewer noise cases, terrains and axes)."""
    noises = QUICK_NOISES if quick else NOISES
    checks: list[Check] = []
    for t in TRACK_TERRAINS:
        ref = Setting(terrain=t, noise="none")
        for n in noises:
            s = replace(ref, noise=n)
            checks.append(Check(f"tracking {t}, noise {n}", "tracking", "noise", (n,), n, (s,), ref))
    for t in QUICK_FORWARD if quick else FORWARD_TERRAINS:
        settings = tuple(Setting(terrain=t, difficulty=d, mode="forward", duration=FORWARD_DURATION)
                         for d in DIFFICULTIES)
        checks.append(Check(f"forward {t}", "forward", "difficulty", DIFFICULTIES, 0.5, settings))
    base = Setting()  # flat, noise I: the paper's sim2sim setting
    chosen = axes if axes is not None else (QUICK_AXES if quick else tuple(AXES))
    unknown = [a for a in chosen if a not in AXES]
    if unknown:
        raise CmrError(f"--axes: unknown axis {unknown[0]!r} (known: {', '.join(AXES)})")
    for axis in chosen:
        for side, levels, req in zip(("low", "high"), AXES[axis], REQUIRED[axis]):
            if levels:
                checks.append(_axis(axis, side, levels, req, base))
    for m in QUICK_START if quick else START_MODES:
        s = replace(base, mode=m, duration=START_DURATION)
        checks.append(Check(f"start: {m}", "start", "commands", (m,), m, (s,)))
    if second_robot:
        s = replace(base, second_robot=True)
        checks.append(Check("second robot model", "model", "robot model", ("second",), "second", (s,), base))
    return checks


def clip_battery(quick: bool = False, second_robot: bool = False, axes: tuple[str, ...] | None = None) -> list[Check]:
    """A motion policy's checks: the clip under the noise cases, along the axes, on the second model."""
    from cmr_deploy.study.campaign.jobs import CLIP

    ref = Setting(noise="none", mode=CLIP)
    checks = [Check(f"clip, noise {n}", "tracking", "noise", (n,), n, (replace(ref, noise=n),), ref)
              for n in (QUICK_NOISES if quick else NOISES)]
    walker = battery(quick, second_robot, axes)
    base = Setting(mode=CLIP)
    for c in walker:
        if c.kind == "axis":
            checks.append(replace(c, settings=tuple(replace(s, mode=CLIP) for s in c.settings), reference=base))
        elif c.kind == "model":
            checks.append(replace(c, settings=(replace(base, second_robot=True),), reference=base))
    return checks


@dataclass
class Plan:
    """How many episodes a level gets and what the whole battery may cost. workers and seed are
    cmr-verdict's --workers and --seed (their defaults declared here once)."""

    batch: int = 16  # episodes added to an undecided level at a time
    cap: int = 48  # at most this many per level; still undecided there: "not decided"
    alpha: float = 0.1  # the falls test's error rates (alpha = beta)
    budget_s: float = 600.0  # wall-clock seconds for the battery; checks left when it is spent: not decided
    workers: int = 2
    seed: int = 0  # terrains and every episode's draws (the same for every policy: paired episodes)
    reference_episodes: int = 48  # every reference runs this many up front (its tracking mean and se)
    duration: float = RunConfig.duration  # s per tracking and axis episode (commands redrawn every RunConfig.resample)

    @classmethod
    def quick(cls, **kw) -> Plan:
        return cls(batch=16, cap=16, alpha=0.2, budget_s=120.0, reference_episodes=16, duration=10.0, **kw)
