"""The results files of cmr-sim2sim and campaigns: their rows, their per-episode CSV, their writing.

A single run's result and a campaign's share these readers (`as_campaign` makes either campaign-shaped),
so the CLI, the recorder and the report read one shape.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from cmr_deploy.core.fileio import atomic_write_bytes, atomic_write_text, strict_json
from cmr_deploy.evaluate.metrics import METRICS
from cmr_deploy.sim.noise import NoiseConfig


def falls(run: dict) -> str:
    """Falls (and other early ends) of a run as count / episodes."""
    eps = run["episodes"]
    return f"{sum(1 for e in eps if e['fall_rate']):d}/{len(eps)}"


def run_row(run: dict) -> dict:
    """The headline figures of one run of a campaign: what the CLI table and the recording show."""
    s = run["summary"]
    return {
        **{k: run[k] for k in ("policy", "terrain", "difficulty", "noise", "commands")},
        "falls": falls(run),
        **{k: s[k]["mean"] for k in ("tracking_error_lin", "joint_power", "progress", "success")},
        "perturb": " ".join(f"{k}={v:g}" for k, v in (run.get("perturb") or {}).items()) or "-",
    }


CSV_FIELDS = ("policy", "terrain", "difficulty", "noise", "commands", "seed", "episode", *METRICS, "failure")


def as_campaign(result: dict) -> dict:
    """A campaign-shaped result ({"runs", "provenance", "probe"}) from either kind of results file:
    a single run (one policy, terrain and noise case) becomes one run entry."""
    if "runs" in result:
        return result
    p = result["provenance"]
    run = {
        "policy": Path(p["policy"]).stem,
        "policy_path": p["policy"],
        "terrain": p["terrain"]["name"],
        "difficulty": p["terrain"]["difficulty"],
        "noise": NoiseConfig(**p["noise"]).label,
        "commands": p["commands"],
        "summary": result["summary"],
        "episodes": [dict(e, seed=p["seed"], episode=e["index"]) for e in result["episodes"]],
    }
    return {
        "schema_version": result.get("schema_version"),
        "runs": [run],
        "provenance": p,
        "probe": result.get("probe", []),
    }


def episodes_csv(result: dict) -> bytes:
    """One row per episode of a campaign (or of a single run) result."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CSV_FIELDS, extrasaction="ignore")
    w.writeheader()
    for run in as_campaign(result)["runs"]:
        for e in run["episodes"]:
            keys = ("policy", "terrain", "difficulty", "noise", "commands")
            w.writerow({**{k: run[k] for k in keys}, **e})
    return buf.getvalue().encode()


def write_results(path: Path, result: dict) -> Path:
    """JSON at `path` and the per-episode CSV beside it (same stem); both atomic. The JSON is strict
    (`fileio.strict_json`: a NaN or infinity is null, with a "<key>_null_reason" beside it) and first
    checked against the schema the readers validate with (`evaluate.schema`, when jsonschema is
    installed: the report extra, the tests), so a writer and its readers cannot drift apart."""
    import importlib.util
    import json

    text = strict_json(result) + "\n"
    if importlib.util.find_spec("jsonschema") is not None:
        from cmr_deploy.evaluate.schema import validate

        validate(json.loads(text), f"results for {path} (a cmr-deploy bug: please report it)")
    atomic_write_text(path, text)
    csv_path = path.with_suffix(".csv")
    atomic_write_bytes(csv_path, episodes_csv(result))
    return csv_path
