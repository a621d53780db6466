"""A built contract as a TOML contract a user can read and keep: every key preceded by a comment saying
where its value came from (tomlkit writes the comments; reading the file back gives the same contract)."""

from __future__ import annotations

from typing import Any

import tomlkit

from cmr_deploy.core.frameworks.built import Built


def _value(v: Any) -> Any:
    """Lists of tables as inline tables, one per line; other lists on one line."""
    if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
        arr = tomlkit.array()
        for x in v:
            t = tomlkit.inline_table()
            t.update({k: _value(y) for k, y in x.items()})
            arr.append(t)
        return arr.multiline(True)
    if isinstance(v, dict):
        t = tomlkit.table()
        for k, y in v.items():
            t.add(k, _value(y))
        return t
    return v


def contract_toml(built: Built, origin: str) -> str:
    """The TOML text of `built`'s contract, commented key by key; `origin` names the file it came from."""
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"Contract built by cmr-contract from {origin} ({built.framework})."))
    doc.add(tomlkit.comment("Each key's comment says where its value came from; this file is a complete contract."))
    doc.add(tomlkit.nl())
    plain = {k: v for k, v in built.table.items() if not isinstance(v, dict)}
    tables = {k: v for k, v in built.table.items() if isinstance(v, dict)}
    for k, v in plain.items():  # TOML: a table's keys follow its header, so plain keys go first
        doc.add(tomlkit.comment(built.sources.get(k, "")))
        doc.add(k, _value(v))
    for k, v in tables.items():
        doc.add(tomlkit.nl())
        doc.add(tomlkit.comment(built.sources.get(k, "")))
        doc.add(k, _value(v))
    return tomlkit.dumps(doc)
