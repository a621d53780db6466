"""Results files are strict JSON (RFC 8259): a NaN or an infinity is written as null with its reason beside it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from support import ROOT

from cmr_deploy.core.fileio import atomic_write_json, finite, strict_json


def strict_loads(text: str):
    return json.loads(text, parse_constant=lambda t: pytest.fail(f"a {t} token: not strict JSON"))


def test_non_finite_values_become_null_with_a_reason():
    obj = {"a": math.nan, "b": [1.0, math.inf, None], "c": np.float32(2.5), "d": {"x": -math.inf, "y": np.int64(3)},
           "e": [{"m": np.float64("nan")}], "f": math.nan, "f_null_reason": "the writer's own"}
    got = strict_loads(strict_json(obj))
    assert got["a"] is None and got["a_null_reason"].startswith("NaN")
    assert got["b"] == [1.0, None, None] and got["b_null_reason"] == "1 of 3 null (inf: unbounded)"
    assert got["c"] == 2.5 and got["d"] == {"x": None, "x_null_reason": "-inf: unbounded", "y": 3}
    assert got["e"] == [{"m": None, "m_null_reason": "NaN: not defined here"}]
    assert got["f"] is None and got["f_null_reason"] == "the writer's own"  # a reason given is kept
    assert finite({"ok": 1.5, "n": 2, "s": "x", "t": True}) == {"ok": 1.5, "n": 2, "s": "x", "t": True}
    with pytest.raises(ValueError):  # what strict_json rests on: the encoder itself refuses NaN
        json.dumps(math.nan, allow_nan=False)


def test_every_results_writer_writes_strict_json(tmp_path):
    """atomic_write_json, cmr-sim2sim's write_results and cmr-verdict's default=float path."""
    from cmr_deploy.evaluate.results import write_results

    atomic_write_json(tmp_path / "a.json", {"v": math.inf})
    assert strict_loads((tmp_path / "a.json").read_text()) == {"v": None, "v_null_reason": "inf: unbounded"}
    assert strict_loads(strict_json({"v": np.float32("nan")}, default=float))["v"] is None
    from cmr_deploy.evaluate.metrics import METRICS

    episode = {**{m: 0.5 for m in METRICS}, "action_smoothness": math.nan, "failure": None, "index": 0}
    result = {
        "schema_version": 1,
        "summary": {m: {"mean": math.nan if m == "action_smoothness" else 0.5, "std": 0.0} for m in METRICS},
        "episodes": [episode],
        "provenance": {"policy": "p.onnx", "seed": 0, "terrain": {"name": "flat", "difficulty": 0.5},
                       "noise": {"alpha_proprio": 0.0, "alpha_percept": 0.0, "case": None}, "commands": "random"},
    }
    write_results(tmp_path / "r.json", result)
    got = strict_loads((tmp_path / "r.json").read_text())
    assert got["summary"]["action_smoothness"]["mean"] is None
    assert got["summary"]["action_smoothness"]["mean_null_reason"].startswith("NaN")
    assert got["episodes"][0]["action_smoothness"] is None


def test_an_atomic_output_is_renamed_into_place_when_complete_and_removed_when_not(tmp_path):
    """Issue #61: the package's one way of writing a file or folder that something else fills (a library, a
    subprocess): it appears at its path complete, or not at all; a failure leaves nothing beside it."""
    import os
    import stat

    from cmr_deploy.core.fileio import AtomicOutput, atomic_write_text

    with AtomicOutput(tmp_path / "sub" / "f.rrd") as tmp:  # a file, its parent made
        tmp.write_text("whole")
        assert not (tmp_path / "sub" / "f.rrd").exists()
    assert (tmp_path / "sub" / "f.rrd").read_text() == "whole"
    with pytest.raises(RuntimeError), AtomicOutput(tmp_path / "sub" / "f.rrd") as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer failed")
    assert (tmp_path / "sub" / "f.rrd").read_text() == "whole" and os.listdir(tmp_path / "sub") == ["f.rrd"]

    umask = os.umask(0o022)
    try:
        with AtomicOutput(tmp_path / "out", folder=True) as tmp:  # a folder, file by file
            (tmp / "a.json").write_text("{}")
        with pytest.raises(OSError), AtomicOutput(tmp_path / "out", folder=True) as tmp:  # out is not empty
            (tmp / "b.json").write_text("{}")
    finally:
        os.umask(umask)
    assert sorted(os.listdir(tmp_path)) == ["out", "sub"] and os.listdir(tmp_path / "out") == ["a.json"]
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o755  # not mkdtemp's 0700
    atomic_write_text(tmp_path / "t.md", "é\n")
    assert (tmp_path / "t.md").read_bytes() == "é\n".encode()


def test_every_committed_json_file_is_strict_json():
    """The results, benchmarks and experiments committed with the project (written before the writers were
    strict, or by a benchmark) hold no NaN or Infinity token: a strict parser reads each."""
    import subprocess

    files = subprocess.run(["git", "ls-files", "*.json"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    assert len(files) > 20
    def refuse(token):
        raise ValueError(f"a {token} token")

    bad = []
    for f in files:
        try:
            json.loads((ROOT / f).read_text(), parse_constant=refuse)
        except ValueError as e:
            bad.append(f"{f}: {e}")
    assert not bad, bad
