"""The results file that `cmr-sim2sim --metrics-out` writes, as a JSON Schema, and its validation.

Two shapes share `schema_version`: a single run (`summary`, `episodes`, `provenance`) and a
campaign (`runs`, each with its own `summary` and `episodes`, and `provenance`). `cmr-report`
validates a file against it before it writes anything and names the first missing or wrong key.
"""

from __future__ import annotations

from dataclasses import fields

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.metrics import METRICS
from cmr_deploy.policy.commands import COMMAND_MODES
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation

SCHEMA_VERSION = 1

_NUM = {"type": ["number", "null"]}
_STAT = {"type": "object", "required": ["mean", "std"], "properties": {"mean": _NUM, "std": _NUM}}
_SUMMARY = {"type": "object", "required": list(METRICS), "properties": {m: _STAT for m in METRICS}}
_EPISODE = {
    "type": "object",
    "required": [*METRICS, "failure"],
    "properties": {**{m: _NUM for m in METRICS}, "failure": {"type": ["string", "null"]}},
}
_RUN = {
    "type": "object",
    "required": ["policy", "terrain", "difficulty", "noise", "commands", "summary", "episodes"],
    "properties": {
        "policy": {"type": "string"},
        "policy_path": {"type": "string"},
        "terrain": {"type": "string"},
        "difficulty": {"type": "number", "minimum": 0, "maximum": 1},
        "noise": {"type": "string"},
        "commands": {"enum": list(COMMAND_MODES)},
        "summary": _SUMMARY,
        "episodes": {"type": "array", "minItems": 1, "items": _EPISODE},
        # the run's reality-gap axes away from neutral (sim.perturb), by name
        "perturb": {
            "type": "object",
            "propertyNames": {"enum": [f.name for f in fields(Perturbation)]},
            "additionalProperties": {"type": "number"},
        },
    },
}
# the noise as the writer records it (dataclasses.asdict of sim.noise.NoiseConfig): built from its fields,
# so a field added there is a field here (a hand-written list once rejected every single-run file)
_NOISE_TYPES = {"float": {"type": "number"}, "str | None": {"type": ["string", "null"]},
                "tuple[str, ...]": {"type": "array", "items": {"type": "string"}}}  # its annotations, as strings
_NOISE = {
    "type": "object",
    "required": ["alpha_proprio", "alpha_percept", "case"],  # proprio_terms came later: older files lack it
    "properties": {f.name: _NOISE_TYPES[f.type] for f in fields(NoiseConfig)},
    "additionalProperties": False,
}
_VERSION = {"const": SCHEMA_VERSION}
CAMPAIGN = {
    "type": "object",
    "required": ["schema_version", "runs", "provenance"],
    "properties": {
        "schema_version": _VERSION,
        "runs": {"type": "array", "minItems": 1, "items": _RUN},
        "provenance": {"type": "object"},
        "probe": {"type": "array", "items": {"type": "object"}},
    },
}
SINGLE = {
    "type": "object",
    "required": ["schema_version", "summary", "episodes", "provenance"],
    "properties": {
        "schema_version": _VERSION,
        "summary": _SUMMARY,
        "episodes": {"type": "array", "minItems": 1, "items": {**_EPISODE, "required": [*METRICS, "failure", "index"]}},
        "provenance": {
            "type": "object",
            "required": ["policy", "seed", "terrain", "noise", "commands"],
            "properties": {
                "policy": {"type": "string"},
                "seed": {"type": "integer"},
                "terrain": {
                    "type": "object",
                    "required": ["name", "difficulty"],
                    "properties": {"name": {"type": "string"}, "difficulty": {"type": "number"}},
                },
                "noise": _NOISE,
                "commands": {"enum": list(COMMAND_MODES)},
            },
        },
        "probe": {"type": "array", "items": {"type": "object"}},
    },
}


def validate(res: object, where: str) -> None:
    """Raise CmrError naming the first missing or wrong key of a results file."""
    try:
        import jsonschema
    except ImportError:
        raise CmrError("cmr-report needs jsonschema: pip install 'cmr-deploy[report]'") from None
    if not isinstance(res, dict):
        raise CmrError(f"{where}: expected a JSON object at the top level, found {type(res).__name__}")
    if "schema_version" not in res:
        raise CmrError(f"{where}: missing key 'schema_version' (not a cmr-sim2sim --metrics-out file, or an older one)")
    schema = CAMPAIGN if "runs" in res else SINGLE
    err = jsonschema.exceptions.best_match(jsonschema.Draft202012Validator(schema).iter_errors(res))
    if err is not None:
        msg = " ".join(err.message.split())
        if len(msg) > 160:
            msg = msg[:157] + "..."
        raise CmrError(f"{where}: at {err.json_path}: {msg}")
