"""cmr-contract: the contract a TOML file or a framework's deploy config describes, written as a commented
TOML contract (`core.frameworks.source`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors


@command(name="cmr-contract")
@click.argument("config", type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), help="Write the contract here (default: print it).")
@one_line_errors
def main(config, out):
    """Build a policy contract from a deploy config (unitree_rl_lab deploy.yaml, unitree_rl_gym g1.yaml) or a
    TOML contract, and write it as TOML commented with where each value came from."""
    from cmr_deploy.core import checks
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.core.fileio import atomic_write_text
    from cmr_deploy.core.frameworks.source import contract_text

    checks.output_file("-o", out)
    if out is not None and out.suffix.lower() != ".toml":
        raise CmrError(f"-o {out}: expected a .toml file name")
    text = contract_text(config)
    if out is None:
        click.echo(text, nl=False)
    else:
        atomic_write_text(out, text)
        click.echo(f"{config} -> {out}", err=True)
