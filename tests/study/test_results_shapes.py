"""Every shape of results file cmr-sim2sim writes (a single run, with the shipped policy and with a
policy given its contract; a campaign; a forward sweep over difficulties; a reality-gap sweep; the
contraction probe), written by the real command and read by cmr-report, which validates it against the
schema before it writes anything."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import ROOT, TEACHER_TOML
from helpers import run_cli

pytest.importorskip("matplotlib")

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
HIM = ROOT / "export" / "him_g1_29dof.onnx"
SHORT = ("--episodes", 1, "--duration", 0.5)
SHAPES = {
    "single": ("--policy", CMR, *SHORT),
    "single-case": ("--policy", CMR, "--noise-case", "I", *SHORT),
    "single-contract": ("--policy", "TEACHER", "--contract", TEACHER_TOML, *SHORT),
    "campaign": ("--policy", CMR, "--policy", HIM, "--terrain", "flat", "--terrain", "uneven", "--noise-case", "I",
                 "--workers", 2, *SHORT),
    "forward-sweep": ("--policy", CMR, "--commands", "forward", "--terrain", "stairs_up", "--difficulty", 0,
                      "--difficulty", 1, *SHORT),
    "gap-sweep": ("--policy", CMR, "--sweep", "kp_scale=0.8,1.2", "--noise-case", "I", *SHORT),
    "probe": ("--policy", CMR, "--policy", HIM, "--noise-case", "I", "--probe", *SHORT),
}  # fmt: skip


@pytest.mark.parametrize("shape", list(SHAPES))
def test_cmr_report_reads_every_shape(tmp_path, shape, request):
    args = [request.getfixturevalue("teacher_onnx") if a == "TEACHER" else a for a in SHAPES[shape]]
    out = tmp_path / "r.json"
    r = run_cli(*args, "--metrics-out", out, timeout=300)
    assert r.returncode == 0, r.stderr
    rep = tmp_path / "rep"
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.report import main; main()", str(out), "-o", str(rep),
           "--tsne-trajectories", 0]  # fmt: skip
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert list(rep.glob("*.md")), list(rep.iterdir())
