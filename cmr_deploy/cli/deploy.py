"""cmr-deploy: run an ONNX policy on a G1 over Unitree's DDS (or on cmr-robot-sim), safely (`real.runtime.session`).

Its numeric and flag options are `DeployConfig`'s fields (`real.runtime.config`: each default, range and
help declared there once); the paths and lists are declared here."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from cmr_deploy.cli.common import command, config_options, motion_file_options, one_line_errors
from cmr_deploy.real.runtime.config import LOG, DeployConfig


@command(name="cmr-deploy")
@click.option("--policy", type=click.Path(path_type=Path), help="ONNX policy (its contract inside).")
@click.option(
    "--excite",
    "excite",
    help="Instead of a policy: the excitation run for cmr-identify, robot hanging on a rigid stand, feet free "
    "(about a minute; GROUPS: all or a comma list of left_leg, right_leg, waist, arms).",
)
@click.option("--contract", type=click.Path(path_type=Path), help="Contract: TOML or a deploy config (as cmr-sim2sim).")
@click.option(
    "--commands", type=click.Path(path_type=Path), help="Command script (JSON: t, vx, vy, yaw) instead of sticks."
)
@click.option(
    "--height-map",
    help="Source of a height-map term: topic (rt/heightmap, cmr_deploy::msg::dds_::HeightMap_) or "
    "flat[:PELVIS_HEIGHT_M] (flat ground).",
)
@click.option(
    "--mode-machine",
    type=int,
    help="Accept this mode_machine where the vendor's table of G1 variants has none (as 29 motors, none "
    "locked); a listed variant is always its own.",
)
@click.option("--cpu", type=int, help="Pin the loop to this CPU (one isolated for it, on the robot's computer).")
@click.option(
    "--log",
    type=click.Path(path_type=Path),
    default=LOG,
    show_default=True,
    help="MCAP log of every LowState and LowCmd, each policy step and each state change.",
)
@motion_file_options
@config_options(DeployConfig)
@one_line_errors
def main(policy, excite, contract, commands, height_map, mode_machine, cpu, log, motion, motion_fps, **given):
    """Drive a G1 with an ONNX policy: waiting -> damping -> ramp -> hold -> policy (a motion clip: -> clip_end)
    -> damping, every frame checked."""
    from cmr_deploy.core import checks, smoke
    from cmr_deploy.core.options import check_ranges
    from cmr_deploy.real.runtime.session import run

    if (policy is None) == (excite is None):
        from cmr_deploy.core.errors import CmrError

        raise CmrError("give --policy FILE.onnx (a policy run) or --excite GROUPS (the excitation run), not both")
    groups = _groups(excite, contract, commands, height_map, motion) if excite is not None else None
    cfg = DeployConfig(policy=policy, excite=groups, contract=contract, commands=commands, height_map=height_map,
                       mode_machine=mode_machine, cpu=cpu, log=log, motion=motion, motion_fps=motion_fps,
                       **{k: v for k, v in given.items() if v is not None})
    check_ranges(cfg)
    cfg.duration = smoke.cap(cfg.duration, smoke.SMOKE_SECONDS, "--duration", lambda m: click.echo(m, err=True))
    checks.output_file("--log", log)
    out = run(cfg, echo=lambda s: click.echo(s, err=True))
    if excite is not None and not out["completed"]:
        click.echo(f"excitation ended in damping before its end: {out['latched']}", err=True)
        sys.exit(3)
    if cfg.arm and (cfg.duration or "clip_frames" in out) and not out["completed"]:  # unattended, damped early
        end = "the clip's end" if "clip_frames" in out else "--duration"
        click.echo(f"run ended in damping before {end}: {out['latched']}", err=True)
        sys.exit(3)


def _groups(excite: str, contract, commands, height_map, motion) -> tuple[str, ...]:
    """--excite's joint groups; a policy's option beside it is refused in one line."""
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.real.runtime.excite import GROUPS

    groups = tuple(GROUPS) if excite == "all" else tuple(g.strip() for g in excite.split(","))
    bad = [g for g in groups if g not in GROUPS]
    if bad or not groups:
        raise CmrError(f"--excite {excite}: unknown group '{bad[0] if bad else ''}' (all, or of {', '.join(GROUPS)})")
    for opt, v in (("--contract", contract), ("--commands", commands), ("--height-map", height_map),
                   ("--motion", motion)):
        if v is not None:
            raise CmrError(f"{opt}: a policy's option, the excitation run (--excite) takes none")
    return groups
