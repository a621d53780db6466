"""cmr-sim2sim's options (Sim2simOptions): a module of their own, without the simulator, so that the
command's --help reads their defaults without loading MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from cmr_deploy.evaluate.run_config import RunConfig


@dataclass(frozen=True)
class Sim2simOptions:
    """cmr-sim2sim's options as given (units and meanings in its --help); checked by `run_sim2sim`. Each
    default is declared once: here, or on the RunConfig field the option sets (cmr-sim2sim's hand-written
    options read theirs from these fields)."""

    policy_paths: tuple[Path, ...] = ()
    contract_path: Path | None = None
    robot: Path | None = None
    # RunConfig's options (None: its default, declared there once)
    episodes: int | None = None
    duration: float | None = None
    resample: float | None = None
    seed: int | None = None
    seeds: int = 1
    vx: tuple[float, float] | None = None  # None: the contract's commands, else CommandRanges' default
    vy: tuple[float, float] | None = None
    yaw: tuple[float, float] | None = None
    terrains: tuple[str, ...] = (RunConfig.terrain,)
    difficulties: tuple[float, ...] = (RunConfig.difficulty,)
    mode: str = RunConfig.mode
    forward_speed: float | None = None
    stand_share: float | None = None
    noise_cases: tuple[str, ...] = ()
    noise_alpha: float | None = None
    noise_on: str = "proprio,percept"
    workers: int = 1
    executor: str = "process"
    ray_address: str | None = None
    metrics_out: Path | None = None
    do_probe: bool = False
    rrd: Path | None = None
    spawn: bool = False
    connect_addr: str | None = None
    web_port: int | None = None
    bind_all: bool = False  # --web listens on every interface (else loopback)
    perturb: tuple[str, ...] = ()  # NAME=VALUE reality-gap axes (sim.perturb)
    sweeps: tuple[str, ...] = ()  # AXIS=v1,v2,...: a campaign over those levels (one axis at a time)
    viewer: bool = False  # episodes in MuJoCo's window, driven from the keys (evaluate.viewer)
    speed: float = 1.0  # with viewer: real time x this
    replay: Path | None = None  # a --viewer run's results file: its driven episodes again, headless
    gamepad: str | None = None  # with viewer: this joystick device (else the first /dev/input/js*, if any)
    motion: Path | None = None  # a mimic policy's clip: a motion CSV (policy.motion_file)
    motion_fps: float | None = None


def with_run_defaults(o: Sim2simOptions) -> Sim2simOptions:
    """`o` with RunConfig's own default for each of its options not given (None)."""
    from cmr_deploy.core.options import options

    d = RunConfig()
    return replace(o, **{f.name: getattr(d, f.name) for f, _ in options(RunConfig) if getattr(o, f.name) is None})
