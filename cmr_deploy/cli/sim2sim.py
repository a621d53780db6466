"""cmr-sim2sim: drive the G1 in MuJoCo with ONNX policies and report metrics (`study.sim2sim_run`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, config_options, motion_file_options, one_line_errors, robot_value
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.commands import CommandRanges
from cmr_deploy.study.sim2sim_options import Sim2simOptions


def _range_help(what: str, unit: str, default: tuple[float, float]) -> str:
    """--vx/--vy/--yaw's help, naming CommandRanges' default (the hand-written options' defaults are
    Sim2simOptions' fields: each declared once, there or on RunConfig)."""
    return f"Range of {what} commands, {unit} [the contract's commands, else {default[0]} {default[1]}]."


@command(name="cmr-sim2sim")
@click.option(
    "--policy",
    "policy_paths",
    required=True,
    multiple=True,
    type=click.Path(path_type=Path),
    help="ONNX policy file (repeat for a campaign).",
)
@click.option(
    "--contract",
    "contract_path",
    type=click.Path(path_type=Path),
    help="Contract: a TOML contract, a unitree_rl_lab deploy.yaml or a unitree_rl_gym config (else the ONNX "
    "metadata; given, it completes or replaces it).",
)
@click.option(
    "--robot",
    type=click.Path(path_type=Path),
    callback=robot_value,
    help="G1 MJCF file, or a shipped model by name: g1_29dof (the default), g1_23dof, g1_29dof_lock_waist "
    "(the variants' models, docs/robot.md).",
)
@click.option(
    "--seeds", default=Sim2simOptions.seeds, show_default=True, type=int, help="Campaign: seeds seed .. seed + N - 1."
)
@click.option("--vx", nargs=2, type=float, help=_range_help("vx", "m/s", CommandRanges.vx))
@click.option("--vy", nargs=2, type=float, help=_range_help("vy", "m/s", CommandRanges.vy))
@click.option("--yaw", nargs=2, type=float, help=_range_help("yaw-rate", "rad/s", CommandRanges.yaw))
@click.option(
    "--terrain",
    "terrains",
    multiple=True,
    default=Sim2simOptions.terrains,
    show_default=True,
    help="flat, uneven, slope, stairs_up, stairs_down, stepping_stones, balance_beam (or I..VI); repeatable.",
)
@click.option(
    "--difficulty",
    "difficulties",
    multiple=True,
    type=float,
    default=Sim2simOptions.difficulties,
    show_default=True,
    help="Terrain difficulty in [0, 1]; repeatable (a campaign sweeps them).",
)
@click.option(
    "--commands",
    "mode",
    default=Sim2simOptions.mode,
    show_default=True,
    help="random: uniform draws from --vx/--vy/--yaw every --resample s; forward: --forward-speed straight "
    "ahead along the traverse direction with a heading hold; stand: zero throughout; stop: the fastest --vx "
    "for the first half, then zero; turn: yaw only, the highest --yaw rate, then the lowest; steps: zero and a "
    "uniform draw in turn every --resample s.",
)
@click.option(
    "--noise-case",
    "noise_cases",
    multiple=True,
    type=click.Choice(["I", "II", "III", "IV", "V"]),
    help="The paper's noise cases; repeatable.",
)
@click.option("--noise-alpha", type=float, help="Custom noise level alpha (with --noise-on).")
@click.option("--noise-on", default=Sim2simOptions.noise_on, show_default=True, help="Channels for --noise-alpha.")
@click.option(
    "--workers", default=Sim2simOptions.workers, show_default=True, type=int, help="Campaign: processes (>= 1)."
)
@click.option(
    "--executor", type=click.Choice(["process", "ray"]), default=Sim2simOptions.executor, show_default=True
)
@click.option("--ray-address", help="With --executor ray: join this Ray cluster (e.g. auto, or HOST:6379).")
@click.option(
    "--metrics-out",
    type=click.Path(path_type=Path),
    help="Write results as JSON, and one row per episode as CSV beside it.",
)
@click.option(
    "--probe",
    "do_probe",
    is_flag=True,
    help="Also run the contraction probe for policies with a latent, per noise case.",
)
@click.option("--rrd", type=click.Path(path_type=Path), help="Write a Rerun recording (.rrd).")
@click.option("--spawn", is_flag=True, help="Open a Rerun viewer and stream to it.")
@click.option(
    "--connect",
    "connect_addr",
    is_flag=False,
    flag_value="",
    default=None,
    help="Stream to a running Rerun viewer [at ADDR, default its local gRPC address].",
)
@click.option(
    "--web",
    "web_port",
    is_flag=False,
    flag_value=9090,
    default=None,
    type=int,
    help="Serve Rerun's web viewer on this port [9090] and stream the run to it live; keeps serving "
    "after the run until Ctrl-C.",
)
@click.option(
    "--viewer",
    is_flag=True,
    help="Drive the policy yourself in MuJoCo's window, in real time: the keys set the command (Up/Down vx, "
    "Left/Right yaw rate, comma/period vy, Space zero; clamped to the command ranges), K pushes, P pauses, N "
    "steps, Backspace starts the next episode; --metrics-out records the commands given (docs/sim2sim.md).",
)
@click.option(
    "--speed", default=Sim2simOptions.speed, show_default=True, type=float, help="With --viewer: real time x this."
)
@click.option(
    "--gamepad",
    help="With --viewer: the joystick device to drive with (Linux's /dev/input/jsN; default: the first there, "
    "if any): left stick vx and vy, right stick yaw rate, as the G1 remote.",
)
@click.option(
    "--replay",
    type=click.Path(path_type=Path),
    help="A --viewer run's results file: its driven episodes again without a window, the same commands and "
    "key pushes at the same steps (give the run's other options as they were).",
)
@click.option(
    "--perturb",
    "perturb",
    multiple=True,
    help="A reality-gap axis NAME=VALUE, repeatable: action_latency_ms, obs_delay_ms, kp_scale, kd_scale, "
    "effort_scale, damping_scale, frictionloss_scale, armature_scale, joint_damping, joint_frictionloss, "
    "foot_friction, added_mass_kg, com_offset_{x,y,z}_m, gyro_bias_rad_s, orientation_bias_rad, push_mps, "
    "push_interval_s, locked_hold_scale (docs/noise_and_metrics.md).",
)
@click.option(
    "--sweep",
    "sweeps",
    multiple=True,
    help="AXIS=v1,v2,...: a campaign over those levels of a --perturb axis, one axis at a time (repeatable).",
)
@click.option(
    "--bind-all",
    is_flag=True,
    help="With --web: listen on every network interface (default: loopback only; see docs for an SSH tunnel).",
)
@motion_file_options
@config_options(RunConfig)  # --episodes, --duration, --resample, --seed, --stand-share, --forward-speed
@one_line_errors
def main(**options) -> None:
    """Drive the G1 in MuJoCo with ONNX policies under random or forward velocity commands and report metrics."""
    from cmr_deploy.study.sim2sim_run import run_sim2sim

    run_sim2sim(Sim2simOptions(**options), echo=click.echo)
