"""Paths as artifacts store them: never a folder of the machine that made them.

A path inside the repository becomes repository-relative; any other absolute path becomes its file
name, with the file's sha256 recorded beside it (`file_sha256`) when the file exists.
"""

from __future__ import annotations

import os
from pathlib import Path

from cmr_deploy.core.fileio import sha256_file
from cmr_deploy.core.paths import REPO


def _looks_absolute(s: str) -> bool:
    return s.startswith(("/", "~")) or (len(s) > 2 and s[1] == ":" and s[2] in "\\/")


def portable_path(p: str | os.PathLike, hashes: dict[str, str] | None = None) -> str:
    """Repository-relative inside the checkout, else the bare file name (its sha256 into `hashes`)."""
    s = str(p)
    if not _looks_absolute(s) and not s.startswith(".."):
        return s
    path = Path(s).expanduser()
    try:
        return path.resolve().relative_to(REPO).as_posix()
    except ValueError:
        pass
    if hashes is not None and path.is_file():
        hashes[path.name] = sha256_file(path)
    return path.name


def portable_command(argv: list[str], hashes: dict[str, str] | None = None) -> str:
    """A command line with the program as its bare name and every path argument made portable."""
    if not argv:
        return ""
    words = [Path(argv[0]).name]
    for a in argv[1:]:
        words.append(portable_path(a, hashes) if _looks_absolute(a) or a.startswith("../") else a)
    return " ".join(words)


def portable_infos(obj, hashes: dict[str, str] | None = None):
    """A copy of a checkpoint's `infos` whose strings hold no absolute paths; the `command` entry is
    rewritten word by word. The sha256 of every file it names that exists lands in `file_sha256`."""
    top = hashes is None
    hashes = {} if top else hashes
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if k == "command" and isinstance(v, str):
                out[k] = portable_command(v.split(), hashes)
            elif k == "file_sha256":
                hashes.update(v)
            else:
                out[k] = portable_infos(v, hashes)
        if top and hashes:
            out["file_sha256"] = dict(sorted(hashes.items()))
        return out
    if isinstance(obj, list):
        return [portable_infos(v, hashes) for v in obj]
    if isinstance(obj, str) and (_looks_absolute(obj) or obj.startswith("../")):
        return portable_path(obj, hashes)
    return obj


def absolute_paths(obj) -> list[str]:
    """Every string (or word of one) in `obj` that is an absolute path."""
    if isinstance(obj, dict):
        return [p for v in obj.values() for p in absolute_paths(v)]
    if isinstance(obj, list):
        return [p for v in obj for p in absolute_paths(v)]
    if isinstance(obj, str):
        return [w for w in obj.split() if _looks_absolute(w)]
    return []
