"""cmr-robot-sim: the project's G1 in MuJoCo behind the robot's DDS wire, to rehearse cmr-deploy (`real.emulator`)."""

from __future__ import annotations

import re
from pathlib import Path

import click

from cmr_deploy.cli.common import command, config_options, one_line_errors, robot_value
from cmr_deploy.real.emulator import faults as fault_kinds
from cmr_deploy.real.emulator.config import EmulatorConfig


@command(name="cmr-robot-sim")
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
              "the first there, if any): its sticks the remote's, A, B, back = select, start.")
@config_options(EmulatorConfig)  # --interface, --domain, --terrain, --difficulty, --seed, --mode-machine, ...
@one_line_errors
def main(
    remote,
    faults,
    height_map,
    truth,
    robot,
    perturb,
    motion_control,
    viewer,
    gamepad,
    **given,
):
    """Emulate a G1 on DDS: LowState at 500 Hz (tick, CRC, mode_machine), LowCmd's PD at every physics step."""
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.core.options import check_ranges
    from cmr_deploy.real.emulator.faults import Fault
    from cmr_deploy.real.emulator.robot import run
    from cmr_deploy.sim.perturb import Perturbation
    from cmr_deploy.sim.terrain import PAPER_NAMES, TERRAINS

    given = {k: v for k, v in given.items() if v is not None}  # the rest: EmulatorConfig's defaults
    terrain = given["terrain"] = PAPER_NAMES.get(given.get("terrain", "flat"), given.get("terrain", "flat"))
    if terrain not in TERRAINS:
        raise CmrError(f"--terrain: unknown terrain '{terrain}' (known: {', '.join(TERRAINS)})")
    grid = None
    if height_map != "none":
        m = re.fullmatch(r"(\d+)x(\d+)@(\d*\.?\d+)", height_map)
        if not m or not (1 <= int(m[1]) <= 201 and 1 <= int(m[2]) <= 201 and 0 < float(m[3]) <= 1):
            raise CmrError(f"--height-map: expected ROWSxCOLS@SPACING (1-201 x 1-201 @ 0-1 m) or none, "
                           f"found {height_map}")
        grid = (int(m[1]), int(m[2]), float(m[3]))
    cfg = EmulatorConfig(
        **given,
        robot=robot,
        remote=str(remote) if remote else None,
        truth=truth,
        perturb=Perturbation.parse(perturb),
        faults=[Fault.parse(f) for f in faults],
        height_map=grid,
        motion_control=motion_control == "active",
        viewer=viewer,
        gamepad=gamepad,
    )
    check_ranges(cfg)
    if gamepad is not None and not viewer:
        raise CmrError("--gamepad plays the remote in the --viewer's window: give --viewer with it")
    run(cfg, echo=lambda s: click.echo(s, err=True))
