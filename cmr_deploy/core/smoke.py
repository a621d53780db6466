"""CMR_SMOKE=1: every run at a smoke test's size, to check that a command line works end to end (CI runs
the docs' commands so); what such a run writes says so (`provenance.smoke`) and measures nothing.

Caps: episodes SMOKE_EPISODES, episode and policy durations SMOKE_SECONDS, training SMOKE_ITERATIONS
iterations; each command that applies a cap prints one line saying which.
"""

from __future__ import annotations

import os

ENV = "CMR_SMOKE"
SMOKE_EPISODES = 2
SMOKE_SECONDS = 2.0
SMOKE_ITERATIONS = 2


def active() -> bool:
    return os.environ.get(ENV, "") not in ("", "0")


def cap(value, limit, name: str, echo=None):
    """`value` capped at `limit` under CMR_SMOKE (a note naming `name` when it changes), else as given."""
    if not active() or value <= limit:
        return value
    if echo is not None:
        echo(f"{ENV}: {name} {value:g} capped at {limit:g} (a smoke run: it measures nothing)")
    return type(value)(limit)
