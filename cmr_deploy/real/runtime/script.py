"""Timed scripts (a remote's sticks and buttons, velocity commands): a JSON list of entries, each with a
time `t` (s) and values that hold until the next entry. Untrusted input: one line per problem."""

from __future__ import annotations

import json
import math
from pathlib import Path

from cmr_deploy.core.errors import CmrError


def load_timed(path: str | Path, option: str, keys: set[str]) -> list[dict]:
    """The entries of `path`, sorted by t; each a table with a finite number t and only `keys` besides."""
    try:
        script = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise CmrError(f"{option}: file not found: {path}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CmrError(f"{option} {path}: not valid JSON ({e})") from None
    if not isinstance(script, list) or not script:
        raise CmrError(f'{option} {path}: expected a non-empty list of {{"t": s, ...}} entries')
    for i, e in enumerate(script):
        t = e.get("t") if isinstance(e, dict) else None
        if not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t):
            raise CmrError(f"{option} {path}: entry {i} needs a number t (s), found {e!r}")
        unknown = set(e) - keys - {"t"}
        if unknown:
            raise CmrError(f"{option} {path}: entry {i} has unknown key '{sorted(unknown)[0]}' (known: t, "
                           f"{', '.join(sorted(keys))})")
        for k, v in e.items():
            if k != "buttons" and (not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v)):
                raise CmrError(f"{option} {path}: entry {i}: {k} must be a finite number, found {v!r}")
    return sorted(script, key=lambda e: e["t"])
