"""What the tests share: contracts (the teacher's fixture, a perceptive one with a height map), a tiny
TOML writer for contracts, and ways to run the console scripts and check their one-line refusals."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

from click.testing import CliRunner
from conftest import TEACHER_TOML

from cmr_deploy.core import contract as C


def contract_for_tests():
    raw = json.loads(C.load_toml(TEACHER_TOML).to_json())
    raw["obs_input"] = "obs"
    return C.from_dict(raw)


def perceptive_contract():
    raw = json.loads(contract_for_tests().to_json())
    raw["terms"] = [
        {"name": "command"},
        {"name": "base_ang_vel", "scale": 0.25},
        {"name": "projected_gravity"},
        {"name": "dof_pos"},
        {"name": "dof_vel", "scale": 0.05},
        {"name": "height_map"},
        {"name": "last_action"},
        {"name": "history"},
    ]
    raw["height_map"] = {"rows": 15, "cols": 15, "spacing": 0.1, "offset": 0.5}
    raw["history"] = {"length": 3, "terms": [{"name": "base_ang_vel"}, {"name": "dof_pos"}]}
    raw.pop("phase")
    return C.from_dict(raw)


def run_cli(*args, timeout=120):
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def invoke(cmd, args):
    return CliRunner().invoke(cmd, [str(a) for a in args])


def assert_refused(r, *needles):
    """Exit 2, exactly one line on stderr starting with `error:`, naming each needle; no traceback."""
    assert r.exit_code == 2, (r.exit_code, r.output, r.exception)
    assert isinstance(r.exception, SystemExit), r.exception
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.output
    for n in needles:
        assert n in lines[0], lines[0]


def write_contract(path, raw: dict):
    """A contract file in JSON-compatible TOML (tomllib reads what we write with a tiny writer)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {val(x)}" for k, x in v.items() if x is not None) + "}"
        return json.dumps(v)

    path.write_text("\n".join(f"{k} = {val(v)}" for k, v in raw.items() if v is not None) + "\n")
    return path


def run_verdict(*args, env=None, timeout=900):
    """cmr-verdict in a process of its own (its worker pool ends with it)."""
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.verdict import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})})
