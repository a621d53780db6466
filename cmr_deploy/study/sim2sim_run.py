"""What `cmr-sim2sim` does with its options: one run (optionally recorded or streamed to Rerun), or a
campaign (several policies, terrains, difficulties, noise cases or seeds, on processes or Ray), the
contraction probe, and the results files. The CLI face only parses into `Sim2simOptions`."""

from __future__ import annotations

import sys
from dataclasses import replace

from cmr_deploy.core import checks, smoke
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks.source import read_contract_file
from cmr_deploy.evaluate.episodes import evaluate, stop_on_sigint
from cmr_deploy.evaluate.metrics import METRICS, UNITS
from cmr_deploy.evaluate.results import run_row, write_results
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.commands import CommandRanges, ranges_for
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation, sweep_levels
from cmr_deploy.study.campaign import make_jobs, run_campaign
from cmr_deploy.study.sim2sim_options import Sim2simOptions, with_run_defaults


def _echo(message: str, err: bool = False) -> None:
    print(message, file=sys.stderr if err else sys.stdout, flush=True)


def _check_outputs(o: Sim2simOptions) -> None:
    """The files and servers a run writes to: writable, one of each, --web's port in range."""
    checks.output_file("--metrics-out", o.metrics_out)
    checks.output_file("--rrd", o.rrd)
    if o.web_port is not None:
        checks.integer("--web", o.web_port, 1, 65535)
    elif o.bind_all:
        raise CmrError("--bind-all opens --web's servers to the network: give --web PORT with it")
    if o.metrics_out and o.metrics_out.suffix.lower() == ".csv":
        raise CmrError(f"--metrics-out {o.metrics_out}: give the JSON path; the CSV is written beside it")


def run_sim2sim(o: Sim2simOptions, echo=_echo) -> dict:
    """Check every option before any file is read or any physics runs, then run, print and write;
    returns the result. `echo(message, err=False)` prints (click.echo's signature)."""
    from cmr_deploy.evaluate.provenance import unpinned

    clip_seconds = o.duration  # a motion clip plays whole unless --duration is given
    o = with_run_defaults(o)
    for line in unpinned():  # the verdict depends on these: say so before it is given
        echo(f"warning: {line}: episodes differ from those the shipped baselines were measured on", err=True)
    if smoke.active():
        import dataclasses

        note = lambda m: echo(m, err=True)  # noqa: E731
        o = dataclasses.replace(o, episodes=smoke.cap(o.episodes, smoke.SMOKE_EPISODES, "--episodes", note),
                                duration=smoke.cap(o.duration, smoke.SMOKE_SECONDS, "--duration", note))
    noises = NoiseConfig.from_options(o.noise_cases, o.noise_alpha, o.noise_on)
    checks.integer("--seeds", o.seeds, 1, 10_000)
    checks.integer("--workers", o.workers, 1, 1024)
    checks.number("--speed", o.speed, 0.1, 10.0)  # the window's real time x this, a walker's or a clip's
    if o.ray_address is not None and o.executor != "ray":
        raise CmrError("--ray-address needs --executor ray")
    base = RunConfig(
        episodes=o.episodes,
        duration=o.duration,
        resample=o.resample,
        seed=o.seed,
        commands=ranges_for({"vx": o.vx, "vy": o.vy, "yaw": o.yaw}, []),  # the options alone, checked now
        noise=noises[0],
        mode=o.mode,
        forward_speed=o.forward_speed,
        stand_share=o.stand_share,
        perturb=Perturbation.parse(o.perturb),
    )
    cfgs = [replace(base, terrain=t, difficulty=d) for t in o.terrains for d in o.difficulties]
    for c in cfgs:
        c.check()
    checks.integer("--seed", o.seed + o.seeds - 1, 0, 2**63 - 1)
    _check_outputs(o)
    contract = read_contract_file(o.contract_path) if o.contract_path else None  # with the policy's metadata
    policies = [
        OnnxPolicy(p, contract, contract_source=o.contract_path and str(o.contract_path)) for p in o.policy_paths
    ]
    if any(p.contract.motion for p in policies):
        from cmr_deploy.study.motion_run import run_clip

        return run_clip(o, policies, clip_seconds, cfgs[0], echo)
    if o.motion is not None:
        raise CmrError(f"--motion {o.motion}: {policies[0].path.name} is not a motion-tracking policy")
    if o.do_probe:  # before any episode runs: a noise that perturbs nothing a policy observes measures nothing
        _check_probe(policies, noises)
    commands = ranges_for({"vx": o.vx, "vy": o.vy, "yaw": o.yaw}, [p.contract for p in policies])
    base = replace(base, commands=commands)
    cfgs = [replace(c, commands=commands) for c in cfgs]
    if o.robot is not None:  # before any worker or recording starts: the robot file binds every contract
        from cmr_deploy.sim.env import build_model
        from cmr_deploy.sim.terrain import make_terrain

        for pol in policies:
            build_model(pol.contract, o.robot, make_terrain("flat"))
    levels = sweep_levels(base.perturb, o.sweeps)
    campaign = len(policies) > 1 or len(cfgs) > 1 or len(noises) > 1 or o.seeds > 1 or o.workers > 1 or o.sweeps
    campaign = campaign or o.executor == "ray"
    if o.viewer or o.replay or o.mode == "driven" or o.gamepad is not None:
        result = _driven_run(o, policies[0], cfgs[0], campaign, echo)
    elif campaign:
        result = _campaign(o, cfgs, noises, base.commands, echo, levels)
    else:
        result = _one_run(o, policies[0], cfgs[0], echo)
    if o.do_probe:
        _probe(o, policies, cfgs[0], noises, contract, result, echo)
    if o.metrics_out:
        csv_path = write_results(o.metrics_out, result)
        echo(f"metrics written to {o.metrics_out} and {csv_path}")
    if o.rrd:
        echo(f"recording written to {o.rrd}")
    return result


def _check_probe(policies: list[OnnxPolicy], noises: list[NoiseConfig]) -> None:
    """--probe's noise cases each perturb what every policy with a latent observes (`probe.check_noise`)."""
    from cmr_deploy.study.probe import check_noise

    for pol in policies:
        for n in noises if pol.contract.latent_output else ():
            check_noise(n, pol.contract, pol.path.stem)


def _campaign(
    o: Sim2simOptions,
    cfgs: list[RunConfig],
    noises: list[NoiseConfig],
    commands: CommandRanges,
    echo,
    levels: list[Perturbation],
) -> dict:
    """Several policies, terrains, difficulties, noise cases or seeds: jobs on processes or Ray, or recorded."""
    if o.spawn or o.connect_addr is not None or o.web_port is not None:
        raise CmrError("--spawn/--connect/--web stream one run: give one policy, terrain and noise case")
    if o.rrd and o.executor == "ray":
        raise CmrError("--rrd records a campaign on this machine: use --executor process")
    jobs = make_jobs(
        o.policy_paths,
        o.contract_path,
        o.robot,
        list(dict.fromkeys(c.terrain for c in cfgs)),
        noises,
        range(o.seed, o.seed + o.seeds),
        o.episodes,
        o.duration,
        o.resample,
        list(dict.fromkeys(o.difficulties)),
        commands,
        o.mode,
        o.forward_speed,
        tuple(levels),
        o.stand_share,
    )
    with stop_on_sigint():
        if o.rrd:
            from cmr_deploy.study.campaign import record_campaign

            result = record_campaign(jobs, o.rrd, workers=o.workers, progress=True)
        else:
            result = run_campaign(
                jobs, workers=o.workers, executor=o.executor, ray_address=o.ray_address, progress=True
            )
    echo(format_campaign(result))
    return result


def _recorder(o: Sim2simOptions, echo):
    """The run's Rerun recorder (--rrd, --spawn, --connect, --web), or None."""
    if not (o.rrd or o.spawn or o.connect_addr is not None or o.web_port is not None):
        return None
    from cmr_deploy.evaluate.record import RerunRecorder

    bind = "0.0.0.0" if o.bind_all else "127.0.0.1"
    recorder = RerunRecorder(rrd=o.rrd, spawn=o.spawn, connect=o.connect_addr, web=o.web_port, bind=bind)
    if recorder.web_url:
        echo(f"Rerun web viewer: open {recorder.web_url}", err=True)
    return recorder


def _driven_run(o: Sim2simOptions, policy: OnnxPolicy, cfg: RunConfig, campaign: bool, echo) -> dict:
    """--viewer (a person drives episodes in MuJoCo's window) or --replay (what they did, again)."""
    from cmr_deploy.core.fileio import read_json
    from cmr_deploy.evaluate.drive import read_driven, replay

    if o.gamepad is not None and not o.viewer:
        raise CmrError("--gamepad drives the --viewer's episodes: give --viewer with it")
    if o.viewer == bool(o.replay):
        raise CmrError("--commands driven comes from --viewer (the keys) or --replay FILE (what they did): give one")
    if campaign or o.do_probe:
        raise CmrError("--viewer and --replay drive one policy on one terrain, noise case and seed (no campaign, "
                       "no --probe)")
    if o.mode not in ("random", "driven"):
        raise CmrError(f"--commands {o.mode}: with --viewer or --replay the commands are a person's")
    cfg = replace(cfg, mode="driven")
    env_cfg = EnvConfig(robot=o.robot) if o.robot else EnvConfig()
    runs = read_driven(read_json(o.replay, "--replay"), f"--replay {o.replay}") if o.replay else None
    recorder = _recorder(o, echo)
    try:
        if runs is not None:
            result = replay(policy, replace(cfg, episodes=len(runs)), env_cfg, runs, recorder)
        else:
            from cmr_deploy.evaluate.viewer import drive

            result = drive(policy, cfg, env_cfg, recorder, o.speed, echo=lambda m: echo(m, err=True), gamepad=o.gamepad)
        echo(format_summary(result))
    finally:
        if recorder is not None:
            recorder.close()
    return result


def _one_run(o: Sim2simOptions, policy: OnnxPolicy, cfg: RunConfig, echo) -> dict:
    """One policy on one terrain and noise case, optionally recorded or streamed to Rerun."""
    from cmr_deploy.core.progress import bar

    env_cfg = EnvConfig(robot=o.robot) if o.robot else EnvConfig()
    recorder = _recorder(o, echo)
    try:
        with stop_on_sigint(), bar(o.episodes, enabled=o.episodes > 1 and o.episodes * o.duration >= 60.0) as pb:
            result = evaluate(policy, cfg, env_cfg, progress=pb.update, recorder=recorder)
        for note in result["notes"]:
            echo(f"note: {note}", err=True)
        echo(format_summary(result))
        if recorder is not None and recorder.web_url:
            recorder.rec.flush()
            serve_until_interrupted(recorder.web_url, echo)
    finally:
        if recorder is not None:
            recorder.close()
    return result


def _probe(
    o: Sim2simOptions,
    policies: list[OnnxPolicy],
    cfg: RunConfig,
    noises: list[NoiseConfig],
    contract,
    result: dict,
    echo,
) -> None:
    """The contraction probe and the impulse response of each policy with a latent, per noise case
    (appended to result["probe"])."""
    from cmr_deploy.study.probe import impulse, probe

    result["probe"] = []
    for pol, path in zip(policies, o.policy_paths):
        if not pol.contract.latent_output:
            continue
        for noise in noises:
            p = probe(path, replace(cfg, noise=noise), contract=contract)
            result["probe"].append(p)
            echo(
                f"probe {p['policy']} noise {p['noise']}: contraction factor {_num(p, 'contraction_factor')}, "
                f"Lipschitz ratio {_num(p, 'lipschitz_ratio')}, relative deviation {_num(p, 'relative_deviation')}"
            )
            q = impulse(path, replace(cfg, noise=noise), contract=contract)
            result["probe"].append(q)
            echo(
                f"impulse {q['policy']} noise {q['noise']}: per-step decay {_num(q, 'decay_factor')} over the "
                f"{q['history']}-frame history, area {_num(q, 'area', '.2f')} steps ({q['episodes_used']} episodes)"
            )


def _num(p: dict, key: str, spec: str = ".3f") -> str:
    """A probe's figure, or why it has none (its "<key>_null_reason")."""
    from cmr_deploy.core.fileio import NULL_REASON

    return format(p[key], spec) if p[key] is not None else f"none ({p[key + NULL_REASON]})"


def serve_until_interrupted(url: str, echo) -> None:
    """Keep Rerun's servers (and so the recording) alive after the run, until Ctrl-C (SIGINT)."""
    import signal
    import time

    # Python leaves SIGINT ignored when the process started with it ignored (a background job of a
    # script, some process managers, a test runner): the serving would never end. Ctrl-C ends it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:  # from before the line is printed: a Ctrl-C right after it ends the serving cleanly too
        echo(f"run finished; still serving the recording at {url} (Ctrl-C to stop)", err=True)
        sys.stderr.flush()
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        echo("stopped serving", err=True)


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
        f"{'power W':>9} {'progress':>9} {'success':>8}  perturb"
    ]
    for r in map(run_row, result["runs"]):
        lines.append(
            f"{r['policy']:<22} {r['terrain']:<16} {r['difficulty']:>4.2g} {r['noise']:<8} {r['commands']:<8} "
            f"{r['falls']:>7} {r['tracking_error_lin']:>10.3f} {r['joint_power']:>9.1f} "
            f"{r['progress']:>9.2f} {r['success']:>8.2f}  {r['perturb']}"
        )
    return "\n".join(lines)
