"""cmr-identify: a robot's reality gap fitted from an excitation log (`real.identification.identify`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors
from cmr_deploy.evaluate.run_config import RunConfig  # --policy's episodes: cmr-sim2sim's defaults (declared there)


@command(name="cmr-identify")
@click.argument("log", type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), help="Output folder for the fit (must not exist).")
@click.option("--rrd", type=click.Path(path_type=Path), help="Also (or only) the log as a Rerun recording (.rrd).")
@click.option("--robot", type=click.Path(path_type=Path), help="The G1 MJCF to fit (default: the project's G1).")
@click.option("--mode-machine", type=int, help="Accept this mode_machine besides the known G1 29-DOF ones.")
@click.option(
    "--envelope",
    "envelopes",
    multiple=True,
    type=click.Path(path_type=Path),
    help="cmr-sim2sim --sweep results: place each identified value on each policy's margin (repeatable).",
)
@click.option(
    "--policy", type=click.Path(path_type=Path), help="Also run this policy on the nominal and the identified model."
)
@click.option("--contract", type=click.Path(path_type=Path), help="--policy's contract (as cmr-sim2sim).")
@click.option(
    "--episodes", default=RunConfig.episodes, show_default=True, type=int, help="--policy: paired episodes per model."
)
@click.option("--no-report", is_flag=True, help="Skip the figures and report.html (identified.json and the MJCF only).")
@one_line_errors
def main(log, out, rrd, robot, mode_machine, envelopes, policy, contract, episodes, no_report):
    """Fit latency, delivered gains, joint damping, friction loss, armature and the IMU's bias from a
    `cmr-deploy --excite` log; write identified.json, identified.xml, perturb.txt and report.html to OUT.
    From a policy run's log: latency and gains only, from the motors' torque estimate. --rrd: any
    cmr-deploy log as a Rerun recording."""
    import time

    from cmr_deploy.core import checks
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.core.portable import portable_path
    from cmr_deploy.real.identification import identify_out
    from cmr_deploy.real.log import logread
    from cmr_deploy.sim.mjcf import DEFAULT_ROBOT
    from cmr_deploy.study.report.build import load

    if out is None and rrd is None:
        raise CmrError("give -o DIR (the fit) or --rrd FILE (the log as a recording), or both")
    if out is not None and out.exists():
        raise CmrError(f"-o {out}: exists; give a new folder (nothing is overwritten)")
    checks.output_file("--rrd", rrd)
    robot_path = Path(robot) if robot else DEFAULT_ROBOT
    if policy is not None:
        from cmr_deploy.core.frameworks.source import read_contract_file
        from cmr_deploy.policy.onnx import OnnxPolicy

        checks.integer("--episodes", episodes, 2, 1000)
        table = None if contract is None else read_contract_file(contract)
        OnnxPolicy(policy, table, contract_source=contract and str(contract))  # refused here, before the fit
    runs = load(envelopes)["runs"] if envelopes else []  # each file checked before anything is fitted
    t0 = time.monotonic()
    data = logread.read(log)
    identify_out.check_log(data, mode_machine)
    if rrd is not None:
        from cmr_deploy.real.log.log_view import to_rrd

        click.echo(f"recording: {to_rrd(data, rrd, robot_path)}", err=True)
    if out is None:
        return
    if not data.segments("excite") and any(e.get("state") == "policy" for e in data.events):
        _walking(data, out, runs, robot)
        return
    wins, replay, fitted, summary = _fit(data, robot_path, robot, runs)
    unexplained = summary["fit"]["unexplained"]
    _publish(out, lambda tmp: _write(tmp, summary, robot_path, replay, wins, fitted, runs, policy, contract, episodes,
                                     no_report))
    click.echo(f"fitted {len(wins)} groups from {portable_path(str(log))} in {time.monotonic() - t0:.0f} s", err=True)
    _print_axes(summary["axes"])
    if unexplained:
        click.echo(summary["notes"][-1], err=True)
    click.echo(str(out))


def _fit(data, robot_path: Path, robot, runs: list) -> tuple:
    """An excitation log fitted group by group (each replayed with the groups before it): (windows, the
    replay, each group's values in AXES order, identified.json's content)."""
    import numpy as np

    from cmr_deploy.evaluate.provenance import robot_provenance, versions
    from cmr_deploy.real.identification import identify, identify_out
    from cmr_deploy.study import gap

    rest, wins = identify.spans(data)
    replay = identify.FixedBaseReplay(data, robot_path)
    bias = identify.imu_bias(data, rest)
    groups, fitted = [], {}  # fitted: each group's values, in AXES order (the later groups replay them)
    for w in wins:
        groups.append(identify.fit_group(replay, w, f"log {data.path.name}", fitted))
        v = groups[-1]["values"]
        fitted[w.group] = np.array([v[a]["value"] for a in identify.AXES])
        click.echo(f"{w.group}: " + ", ".join(f"{a} {v[a]['value']:.3g}" for a in identify.AXES), err=True)
    axes = identify.combine(groups) | bias
    before = {j: r for g in groups for j, r in g["residual_before"].items()}
    after = {j: r for g in groups for j, r in g["residual_after"].items()}
    unexplained = sorted(j for j, r in after.items() if r > identify.UNEXPLAINED)
    notes = [
        "action_latency_ms: LowCmd sent -> its motion seen in LowState as received; a policy's own compute time "
        "(cmr-deploy prints it: policy step ms) comes on top",
        "orientation_bias_rad: the IMU's tilt from vertical at rest; a stand that does not hold the pelvis level "
        "reads as bias",
    ]
    if unexplained:
        notes.append(f"{len(unexplained)} joints keep a residual > {identify.UNEXPLAINED * 1000:g} mrad after the "
                     f"fit ({', '.join(unexplained[:4])}{'...' if len(unexplained) > 4 else ''}): the model does "
                     "not explain them (another robot geometry or mass, a stand that moves, a motor beyond "
                     "the PD law); their values are not to be trusted")
    summary = {
        "log": data.path.name,
        "robot": robot_provenance(robot),
        "axes": axes,
        "fit": {
            "residual_before": before,
            "residual_after": after,
            "unexplained": unexplained,
            "unexplained_rad": identify.UNEXPLAINED,
            "groups": [w.group for w in wins],
            "tolerance": identify.TOLERANCE,
        },
        "perturb": identify_out.perturb_options(axes, model_too=True),
        "perturb_with_mjcf": identify_out.perturb_options(axes, model_too=False),
        "notes": notes,
        "versions": versions(),
    }
    if runs:
        summary["margins"] = gap.placements(axes, runs)
    return wins, replay, fitted, summary


def _write(tmp: Path, summary: dict, robot_path: Path, replay, wins, fitted, runs, policy, contract, episodes,
           no_report: bool) -> None:
    """The fit's folder: the fitted MJCF, the --perturb options, the margins, the report, the policy
    on the fitted model, identified.json last."""
    from cmr_deploy.core.fileio import strict_json
    from cmr_deploy.core.portable import portable_path
    from cmr_deploy.real.identification import identify_out
    from cmr_deploy.study import gap

    identify_out.write_mjcf(robot_path, fitted, tmp / "identified.xml")
    (tmp / "perturb.txt").write_text(
        "# with --robot identified.xml:\n"
        + " ".join(f"--perturb {p}" for p in summary["perturb_with_mjcf"])
        + "\n# with the project's model (one value per axis for every joint):\n"
        + " ".join(f"--perturb {p}" for p in summary["perturb"])
        + "\n"
    )
    if runs:
        (tmp / "margins.md").write_text(gap.markdown(summary["margins"]))
    if not no_report:
        figs = identify_out.report(replay, wins, fitted, tmp)
        (tmp / "report.html").write_text(identify_out.html_page(summary, figs))
    if policy is not None:  # on the MJCF just written
        from cmr_deploy.core import smoke
        from cmr_deploy.sim.perturb import Perturbation

        wire_axes = Perturbation.parse(summary["perturb_with_mjcf"])
        n = smoke.cap(episodes, smoke.SMOKE_EPISODES, "--episodes", lambda m: click.echo(m, err=True))
        b = gap.policy_beside(policy, contract, tmp / "identified.xml", wire_axes, n,
                              smoke.cap(RunConfig.duration, smoke.SMOKE_SECONDS, "", lambda m: None), RunConfig.seed)
        summary["policy"] = {"file": portable_path(str(policy)), **b}
        (tmp / "policy.md").write_text(gap.beside_markdown(b))
    (tmp / "identified.json").write_text(strict_json(summary, indent=1))


def _publish(out: Path, write) -> None:
    """`write(tmp)` fills a temporary folder beside `out`, which then becomes `out`; on any failure nothing
    is left."""
    from cmr_deploy.core.fileio import AtomicOutput

    with AtomicOutput(out, folder=True) as tmp:
        write(tmp)


def _print_axes(axes: dict[str, dict]) -> None:
    for a, v in axes.items():
        click.echo(f"{a:22s} {v['value']:.4g}  [{v['low']:.4g}, {v['high']:.4g}]")


def _walking(data, out: Path, runs: list[dict], robot) -> None:
    """A policy run's log: what it can give (latency, delivered gains from tau_est), the rest refused."""
    from cmr_deploy.core.fileio import strict_json
    from cmr_deploy.evaluate.provenance import robot_provenance, versions
    from cmr_deploy.real.identification import identify, identify_out
    from cmr_deploy.study import gap

    groups = list(identify.fit_walking(data).values())
    axes = identify.combine(groups, identify.WALK_AXES, identify.WALK_TOLERANCE)
    refused = (f"{', '.join(identify.NOT_FROM_WALKING)}: not fitted from a walking log (damping, friction loss and "
               "armature need joint accelerations through the whole body's contacts, the IMU's bias a robot at "
               "rest): record cmr-deploy --excite on the stand")
    summary = {"log": data.path.name, "robot": robot_provenance(robot), "axes": axes, "source": "walking",
               "fit": {"torque_residual_nm": {g["group"]: g["torque_residual_nm"] for g in groups},
                       "tolerance": {a: identify.WALK_TOLERANCE[a] for a in identify.WALK_AXES}},
               "not_fitted": list(identify.NOT_FROM_WALKING), "notes": [refused,
               "latency and gains from the motors' torque estimate (tau_est) against the motors' law on the measured "
               "q, dq: valid where tau_est is the delivered torque"],
               "perturb": identify_out.perturb_options(axes, model_too=False), "versions": versions()}
    if runs:
        summary["margins"] = gap.placements(axes, runs)

    def write(tmp: Path) -> None:
        (tmp / "identified.json").write_text(strict_json(summary, indent=1))
        (tmp / "perturb.txt").write_text(" ".join(f"--perturb {p}" for p in summary["perturb"]) + "\n")
        if runs:
            (tmp / "margins.md").write_text(gap.markdown(summary["margins"]))

    _publish(out, write)
    _print_axes(axes)
    click.echo(refused, err=True)
    click.echo(str(out))
