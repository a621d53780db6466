"""cmr-export: a trained checkpoint (or TorchScript) to ONNX with its contract, parity checked (`learn.export`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors
from cmr_deploy.core.errors import CmrError


@command(name="cmr-export")
@click.argument("checkpoint", type=click.Path(path_type=Path))
@click.option("-o", "--out", type=click.Path(path_type=Path), help="Output ONNX file (default export/<name>.onnx).")
@click.option(
    "--contract",
    "contract_path",
    type=click.Path(path_type=Path),
    help="Contract: TOML, a unitree_rl_lab deploy.yaml or a unitree_rl_gym config (needed for rsl_rl checkpoints "
    "and TorchScript; overrides a cmr-deploy checkpoint's own).",
)
@click.option("--activation", default="elu", show_default=True, help="Activation of rsl_rl MLPs (not in their files).")
@one_line_errors
def main(checkpoint, out, contract_path, activation):
    """Export a trained checkpoint to ONNX with its contract in metadata, checked for parity."""
    from cmr_deploy.core.frameworks.source import load_contract_file

    try:
        from cmr_deploy.learn.export import export_checkpoint
    except ImportError as e:
        raise CmrError(
            f"cmr-export needs torch and onnxscript ({e.name} is missing): pip install 'cmr-deploy[train]'"
        ) from None
    from cmr_deploy.core import checks

    checks.output_file("-o", out)
    if out is not None and out.suffix.lower() != ".onnx":
        raise CmrError(f"-o {out}: expected a .onnx file name")
    contract = load_contract_file(contract_path) if contract_path else None
    rep = export_checkpoint(checkpoint, out, contract, activation)
    click.echo(f"{checkpoint} ({rep.kind}) -> {rep.path}")
    for name, errs in rep.parity.items():
        click.echo(
            f"parity {name:<8} " + "  ".join(f"max|torch-ort|/max(1,|torch|) {o} {e:.2e}" for o, e in errs.items())
        )
