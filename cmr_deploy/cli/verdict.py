"""cmr-verdict: one verdict for a policy: the standard battery within a budget (`study.verdict`)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from cmr_deploy.cli.common import command, motion_file_options, one_line_errors, robot_value
from cmr_deploy.study.verdict.battery import Plan  # the battery's plans, without the simulator (--help)

# the budget's defaults in minutes, from the battery's plans (declared there once)
BUDGET_MIN, QUICK_BUDGET_MIN = Plan.budget_s / 60.0, Plan.quick().budget_s / 60.0


@command(name="cmr-verdict")
@click.option("--policy", required=True, type=click.Path(path_type=Path), help="ONNX policy file.")
@click.option(
    "--contract",
    type=click.Path(path_type=Path),
    help="Its contract (TOML, unitree_rl_lab deploy.yaml, unitree_rl_gym config), else the ONNX metadata.",
)
@click.option("-o", "--out", required=True, type=click.Path(path_type=Path), help="Report folder (must not exist).")
@click.option("--quick", is_flag=True,
              help=f"A smaller battery (noise I, III, V; two traverses; six axes), <= {QUICK_BUDGET_MIN:g} min.")
@click.option("--budget-min", type=float,
              help=f"Wall-clock budget in minutes (default {BUDGET_MIN:g}, --quick {QUICK_BUDGET_MIN:g}).")
@click.option("--second-robot", type=click.Path(path_type=Path), callback=robot_value,
              help="A second robot model to check on: an MJCF, or a shipped model by name (g1_23dof, "
              "g1_29dof_lock_waist).")
@click.option("--axes", help="Only these reality-gap axes (comma-separated).")
@click.option("--identified", type=click.Path(path_type=Path), help="cmr-identify's identified.json, on the margins.")
@click.option(
    "--baseline",
    type=click.Path(path_type=Path),
    help="Another policy (ONNX) or an earlier verdict.json: what got worse (exit 1: a verdict or margin).",
)
@click.option("--baseline-contract", type=click.Path(path_type=Path), help="The baseline policy's contract.")
@click.option("--workers", default=Plan.workers, show_default=True, type=int, help="Processes.")
@click.option("--seed", default=Plan.seed, show_default=True, type=int, help="Terrains and episode draws.")
@click.option("--no-recording", is_flag=True, help="Do not record the failed checks' worst episodes (worst.rrd).")
@motion_file_options
@one_line_errors
def main(policy, contract, out, quick, budget_min, second_robot, axes, identified, baseline, baseline_contract,
         workers, seed, no_recording, motion, motion_fps):
    """Run the standard battery on POLICY and write OUT/verdict.html, verdict.json, margins.png, worst.rrd.
    Exit 0 when written (1 with --baseline when a check's verdict or margin got worse; 2 for bad input)."""
    from cmr_deploy.study.verdict.verdict import VerdictOptions, run_verdict

    o = VerdictOptions(policy=policy, out=out, contract=contract, second_robot=second_robot, quick=quick,
                       budget_min=budget_min, workers=workers, seed=seed,
                       axes=None if axes is None else tuple(a.strip() for a in axes.split(",") if a.strip()),
                       identified=identified, baseline=baseline, baseline_contract=baseline_contract,
                       record=not no_recording, motion=motion, motion_fps=motion_fps)
    v, code = run_verdict(o, echo=lambda m, err=False: click.echo(m, err=err))
    s = v["summary"]
    click.echo(f"{s['pass']} pass, {s['fail']} fail, {s['not decided']} not decided of {s['checks']} checks "
               f"({v['episodes']} episodes, {v['wall_s']:.0f} s): {out / 'verdict.html'}")
    if "baseline" in v:
        b = v["baseline"]
        click.echo(
            f"against {b['name']}: {b['worse_decided']} verdicts or margins worse; level by level "
            f"{b['worse']} worse, {b['better']} better beyond 2 se of {b['level_comparisons']} comparisons"
        )
    sys.exit(code)
