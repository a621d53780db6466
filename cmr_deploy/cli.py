"""Command-line entry points. Bad input ends in one line on stderr and a non-zero exit, never a traceback."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from cmr_deploy.errors import CmrError
from cmr_deploy.metrics import METRICS, UNITS

EXIT_BAD_INPUT = 2


def one_line_errors(fn):
    """Turn CmrError (and a few expected OS errors) into `error: ...` and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except CmrError as e:
            click.echo(f"error: {e}", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)

    return wrapper


def format_summary(result: dict) -> str:
    """A compact table: metric, mean +- std, unit."""
    prov = result["provenance"]
    t, n = prov["terrain"], prov["noise"]
    noise = n["case"] or f"alpha proprio {n['alpha_proprio']:g}, percept {n['alpha_percept']:g}"
    lines = [f"terrain {t['name']} (difficulty {t['difficulty']:g}), noise {noise}, seed {prov['seed']}"]
    lines.append(f"{'metric':<20} {'mean':>12} {'std':>12}  unit")
    for k in METRICS:
        s = result["summary"][k]
        lines.append(f"{k:<20} {s['mean']:>12.4g} {s['std']:>12.4g}  {UNITS[k]}")
    fails = [e for e in result["episodes"] if e["failure"]]
    n = len(result["episodes"])
    lines.append(
        f"{n} episodes, {len(fails)} ended early" + "".join(f"\n  episode {e['index']}: {e['failure']}" for e in fails)
    )
    return "\n".join(lines)


def format_campaign(result: dict) -> str:
    """One line per (policy, terrain, noise): falls and the main metrics."""
    lines = [
        f"{'policy':<22} {'terrain':<16} {'noise':<8} {'falls':>7} {'track_lin':>10} {'power W':>9} {'distance':>9}"
    ]
    for r in result["runs"]:
        s, n = r["summary"], len(r["episodes"])
        falls = int(round(s["fall_rate"]["mean"] * n))
        lines.append(
            f"{r['policy']:<22} {r['terrain']:<16} {r['noise']:<8} {falls:>3}/{n:<3} "
            f"{s['tracking_error_lin']['mean']:>10.3f} {s['joint_power']['mean']:>9.1f} {s['distance']['mean']:>9.2f}"
        )
    return "\n".join(lines)


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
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
    help="Sidecar TOML contract (else read from ONNX metadata).",
)
@click.option(
    "--robot",
    type=click.Path(path_type=Path),
    help="G1 MJCF file (default: the project's robots/g1_mjcf/g1_29dof.xml).",
)
@click.option("--episodes", default=8, show_default=True, type=int, help="Episodes per seed.")
@click.option("--duration", default=20.0, show_default=True, type=float, help="Seconds of simulated time per episode.")
@click.option("--resample", default=4.0, show_default=True, type=float, help="Seconds between command draws.")
@click.option("--seed", default=0, show_default=True, type=int, help="Derives every random stream of the run.")
@click.option("--seeds", default=1, show_default=True, type=int, help="Campaign: seeds seed .. seed + N - 1.")
@click.option("--vx", nargs=2, type=float, default=(-0.5, 1.0), show_default=True, help="Range of vx commands, m/s.")
@click.option("--vy", nargs=2, type=float, default=(-0.3, 0.3), show_default=True, help="Range of vy commands, m/s.")
@click.option(
    "--yaw", nargs=2, type=float, default=(-0.5, 0.5), show_default=True, help="Range of yaw-rate commands, rad/s."
)
@click.option(
    "--terrain",
    "terrains",
    multiple=True,
    default=("flat",),
    show_default=True,
    help="flat, uneven, slope, stairs_up, stairs_down, stepping_stones, balance_beam (or I..VI); repeatable.",
)
@click.option("--difficulty", default=0.5, show_default=True, type=float, help="Terrain difficulty in [0, 1].")
@click.option(
    "--noise-case",
    "noise_cases",
    multiple=True,
    type=click.Choice(["I", "II", "III", "IV", "V"]),
    help="The paper's noise cases; repeatable.",
)
@click.option("--noise-alpha", type=float, help="Custom noise level alpha (with --noise-on).")
@click.option("--noise-on", default="proprio,percept", show_default=True, help="Channels for --noise-alpha.")
@click.option("--workers", default=1, show_default=True, type=int, help="Campaign: processes.")
@click.option("--executor", type=click.Choice(["process", "ray"]), default="process", show_default=True)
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
@one_line_errors
def sim2sim(
    policy_paths,
    contract_path,
    robot,
    episodes,
    duration,
    resample,
    seed,
    seeds,
    vx,
    vy,
    yaw,
    terrains,
    difficulty,
    noise_cases,
    noise_alpha,
    noise_on,
    workers,
    executor,
    metrics_out,
    do_probe,
    rrd,
    spawn,
    connect_addr,
):
    """Drive the G1 in MuJoCo with ONNX policies under random velocity commands and report metrics."""
    from cmr_deploy import contract as contract_mod
    from cmr_deploy.campaign import make_jobs, run_campaign, write_results
    from cmr_deploy.commands import CommandRanges
    from cmr_deploy.env import EnvConfig
    from cmr_deploy.noise import NoiseConfig
    from cmr_deploy.policy import OnnxPolicy
    from cmr_deploy.robot import DEFAULT_ROBOT
    from cmr_deploy.sim2sim import RunConfig, evaluate, stop_on_sigint

    if noise_cases and noise_alpha is not None:
        raise CmrError("give either --noise-case or --noise-alpha, not both")
    if noise_cases:
        noises = [NoiseConfig.from_case(c) for c in noise_cases]
    elif noise_alpha is not None:
        noises = [NoiseConfig.custom(noise_alpha, noise_on)]
    else:
        noises = [NoiseConfig()]
    if seeds < 1:
        raise CmrError(f"--seeds must be >= 1, found {seeds}")
    commands = CommandRanges(vx=tuple(vx), vy=tuple(vy), yaw=tuple(yaw))
    cfgs = [
        RunConfig(
            terrain=t,
            difficulty=difficulty,
            noise=noises[0],
            episodes=episodes,
            duration=duration,
            resample=resample,
            seed=seed,
            commands=commands,
        )
        for t in terrains
    ]
    for c in cfgs:
        c.check()
    contract = contract_mod.load_toml(contract_path) if contract_path else None
    policies = [OnnxPolicy(p, contract) for p in policy_paths]  # validates every file before any physics
    campaign = len(policies) > 1 or len(terrains) > 1 or len(noises) > 1 or seeds > 1 or workers > 1
    if campaign:
        if rrd or spawn or connect_addr is not None:
            raise CmrError("--rrd/--spawn/--connect record one run: give one policy, terrain and noise case")
        jobs = make_jobs(
            policy_paths,
            contract_path,
            robot or DEFAULT_ROBOT,
            [c.terrain for c in cfgs],
            noises,
            range(seed, seed + seeds),
            episodes,
            duration,
            resample,
            difficulty,
            commands,
        )
        result = run_campaign(jobs, workers=workers, executor=executor)
        click.echo(format_campaign(result))
    else:
        cfg = cfgs[0]
        env_cfg = EnvConfig(robot=robot) if robot else EnvConfig()
        recorder = None
        if rrd or spawn or connect_addr is not None:
            from cmr_deploy.record import RerunRecorder

            recorder = RerunRecorder(rrd=rrd, spawn=spawn, connect=connect_addr)
        try:
            with stop_on_sigint():
                if episodes * duration >= 60.0 and sys.stderr.isatty():
                    with click.progressbar(length=episodes, label="episodes", file=sys.stderr) as bar:
                        result = evaluate(policies[0], cfg, env_cfg, progress=bar.update, recorder=recorder)
                else:
                    result = evaluate(policies[0], cfg, env_cfg, recorder=recorder)
        finally:
            if recorder is not None:
                recorder.close()
        for note in result["notes"]:
            click.echo(f"note: {note}", err=True)
        click.echo(format_summary(result))
    if do_probe:
        from dataclasses import replace

        from cmr_deploy.probe import probe

        result["probe"] = []
        for pol, path in zip(policies, policy_paths):
            if not pol.contract.latent_output:
                continue
            for noise in noises:
                p = probe(path, replace(cfgs[0], noise=noise), contract=contract)
                result["probe"].append(p)
                click.echo(
                    f"probe {p['policy']} noise {p['noise']}: contraction factor {p['contraction_factor']:.3f}, "
                    f"Lipschitz ratio {p['lipschitz_ratio']:.3f}, relative deviation {p['relative_deviation']:.3f}"
                )
    if metrics_out:
        csv_path = write_results(metrics_out, result)
        click.echo(f"metrics written to {metrics_out} and {csv_path}")
    if rrd:
        click.echo(f"recording written to {rrd}")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("checkpoint", type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), help="Output ONNX file (default export/<name>.onnx).")
@click.option(
    "--contract",
    "contract_path",
    type=click.Path(path_type=Path),
    help="Contract TOML (needed for rsl_rl checkpoints; overrides a cmr-deploy checkpoint's own).",
)
@click.option("--activation", default="elu", show_default=True, help="Activation of rsl_rl MLPs (not in their files).")
@one_line_errors
def export(checkpoint, out, contract_path, activation):
    """Export a trained checkpoint to ONNX with its contract in metadata, checked for parity."""
    from cmr_deploy import contract as contract_mod

    try:
        from cmr_deploy.export import export_checkpoint
    except ImportError as e:
        raise CmrError(
            f"cmr-export needs torch and onnxscript ({e.name} is missing): pip install 'cmr-deploy[train]'"
        ) from None
    contract = contract_mod.load_toml(contract_path) if contract_path else None
    rep = export_checkpoint(checkpoint, out, contract, activation)
    click.echo(f"{checkpoint} ({rep.kind}) -> {rep.path}")
    for name, errs in rep.parity.items():
        click.echo(f"parity {name:<8} " + "  ".join(f"max|torch-ort| {o} {e:.2e}" for o, e in errs.items()))


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--method", type=click.Choice(["cmr", "him", "lcp", "naive"]), default="cmr", show_default=True)
@click.option(
    "--out", type=click.Path(path_type=Path), help="Checkpoint to write (default checkpoints/<method>_g1_29dof.pt)."
)
@click.option(
    "--teacher", type=click.Path(path_type=Path), help="Teacher ONNX (default ../shared/teachers/ppo_g1_29dof.onnx)."
)
@click.option("--teacher-contract", type=click.Path(path_type=Path), help="Teacher contract TOML.")
@click.option("--iterations", default=3000, show_default=True, type=int)
@click.option("--minutes", default=0.0, show_default=True, type=float, help="Wall-clock budget (0: none).")
@click.option("--envs", default=16, show_default=True, type=int)
@click.option("--workers", default=2, show_default=True, type=int, help="Rollout processes.")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--resume", is_flag=True, help="Continue from <out>.state.pt.")
@click.option("--init", type=click.Path(path_type=Path), help="Start from this checkpoint's weights (fine-tuning).")
@click.option(
    "--alpha-proprio",
    default=0.0,
    show_default=True,
    type=float,
    help="Proprioceptive training noise: each episode draws alpha ~ U(0, this). 0 is the paper's setting.",
)
@click.option(
    "--beta-zero",
    default=0.4,
    show_default=True,
    type=float,
    help="Fraction of iterations where the teacher's action share reaches 0 (0: pure DAgger from the start).",
)
@click.option(
    "--max-difficulty",
    default=0.6,
    show_default=True,
    type=float,
    help="Each environment's terrain difficulty is drawn once from U(0, this).",
)
@click.option(
    "--terrain",
    "terrains",
    multiple=True,
    help="Training terrains, assigned to the environments in turn (repeatable; default flat, uneven).",
)
@click.option("--lr", default=3e-4, show_default=True, type=float, help="Adam learning rate.")
@click.option("--smoke", is_flag=True, help="One short iteration (for tests).")
@one_line_errors
def train(
    method,
    out,
    teacher,
    teacher_contract,
    iterations,
    minutes,
    envs,
    workers,
    seed,
    resume,
    init,
    alpha_proprio,
    beta_zero,
    max_difficulty,
    terrains,
    lr,
    smoke,
):
    """Distill a student (CMR or a baseline) from a teacher ONNX policy by DAgger in the project's MuJoCo env."""
    try:
        from cmr_deploy.distill import TrainConfig, smoke_config
        from cmr_deploy.distill import train as run_training
    except ImportError as e:
        raise CmrError(f"cmr-train needs torch ({e.name} is missing): pip install 'cmr-deploy[train]'") from None
    out = str(out or Path("checkpoints") / f"{method}_g1_29dof.pt")
    if smoke:
        cfg = smoke_config(out, method)
    else:
        if iterations < 1 or envs < 1 or workers < 1 or envs < workers:
            raise CmrError("--iterations, --envs and --workers must be >= 1, and --envs >= --workers")
        if not 0.0 <= max_difficulty <= 1.0:
            raise CmrError(f"--max-difficulty must be in [0, 1], found {max_difficulty}")
        if alpha_proprio < 0 or not 0.0 <= beta_zero <= 1.0:
            raise CmrError(
                f"--alpha-proprio must be >= 0 and --beta-zero in [0, 1], found {alpha_proprio} and {beta_zero}"
            )
        cfg = TrainConfig(
            method=method,
            out=out,
            iterations=iterations,
            minutes=minutes,
            envs=envs,
            workers=workers,
            seed=seed,
            train_alpha_proprio_max=alpha_proprio,
            beta_hold=min(TrainConfig.beta_hold, beta_zero / 8),
            beta_zero=beta_zero,
            max_difficulty=max_difficulty,
            lr=lr,
        )
        if terrains:
            from cmr_deploy.terrain import PAPER_NAMES, TERRAINS

            names = [PAPER_NAMES.get(t, t) for t in terrains]
            bad = [t for t in names if t not in TERRAINS]
            if bad:
                raise CmrError(f"--terrain: unknown terrain '{bad[0]}' (known: {', '.join(TERRAINS)})")
            cfg.terrains = names
        if not lr > 0:
            raise CmrError(f"--lr must be > 0, found {lr}")
    if init:
        cfg.init = str(init)
    if teacher:
        cfg.teacher = str(teacher)
    if teacher_contract:
        cfg.teacher_contract = str(teacher_contract)
    infos = run_training(cfg, resume=resume, echo=lambda s: click.echo(s, err=True))
    click.echo(f"{out}: {infos['iterations']} iterations, {infos['samples']} samples, {infos['wall_s']} s")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("results", type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), default=Path("report"), show_default=True)
@click.option("--tsne-trajectories", default=5, show_default=True, type=int, help="0 skips the t-SNE figure.")
@one_line_errors
def report(results, out, tsne_trajectories):
    """Tables (markdown) and figures (PNG) in the paper's format from a cmr-sim2sim results file."""
    from cmr_deploy.report import report as make_report

    for p in make_report(results, out, tsne_trajectories):
        click.echo(str(p))
