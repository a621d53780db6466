"""cmr-soup: average the weights of several fine-tunes of one student checkpoint (`learn.soup`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors
from cmr_deploy.core.errors import CmrError


@command(name="cmr-soup")
@click.argument("checkpoints", nargs=-1, type=click.Path(path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(path_type=Path), help="The averaged checkpoint (.pt).")
@click.option(
    "--recipe", default=None, help="Name of the recipe the soup ends (kept in it; default: the first member's)."
)
@click.option(
    "--weight", "weights", type=float, multiple=True,
    help="One per checkpoint, in their order (default: equal); the soup is sum w_k theta_k / sum w_k.",
)
@one_line_errors
def main(checkpoints, out, recipe, weights):
    """Average CHECKPOINTS (two or more cmr-train runs continued from one checkpoint) into --out."""
    try:
        from cmr_deploy.learn.soup import soup
    except ImportError as e:
        raise CmrError(f"cmr-soup needs torch ({e.name} is missing): pip install 'cmr-deploy[train]'") from None
    from cmr_deploy.core import checks
    from cmr_deploy.core.portable import portable_command

    checks.output_file("-o", out)
    if out.suffix != ".pt":
        raise CmrError(f"-o {out}: expected a .pt file name")
    if out.resolve() in {p.resolve() for p in checkpoints}:
        raise CmrError(f"-o {out}: is one of the checkpoints averaged")
    words = ["cmr-soup", *map(str, checkpoints), "-o", str(out), *(["--recipe", recipe] if recipe else [])]
    words += [w for x in weights for w in ("--weight", repr(x))]
    infos = soup(list(checkpoints), out, portable_command(words), recipe, list(weights) or None)
    n, method = len(checkpoints), infos["method"]
    click.echo(f"{out}: the mean of {n} {method} checkpoints ({infos['samples_total']} samples in all)")
