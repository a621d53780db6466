"""cmr-report: tables and figures in the paper's format from results files (`study.report`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors
from cmr_deploy.sim.noise import CASES


@command(name="cmr-report")
@click.argument("results", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), default=Path("report"), show_default=True)
@click.option("--tsne-trajectories", default=5, show_default=True, type=int, help="0 skips the t-SNE figure.")
@click.option("--tsne-noise", type=click.Choice(list(CASES)), default="I", show_default=True,
              help="The noise case of the t-SNE's trajectories (the paper's: under noise).")
@one_line_errors
def main(results, out, tsne_trajectories, tsne_noise):
    """Tables (markdown) and figures (PNG) in the paper's format from cmr-sim2sim results files (merged)."""
    from cmr_deploy.core import checks
    from cmr_deploy.study.report.build import report as make_report

    checks.integer("--tsne-trajectories", tsne_trajectories, 0, 100)

    for p in make_report(results, out, tsne_trajectories, tsne_noise):
        click.echo(str(p))
