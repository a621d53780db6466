"""cmr-robot-sim's configuration (EmulatorConfig): a module of its own, without the simulator, so that the
command's --help reads its options' defaults without loading MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from cmr_deploy.core.options import option
from cmr_deploy.real.emulator.faults import Fault
from cmr_deploy.sim.perturb import Perturbation

MODE_MACHINE = 5  # what a 29-DOF G1 reports (users' reports; 6 on another revision)


@dataclass
class EmulatorConfig:
    interface: str = option("lo", "Network interface DDS binds to.")
    domain: int = option(1, "DDS domain (simulators: 1; a real G1: 0).", lo=0, hi=232)
    terrain: str = option("flat", "An evaluation terrain (cmr-sim2sim's names).")
    difficulty: float = option(0.5, "Terrain difficulty in [0, 1].", lo=0.0, hi=1.0)
    seed: int = option(0, "Terrain seed and fault draws.", lo=0, hi=2**63 - 1)
    mode_machine: int = option(MODE_MACHINE, "The mode_machine it reports.", lo=0, hi=255)
    band_s: float = option(3.5, "s the gantry holds the pelvis after the first command with kp > 0 (0: none).",
                           lo=0.0, hi=3600.0, flag="--gantry")
    hang_m: float = option(0.0, "> 0: the robot on a rigid stand for good, pelvis this many m above its position "
                           "in the robot file, feet free (for cmr-deploy --excite).", lo=0.0, hi=2.0, flag="--hang")
    duration: float = option(0.0, "s to run (0: until Ctrl-C).", lo=0.0, hi=7 * 24 * 3600.0)
    remote: str | None = None  # a JSON script: [{"t": s, "buttons": ["start"], "lx": .., "ly": .., "rx": ..}]
    faults: list[Fault] = field(default_factory=list)
    robot: Path | None = None
    truth: Path | None = None  # write the true base motion here at the end (JSON), for rehearsal metrics
    perturb: Perturbation = Perturbation()  # cmr-sim2sim's reality-gap axes (the model's, latency, IMU bias)
    height_map: tuple[int, int, float] | None = (15, 15, 0.1)  # rt/heightmap's grid: rows, cols, spacing m
    motion_control: bool = False  # the robot's own motion control active at the start (cmr-robot-sim: True)
    viewer: bool = False  # MuJoCo's window (`window`): the keyboard as the remote, the gantry on keys
    gamepad: str | None = None  # with viewer: this joystick device as the remote (else the first found, if any)
