"""Shipped artifacts carry no paths of the machine that made them (checkpoint infos, results, logs)."""

from __future__ import annotations

import re
import subprocess

import pytest
from support import ROOT, need

MACHINE_PATH = re.compile(r"(?<![\w.])/(?:tmp|work|root|home|Users)/")


def tracked(*patterns: str) -> list:
    out = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True, text=True)
    need(out.returncode == 0, "not a git checkout")
    return [ROOT / p for p in out.stdout.split()]


def test_results_and_logs_hold_no_machine_paths():
    files = tracked("results", "experiments", "checkpoints/*.json", "checkpoints/*.log", "checkpoints/*.md", "docs")
    bad = []
    for f in files:
        if f.suffix in (".png", ".onnx", ".pt"):
            continue
        for i, line in enumerate(f.read_text(errors="replace").splitlines()):
            if MACHINE_PATH.search(line):
                bad.append(f"{f.relative_to(ROOT)}:{i + 1}: {line.strip()[:80]}")
    assert not bad, bad[:5]


def test_checkpoint_infos_hold_no_machine_paths():
    torch = pytest.importorskip("torch")
    from cmr_deploy.core.portable import absolute_paths

    ckpts = [p for p in tracked("checkpoints/*.pt", "checkpoints/*/*.pt")]
    assert ckpts
    for p in ckpts:
        infos = torch.load(p, map_location="cpu", weights_only=True)["infos"]
        assert absolute_paths(infos) == [], (p.name, absolute_paths(infos)[:3])


def test_exports_hold_no_machine_paths():
    """The shipped ONNX files: no source path of the exporting machine (torch's per-node stack traces)."""
    exports = tracked("export/*.onnx")
    assert exports
    bad = [p.name for p in exports if MACHINE_PATH.search(p.read_bytes().decode("latin-1"))]
    assert not bad, bad
