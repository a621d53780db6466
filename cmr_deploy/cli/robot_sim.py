"""cmr-robot-sim: the project's G1 in MuJoCo behind the robot's DDS wire, to rehearse cmr-deploy (`real.emulator`)."""

from __future__ import annotations

import re
from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors, robot_value
from cmr_deploy.real.emulator import faults as fault_kinds


@command(name="cmr-robot-sim")
@click.option("--interface", default="lo", show_default=True, help="Network interface DDS binds to.")
@click.option("--domain", default=1, show_default=True, type=int, help="DDS domain (simulators: 1; a real G1: 0).")
@click.option("--terrain", default="flat", show_default=True, help="An evaluation terrain (cmr-sim2sim's names).")
@click.option("--difficulty", default=0.5, show_default=True, type=float, help="Terrain difficulty in [0, 1].")
@click.option("--seed", default=0, show_default=True, type=int, help="Terrain seed and fault draws.")
@click.option("--mode-machine", default=5, show_default=True, type=int, help="The mode_machine it reports.")
@click.option(
    "--gantry",
    "band_s",
    default=3.5,
    show_default=True,
    type=float,
    help="s the gantry holds the pelvis after the first command with kp > 0 (0: none).",
)
@click.option(
    "--hang",
    "hang_m",
    default=0.0,
    show_default=True,
    type=float,
    help="> 0: the robot on a rigid stand for good, pelvis this many m above its position in the robot file, feet free "
    "(for cmr-deploy --excite).",
)
@click.option("--duration", default=0.0, show_default=True, type=float, help="s to run (0: until Ctrl-C).")
@click.option(
    "--remote", type=click.Path(path_type=Path), help="Remote script (JSON: t from the first LowCmd, buttons, sticks)."
)
@click.option(
    "--fault",
    "faults",
    multiple=True,
    help=fault_kinds.help_text(),  # the registry's kinds (real.emulator.faults)
)
@click.option(
    "--height-map",
    "height_map",
    default="15x15@0.1",
    show_default=True,
    help="rt/heightmap's grid, ROWSxCOLS@SPACING_M (the policy's contract states its own), or none.",
)
@click.option("--perturb", "perturb", multiple=True, help="cmr-sim2sim's reality-gap axes, NAME=VALUE (repeatable).")
@click.option("--robot", type=click.Path(path_type=Path), callback=robot_value,
              help="G1 MJCF to emulate, or a shipped model by name (default: the model of --mode-machine's variant).")
@click.option("--truth", type=click.Path(path_type=Path), help="Write the true base motion here at the end (JSON).")
@click.option(
    "--motion-control",
    type=click.Choice(["active", "released"]),
    default="active",
    show_default=True,
    help="The robot's own motion control at the start: active (as a G1 starts: it holds the robot and overrides "
    "LowCmd until released through its motion_switcher service) or released (development mode, L2 + R2).",
)
@click.option(
    "--viewer",
    is_flag=True,
    help="The robot in MuJoCo's window, the keyboard as its wireless remote (S start, A, B, Q select; arrows, "
    "comma, period: the sticks) and the gantry on keys (7 lower, 8 raise, 9 let go / take); docs/robot.md.",
)
@click.option("--gamepad", help="With --viewer: the joystick device as the remote (Linux's /dev/input/jsN; default: "
              "the first there, if any): its sticks the remote's, A, B, back = select, start.")  # fmt: skip
@one_line_errors
def main(
    interface,
    domain,
    terrain,
    difficulty,
    seed,
    mode_machine,
    band_s,
    hang_m,
    duration,
    remote,
    faults,
    height_map,
    truth,
    robot,
    perturb,
    motion_control,
    viewer,
    gamepad,
):
    """Emulate a G1 on DDS: LowState at 500 Hz (tick, CRC, mode_machine), LowCmd's PD at every physics step."""
    from cmr_deploy.core import checks
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.real.emulator.faults import Fault
    from cmr_deploy.real.emulator.robot import EmulatorConfig, run
    from cmr_deploy.sim.perturb import Perturbation
    from cmr_deploy.sim.terrain import PAPER_NAMES, TERRAINS

    terrain = PAPER_NAMES.get(terrain, terrain)
    if terrain not in TERRAINS:
        raise CmrError(f"--terrain: unknown terrain '{terrain}' (known: {', '.join(TERRAINS)})")
    checks.number("--difficulty", difficulty, 0.0, 1.0)
    checks.integer("--mode-machine", mode_machine, 0, 255)
    checks.number("--gantry", band_s, 0.0, 3600.0)
    checks.number("--hang", hang_m, 0.0, 2.0)
    checks.number("--duration", duration, 0.0, 7 * 24 * 3600.0)
    grid = None
    if height_map != "none":
        m = re.fullmatch(r"(\d+)x(\d+)@(\d*\.?\d+)", height_map)
        if not m or not (1 <= int(m[1]) <= 201 and 1 <= int(m[2]) <= 201 and 0 < float(m[3]) <= 1):
            raise CmrError(f"--height-map: expected ROWSxCOLS@SPACING (1-201 x 1-201 @ 0-1 m) or none, "
                           f"found {height_map}")  # fmt: skip
        grid = (int(m[1]), int(m[2]), float(m[3]))
    cfg = EmulatorConfig(
        interface=interface,
        domain=domain,
        terrain=terrain,
        difficulty=difficulty,
        seed=seed,
        mode_machine=mode_machine,
        band_s=band_s,
        hang_m=hang_m,
        robot=robot,
        duration=duration,
        remote=str(remote) if remote else None,
        truth=truth,
        perturb=Perturbation.parse(perturb),
        faults=[Fault.parse(f) for f in faults],
        height_map=grid,
        motion_control=motion_control == "active",
        viewer=viewer,
        gamepad=gamepad,
    )
    if gamepad is not None and not viewer:
        raise CmrError("--gamepad plays the remote in the --viewer's window: give --viewer with it")
    run(cfg, echo=lambda s: click.echo(s, err=True))
