"""cmr-train --smoke for every method: one short DAgger iteration through the real env, teacher and losses."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("torch")


@pytest.mark.parametrize("method", ["cmr", "him", "lcp", "naive"])
def test_smoke_iteration_writes_a_loadable_checkpoint(method, tmp_path, teacher_onnx):
    from cmr_deploy.nn.checkpoint import load_any, read

    out = tmp_path / f"{method}.pt"
    cmd = [
        sys.executable,
        "-c",
        "from cmr_deploy.cli import train; train()",
        "--smoke",
        "--method",
        method,
        "--out",
        str(out),
        "--teacher",
        str(teacher_onnx),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"[{method}] it 1/1" in r.stderr and "imitation" in r.stderr
    model, contract, kind = load_any(out)
    assert kind == f"cmr-deploy {method}" and contract.obs_dim == 709
    infos = read(out)["infos"]
    assert infos["samples"] == 8 and infos["iterations"] == 1
    assert out.with_suffix(".state.pt").is_file()  # resumable state


def test_bad_teacher_path(tmp_path):
    cmd = [
        sys.executable,
        "-c",
        "from cmr_deploy.cli import train; train()",
        "--smoke",
        "--out",
        str(tmp_path / "x.pt"),
        "--teacher",
        str(tmp_path / "missing.onnx"),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "file not found" in r.stderr and "Traceback" not in r.stderr
