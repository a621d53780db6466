"""cmr-deploy: run an ONNX policy on a G1 over Unitree's DDS (or on cmr-robot-sim), safely (`real.runtime.loop`)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors


@command(name="cmr-deploy")
@click.option("--policy", type=click.Path(path_type=Path), help="ONNX policy (its contract inside).")
@click.option(
    "--excite",
    "excite",
    help="Instead of a policy: the excitation run for cmr-identify, robot hanging on a rigid stand, feet free "
    "(about a minute; GROUPS: all or a comma list of left_leg, right_leg, waist, arms).",
)
@click.option("--contract", type=click.Path(path_type=Path), help="Contract: TOML or a deploy config (as cmr-sim2sim).")
@click.option("--interface", default="lo", show_default=True, help="Network interface to the robot (e.g. eth0).")
@click.option(
    "--domain", default=1, show_default=True, type=int, help="DDS domain: 0 on a real G1, 1 for the emulator."
)
@click.option(
    "--arm",
    is_flag=True,
    help="Run the whole sequence unattended: damping, ramp, hold, policy (for rehearsals and tests).",
)
@click.option("--duration", default=0.0, show_default=True, type=float, help="With --arm: s of policy, then damping.")
@click.option(
    "--commands", type=click.Path(path_type=Path), help="Command script (JSON: t, vx, vy, yaw) instead of sticks."
)
@click.option(
    "--height-map",
    help="Source of a height-map term: topic (rt/heightmap, cmr_deploy::msg::dds_::HeightMap_) or "
    "flat[:PELVIS_HEIGHT_M] (flat ground).",
)
@click.option(
    "--height-map-timeout-ms",
    "map_timeout_ms",
    default=250.0,
    show_default=True,
    type=float,
    help="With --height-map topic: no new map for this long in the policy state: damping.",
)
@click.option("--wait", "wait_s", default=5.0, show_default=True, type=float, help="s to wait for the first LowState.")
@click.option(
    "--ramp", "ramp_s", default=2.0, show_default=True, type=float, help="s from the measured to the default pose."
)
@click.option("--hold", "hold_s", default=1.0, show_default=True, type=float, help="With --arm: s at the default pose.")
@click.option("--watchdog-ms", default=50.0, show_default=True, type=float, help="Stale LowState after this: damping.")
@click.option("--slew", default=50.0, show_default=True, type=float, help="Largest target change, rad/s.")
@click.option(
    "--margin", default=0.05, show_default=True, type=float, help="Targets stay this far inside the ranges, rad."
)
@click.option(
    "--mode-machine",
    type=int,
    help="Accept this mode_machine where the vendor's table of G1 variants has none (as 29 motors, none "
    "locked); a listed variant is always its own.",
)
@click.option(
    "--remote-timeout",
    "remote_timeout_s",
    default=1.0,
    show_default=True,
    type=float,
    help="In the policy, with the remote's sticks as the command: the sticks commanding motion from remote frames "
    "unchanged this long (s) means a remote that lost its link: damping.",
)
@click.option(
    "--release-motion-control",
    is_flag=True,
    help="If the robot's own motion control is active, release it (Unitree's motion_switcher ReleaseMode) "
    "before the first frame: the robot goes limp, so it must hang on its gantry. Without it an active one "
    "is refused.",
)
@click.option(
    "--log",
    type=click.Path(path_type=Path),
    default=Path("cmr-deploy.mcap"),
    show_default=True,
    help="MCAP log of every LowState and LowCmd and each state change.",
)
@one_line_errors
def main(
    policy,
    excite,
    contract,
    interface,
    domain,
    arm,
    duration,
    commands,
    height_map,
    map_timeout_ms,
    wait_s,
    ramp_s,
    hold_s,
    watchdog_ms,
    slew,
    margin,
    mode_machine,
    remote_timeout_s,
    release_motion_control,
    log,
):
    """Drive a G1 with an ONNX policy: waiting -> damping -> ramp -> hold -> policy -> damping, every frame checked."""
    from cmr_deploy.core import checks, smoke
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.real.runtime.config import DeployConfig
    from cmr_deploy.real.runtime.excite import GROUPS
    from cmr_deploy.real.runtime.loop import run

    if (policy is None) == (excite is None):
        raise CmrError("give --policy FILE.onnx (a policy run) or --excite GROUPS (the excitation run), not both")
    groups = None
    if excite is not None:
        groups = tuple(GROUPS) if excite == "all" else tuple(g.strip() for g in excite.split(","))
        bad = [g for g in groups if g not in GROUPS]
        if bad or not groups:
            raise CmrError(
                f"--excite {excite}: unknown group '{bad[0] if bad else ''}' (all, or of {', '.join(GROUPS)})"
            )
        for opt, v in (("--contract", contract), ("--commands", commands), ("--height-map", height_map)):
            if v is not None:
                raise CmrError(f"{opt}: a policy's option, the excitation run (--excite) takes none")

    checks.number("--duration", duration, 0.0, 7 * 24 * 3600.0)
    duration = smoke.cap(duration, smoke.SMOKE_SECONDS, "--duration", lambda m: click.echo(m, err=True))
    checks.number("--wait", wait_s, 0.0, 3600.0, lo_open=True)
    for opt, v, lo, hi in (("--ramp", ramp_s, 0.1, 60.0), ("--hold", hold_s, 0.0, 3600.0),
                           ("--watchdog-ms", watchdog_ms, 4.0, 1000.0), ("--slew", slew, 0.1, 1000.0),
                           ("--height-map-timeout-ms", map_timeout_ms, 20.0, 5000.0), ("--margin", margin, 0.0, 0.5),
                           ("--remote-timeout", remote_timeout_s, 0.1, 10.0)):  # fmt: skip
        checks.number(opt, v, lo, hi)
    checks.output_file("--log", log)
    cfg = DeployConfig(
        policy=policy,
        excite=groups,
        contract=contract,
        interface=interface,
        domain=domain,
        arm=arm,
        duration=duration,
        commands=commands,
        height_map=height_map,
        map_timeout_ms=map_timeout_ms,
        wait_s=wait_s,
        ramp_s=ramp_s,
        hold_s=hold_s,
        watchdog_ms=watchdog_ms,
        slew=slew,
        margin=margin,
        mode_machine=mode_machine,
        remote_timeout_s=remote_timeout_s,
        release_motion_control=release_motion_control,
        log=log,
    )
    out = run(cfg, echo=lambda s: click.echo(s, err=True))
    if excite is not None and not out["completed"]:
        click.echo(f"excitation ended in damping before its end: {out['latched']}", err=True)
        sys.exit(3)
    if arm and duration and not out["completed"]:  # an unattended run that ended in damping early
        click.echo(f"run ended in damping before --duration: {out['latched']}", err=True)
        sys.exit(3)
