"""Command-line entry points. Bad input ends in one line on stderr and a non-zero exit, never a traceback."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from cmr_deploy.errors import CmrError, one_line
from cmr_deploy.metrics import METRICS, UNITS

EXIT_BAD_INPUT = 2


class OneLineCommand(click.Command):
    """A click command whose own usage errors (a bad type, a missing value, an unknown option) are
    one line `error: ...` and exit code 2, like every other bad input."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.ClickException as e:
            click.echo(f"error: {one_line(e.format_message())}", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except click.Abort:
            click.echo("interrupted", err=True)
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)


def command(**kw):
    """click.command with one-line usage errors and -h/--help."""
    return click.command(cls=OneLineCommand, context_settings={"help_option_names": ["-h", "--help"]}, **kw)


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


def serve_until_interrupted(url: str) -> None:
    """Keep Rerun's servers (and so the recording) alive after the run, until Ctrl-C (SIGINT)."""
    import signal
    import time

    # Python leaves SIGINT ignored when the process started with it ignored (a background job of a
    # script, some process managers, a test runner): the serving would never end. Ctrl-C ends it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:  # from before the line is printed: a Ctrl-C right after it ends the serving cleanly too
        click.echo(f"run finished; still serving the recording at {url} (Ctrl-C to stop)", err=True)
        sys.stderr.flush()
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        click.echo("stopped serving", err=True)


def format_summary(result: dict) -> str:
    """A compact table: metric, mean +- std, unit."""
    prov = result["provenance"]
    t, n = prov["terrain"], prov["noise"]
    noise = n["case"] or f"alpha proprio {n['alpha_proprio']:g}, percept {n['alpha_percept']:g}"
    lines = [
        f"terrain {t['name']} (difficulty {t['difficulty']:g}), noise {noise}, {prov['commands']} commands, "
        f"seed {prov['seed']}"
    ]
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
        f"{'policy':<22} {'terrain':<16} {'diff':>4} {'noise':<8} {'commands':<8} {'falls':>7} {'track_lin':>10} "
        f"{'power W':>9} {'progress':>9} {'success':>8}"
    ]
    from cmr_deploy.campaign import run_row

    for r in map(run_row, result["runs"]):
        lines.append(
            f"{r['policy']:<22} {r['terrain']:<16} {r['difficulty']:>4.2g} {r['noise']:<8} {r['commands']:<8} "
            f"{r['falls']:>7} {r['tracking_error_lin']:>10.3f} {r['joint_power']:>9.1f} "
            f"{r['progress']:>9.2f} {r['success']:>8.2f}"
        )
    return "\n".join(lines)


@command()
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
@click.option(
    "--difficulty",
    "difficulties",
    multiple=True,
    type=float,
    default=(0.5,),
    show_default=True,
    help="Terrain difficulty in [0, 1]; repeatable (a campaign sweeps them).",
)
@click.option(
    "--commands",
    "mode",
    default="random",
    show_default=True,
    help="random: uniform draws from --vx/--vy/--yaw every --resample s; forward: --forward-speed straight "
    "ahead along the traverse direction with a heading hold.",
)
@click.option("--forward-speed", default=0.5, show_default=True, type=float, help="vx of --commands forward, m/s.")
@click.option(
    "--noise-case",
    "noise_cases",
    multiple=True,
    type=click.Choice(["I", "II", "III", "IV", "V"]),
    help="The paper's noise cases; repeatable.",
)
@click.option("--noise-alpha", type=float, help="Custom noise level alpha (with --noise-on).")
@click.option("--noise-on", default="proprio,percept", show_default=True, help="Channels for --noise-alpha.")
@click.option("--workers", default=1, show_default=True, type=int, help="Campaign: processes (>= 1).")
@click.option("--executor", type=click.Choice(["process", "ray"]), default="process", show_default=True)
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
    difficulties,
    mode,
    forward_speed,
    noise_cases,
    noise_alpha,
    noise_on,
    workers,
    executor,
    ray_address,
    metrics_out,
    do_probe,
    rrd,
    spawn,
    connect_addr,
    web_port,
):
    """Drive the G1 in MuJoCo with ONNX policies under random or forward velocity commands and report metrics."""
    from dataclasses import replace

    from cmr_deploy import checks
    from cmr_deploy import contract as contract_mod
    from cmr_deploy.campaign import make_jobs, run_campaign, write_results
    from cmr_deploy.commands import CommandRanges
    from cmr_deploy.env import EnvConfig
    from cmr_deploy.noise import NoiseConfig
    from cmr_deploy.policy import OnnxPolicy
    from cmr_deploy.sim2sim import RunConfig, evaluate, stop_on_sigint

    # every option is checked before any file is read or any physics runs
    if noise_cases and noise_alpha is not None:
        raise CmrError("give either --noise-case or --noise-alpha, not both")
    if noise_cases:
        noises = [NoiseConfig.from_case(c) for c in noise_cases]
    elif noise_alpha is not None:
        noises = [NoiseConfig.custom(noise_alpha, noise_on)]
    else:
        noises = [NoiseConfig()]
    checks.integer("--seeds", seeds, 1, 10_000)
    checks.integer("--workers", workers, 1, 1024)
    if ray_address is not None and executor != "ray":
        raise CmrError("--ray-address needs --executor ray")
    base = RunConfig(
        episodes=episodes,
        duration=duration,
        resample=resample,
        seed=seed,
        commands=CommandRanges(vx=tuple(vx), vy=tuple(vy), yaw=tuple(yaw)),
        noise=noises[0],
        mode=mode,
        forward_speed=forward_speed,
    )
    cfgs = [replace(base, terrain=t, difficulty=d) for t in terrains for d in difficulties]
    for c in cfgs:
        c.check()
    checks.integer("--seed", seed + seeds - 1, 0, 2**63 - 1)
    checks.output_file("--metrics-out", metrics_out)
    checks.output_file("--rrd", rrd)
    if web_port is not None:
        checks.integer("--web", web_port, 1, 65535)
    if metrics_out and metrics_out.suffix.lower() == ".csv":
        raise CmrError(f"--metrics-out {metrics_out}: give the JSON path; the CSV is written beside it")
    contract = contract_mod.read_toml(contract_path) if contract_path else None  # with the policy's metadata
    policies = [OnnxPolicy(p, contract, contract_source=contract_path and str(contract_path)) for p in policy_paths]
    if robot is not None:  # before any worker or recording starts: the robot file binds every contract
        from cmr_deploy.env import build_model
        from cmr_deploy.terrain import make_terrain

        for pol in policies:
            build_model(pol.contract, robot, make_terrain("flat"))
    campaign = len(policies) > 1 or len(cfgs) > 1 or len(noises) > 1 or seeds > 1 or workers > 1
    campaign = campaign or executor == "ray"
    if campaign:
        if spawn or connect_addr is not None or web_port is not None:
            raise CmrError("--spawn/--connect/--web stream one run: give one policy, terrain and noise case")
        if rrd and executor == "ray":
            raise CmrError("--rrd records a campaign on this machine: use --executor process")
        jobs = make_jobs(
            policy_paths,
            contract_path,
            robot,
            list(dict.fromkeys(c.terrain for c in cfgs)),
            noises,
            range(seed, seed + seeds),
            episodes,
            duration,
            resample,
            list(dict.fromkeys(difficulties)),
            base.commands,
            mode,
            forward_speed,
        )
        with stop_on_sigint():
            if rrd:
                from cmr_deploy.campaign import record_campaign

                result = record_campaign(jobs, rrd, workers=workers, progress=True)
            else:
                result = run_campaign(jobs, workers=workers, executor=executor, ray_address=ray_address, progress=True)
        click.echo(format_campaign(result))
    else:
        from cmr_deploy.progress import bar

        cfg = cfgs[0]
        env_cfg = EnvConfig(robot=robot) if robot else EnvConfig()
        recorder = None
        if rrd or spawn or connect_addr is not None or web_port is not None:
            from cmr_deploy.record import RerunRecorder

            recorder = RerunRecorder(rrd=rrd, spawn=spawn, connect=connect_addr, web=web_port)
            if recorder.web_url:
                click.echo(f"Rerun web viewer: open {recorder.web_url}", err=True)
        try:
            with stop_on_sigint(), bar(episodes, enabled=episodes > 1 and episodes * duration >= 60.0) as pb:
                result = evaluate(policies[0], cfg, env_cfg, progress=pb.update, recorder=recorder)
            for note in result["notes"]:
                click.echo(f"note: {note}", err=True)
            click.echo(format_summary(result))
            if recorder is not None and recorder.web_url:
                recorder.rec.flush()
                serve_until_interrupted(recorder.web_url)
        finally:
            if recorder is not None:
                recorder.close()
    if do_probe:
        from cmr_deploy.probe import impulse, probe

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
                q = impulse(path, replace(cfgs[0], noise=noise), contract=contract)
                result["probe"].append(q)
                click.echo(
                    f"impulse {q['policy']} noise {q['noise']}: per-step decay {q['decay_factor']:.3f} over the "
                    f"{q['history']}-frame history, area {q['area']:.2f} steps ({q['episodes_used']} episodes)"
                )
    if metrics_out:
        csv_path = write_results(metrics_out, result)
        click.echo(f"metrics written to {metrics_out} and {csv_path}")
    if rrd:
        click.echo(f"recording written to {rrd}")


@command()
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
    from cmr_deploy import checks

    checks.output_file("-o", out)
    if out is not None and out.suffix.lower() != ".onnx":
        raise CmrError(f"-o {out}: expected a .onnx file name")
    contract = contract_mod.load_toml(contract_path) if contract_path else None
    rep = export_checkpoint(checkpoint, out, contract, activation)
    click.echo(f"{checkpoint} ({rep.kind}) -> {rep.path}")
    for name, errs in rep.parity.items():
        click.echo(
            f"parity {name:<8} " + "  ".join(f"max|torch-ort|/max(1,|torch|) {o} {e:.2e}" for o, e in errs.items())
        )


@command()
@click.option(
    "--algo",
    type=click.Choice(["dagger", "ppo"]),
    default="dagger",
    show_default=True,
    help="dagger: distil a student (--method); ppo: fine-tune the teacher with the height map.",
)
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
@click.option("--envs", default=64, show_default=True, type=int)
@click.option(
    "--workers",
    type=int,
    help="Rollout processes (default: 1 for DAgger, beside the learner's own environments; 2 for PPO).",
)
@click.option(
    "--learner-envs",
    default=32,
    show_default=True,
    type=int,
    help="DAgger: environments the learner's process steps itself between its updates (of --envs).",
)
@click.option("--group", default=16, show_default=True, type=int, help="Environments batched on one terrain.")
@click.option("--steps", default=8, show_default=True, type=int, help="Rollout steps per environment per iteration.")
@click.option("--updates", default=4, show_default=True, type=int, help="Minibatch updates per iteration.")
@click.option(
    "--keep-up/--no-keep-up",
    default=False,
    show_default=True,
    help="DAgger: stop an iteration's updates early (after one, at most --updates) when another would make the "
    "workers wait (the sample reuse follows the machine; timing-dependent; the count is in the progress lines).",
)
@click.option("--batch", default=512, show_default=True, type=int, help="Minibatch size.")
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
    help="Training terrains, each on an equal share of the environment groups (repeatable; default flat, uneven).",
)
@click.option("--lr", default=3e-4, show_default=True, type=float, help="Adam learning rate.")
@click.option("--gp-weight", default=1e-6, show_default=True, type=float, help="LCP: gradient-penalty weight.")
@click.option(
    "--recipe", default="", help="Name of the training recipe this run is a stage of (kept in the checkpoint)."
)
@click.option(
    "--precision",
    type=click.Choice(["auto", "bf16", "fp32"]),
    default="auto",
    show_default=True,
    help="DAgger learner arithmetic: bf16 autocast (fp32 weights and optimizer), fp32, or auto (bf16 where the "
    "CPU has native bf16: AVX512-BF16 or AMX).",
)
@click.option(
    "--compile",
    "compile_",
    type=click.Choice(["auto", "on", "off"]),
    default="auto",
    show_default=True,
    help="DAgger learner's loss graph through torch.compile (needs a C++ compiler; auto: where one is found; "
    "never for LCP).",
)
@click.option("--smoke", is_flag=True, help="One short iteration (for tests).")
@one_line_errors
def train(
    algo,
    method,
    out,
    teacher,
    teacher_contract,
    iterations,
    minutes,
    envs,
    workers,
    learner_envs,
    group,
    steps,
    updates,
    keep_up,
    batch,
    seed,
    resume,
    init,
    alpha_proprio,
    beta_zero,
    max_difficulty,
    terrains,
    lr,
    gp_weight,
    recipe,
    precision,
    compile_,
    smoke,
):
    """Distill a student (CMR or a baseline) from a teacher ONNX policy by DAgger in the project's MuJoCo env."""
    try:
        from cmr_deploy.distill import TrainConfig, smoke_config
        from cmr_deploy.distill import train as run_training
    except ImportError as e:
        raise CmrError(f"cmr-train needs torch ({e.name} is missing): pip install 'cmr-deploy[train]'") from None
    from cmr_deploy import checks

    if algo == "ppo":
        workers = 2 if workers is None else workers
        return _train_ppo(
            out, teacher, teacher_contract, iterations, minutes, envs, workers, seed, resume, smoke, alpha_proprio
        )
    out = str(out or Path("checkpoints") / f"{method}_g1_29dof.pt")
    checks.output_file("--out", Path(out))
    workers = TrainConfig.workers if workers is None else workers
    if smoke:
        cfg = smoke_config(out, method)
    else:
        _check_budget(iterations, minutes, envs, workers, seed)
        checks.integer("--group", group, 1, 4096)
        checks.integer("--learner-envs", learner_envs, 0, 4096)
        checks.integer("--steps", steps, 2, 10_000)
        checks.integer("--updates", updates, 1, 10_000)
        checks.integer("--batch", batch, 2, 1_000_000)
        checks.number("--max-difficulty", max_difficulty, 0.0, 1.0)
        checks.number("--alpha-proprio", alpha_proprio, 0.0, 10.0)
        checks.number("--beta-zero", beta_zero, 0.0, 1.0)
        checks.number("--lr", lr, 0.0, 1.0, lo_open=True)
        checks.number("--gp-weight", gp_weight, 0.0, 100.0)
        cfg = TrainConfig(
            method=method,
            out=out,
            iterations=iterations,
            minutes=minutes,
            envs=envs,
            workers=workers,
            learner_envs=learner_envs,
            group=group,
            steps=steps,
            updates=updates,
            keep_up=keep_up,
            batch=batch,
            seed=seed,
            train_alpha_proprio_max=alpha_proprio,
            beta_hold=min(TrainConfig.beta_hold, beta_zero / 8),
            beta_zero=beta_zero,
            max_difficulty=max_difficulty,
            lr=lr,
            gp_weight=gp_weight,
            precision=precision,
            compile=compile_,
        )
        if terrains:
            from cmr_deploy.terrain import PAPER_NAMES, TERRAINS

            names = [PAPER_NAMES.get(t, t) for t in terrains]
            bad = [t for t in names if t not in TERRAINS]
            if bad:
                raise CmrError(f"--terrain: unknown terrain '{bad[0]}' (known: {', '.join(TERRAINS)})")
            cfg.terrains = names
    if init:
        cfg.init = str(init)
    cfg.recipe = recipe
    _run_training(run_training, cfg, teacher, teacher_contract, resume)


def _run_training(run, cfg, teacher, teacher_contract, resume) -> None:
    """Either algorithm: the teacher overrides, the run, its one-line summary."""
    if teacher:
        cfg.teacher = str(teacher)
    if teacher_contract:
        cfg.teacher_contract = str(teacher_contract)
    infos = run(cfg, resume=resume, echo=lambda s: click.echo(s, err=True))
    click.echo(f"{cfg.out}: {infos['iterations']} iterations, {infos['samples']} samples, {infos['wall_s']} s")


def _check_budget(iterations, minutes, envs, workers, seed) -> None:
    """cmr-train's options common to both algorithms, each in range (one-line errors)."""
    from cmr_deploy import checks

    checks.integer("--iterations", iterations, 1, 10_000_000)
    checks.number("--minutes", minutes, 0.0, 7 * 24 * 60.0)
    checks.integer("--envs", envs, 1, 4096)
    checks.integer("--workers", workers, 1, 256)
    checks.integer("--seed", seed, 0, 2**63 - 1)
    if envs < workers:
        raise CmrError(f"--envs must be >= --workers, found {envs} < {workers}")


def _train_ppo(
    out, teacher, teacher_contract, iterations, minutes, envs, workers, seed, resume, smoke, alpha_proprio
) -> None:
    """cmr-train --algo ppo: the perceptive teacher (cmr_deploy/finetune.py)."""
    from cmr_deploy import checks
    from cmr_deploy.finetune import FinetuneConfig, finetune

    out = str(out or Path("checkpoints") / "teacher_perceptive_g1_29dof.pt")
    checks.output_file("--out", Path(out))
    if smoke:  # two iterations of the critic alone: the actor stays the teacher
        cfg = FinetuneConfig(out=out, iterations=2, envs=2, workers=1, group=2, steps=4, epochs=1, minibatches=1,
                             critic_warmup=2, log_every=1, save_every=0, terrains=["stairs_up"])  # fmt: skip
    else:
        _check_budget(iterations, minutes, envs, workers, seed)
        checks.number("--alpha-proprio", alpha_proprio, 0.0, 10.0)
        cfg = FinetuneConfig(
            out=out, iterations=iterations, minutes=minutes, envs=envs, workers=workers, seed=seed,
            alpha_proprio_max=alpha_proprio,
        )  # fmt: skip
    _run_training(finetune, cfg, teacher, teacher_contract, resume)


@command()
@click.argument("results", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), default=Path("report"), show_default=True)
@click.option("--tsne-trajectories", default=5, show_default=True, type=int, help="0 skips the t-SNE figure.")
@one_line_errors
def report(results, out, tsne_trajectories):
    """Tables (markdown) and figures (PNG) in the paper's format from cmr-sim2sim results files (merged)."""
    from cmr_deploy import checks
    from cmr_deploy.report import report as make_report

    checks.integer("--tsne-trajectories", tsne_trajectories, 0, 100)

    for p in make_report(results, out, tsne_trajectories):
        click.echo(str(p))
