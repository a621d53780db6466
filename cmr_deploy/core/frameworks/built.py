"""What a framework's config becomes: a contract table (the TOML contract's keys) and, for each key,
where its value came from, so `cmr-contract` can write both."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError


@dataclass
class Built:
    """A contract table built from another framework's file, with each key's provenance."""

    framework: str  # e.g. "unitree_rl_lab deploy.yaml"
    table: dict[str, Any] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)  # contract key -> where its value came from

    def set(self, key: str, value: Any, source: str) -> None:
        self.table[key] = value
        self.sources[key] = source


IO_KEYS = ("obs_input", "action_output", "latent_output", "recurrent")


class FrameworkTable(dict):
    """The contract table of a framework's deploy config. Such a config names no ONNX tensor: its
    IO_KEYS are a guess (the framework exporter's names), and a model's own names replace them
    (`with_model_io`), so the config that made an export runs that export."""

    def with_model_io(self, metadata: str | None, inputs: dict, outputs: dict) -> dict:
        """The table with the model's I/O names: a cmr-export's (`metadata`, its cmr_contract JSON) for
        every IO_KEY; else the model's only input and only output where the guessed ones are absent."""
        table = dict(self)
        own = None
        if metadata:
            try:
                own = json.loads(metadata)
            except json.JSONDecodeError:
                own = None
        if isinstance(own, dict):
            for key in IO_KEYS:
                table.pop(key, None)
                if key in own:
                    table[key] = own[key]
            return table
        for key, names in (("obs_input", inputs), ("action_output", outputs)):
            if table.get(key, "") not in names and len(names) == 1:
                table[key] = next(iter(names))
        return table


def require(cfg: dict, key: str, where: str) -> Any:
    """cfg[key], or a one-line error naming the missing key."""
    if key not in cfg:
        raise CmrError(f"{where}: missing key '{key}'")
    return cfg[key]


def refuse_unknown(cfg: dict, known: set[str] | tuple[str, ...], where: str) -> None:
    """Every key the project does not know is refused, never dropped."""
    unknown = [k for k in cfg if k not in known]
    if unknown:
        raise CmrError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(sorted(known))})")


def numbers(cfg: dict, key: str, where: str, n: int | None = None) -> list[float]:
    """cfg[key] as a list of finite floats, of length n when given."""
    return [float(x) for x in checks.numbers(f"{where}: {key}", require(cfg, key, where), n)]


def uniform(values: list[float]) -> float | list[float]:
    """One number when every value is the same (as the TOML contracts write a scale), else the list."""
    return values[0] if values and all(v == values[0] for v in values) else values


def is_int_list(v: Any) -> bool:
    """A list of integers (bools are not integers here)."""
    return isinstance(v, list) and all(isinstance(i, int) and not isinstance(i, bool) for i in v)
