"""Checks of user-given values (CLI options, contract fields): each failure is one CmrError line that
names the option or field, what was expected and what was found."""

from __future__ import annotations

import math
from numbers import Integral, Real
from pathlib import Path

from cmr_deploy.core.errors import CmrError


def _is_number(v: object) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def number(
    name: str,
    v: object,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """A finite real in [lo, hi] (an open end when lo_open / hi_open); returns it as float."""
    if not _is_number(v):
        raise CmrError(f"{name} must be a number, found {v!r}")
    x = float(v)
    if not math.isfinite(x):
        raise CmrError(f"{name} must be finite, found {x}")
    lo_bad = lo is not None and (x <= lo if lo_open else x < lo)
    hi_bad = hi is not None and (x >= hi if hi_open else x > hi)
    if lo_bad or hi_bad:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise CmrError(f"{name} must be in {lb}{lo_s}, {hi_s}{rb}, found {x:g}")
    return x


def integer(name: str, v: object, lo: int | None = None, hi: int | None = None) -> int:
    """An integer (not a bool) in [lo, hi]."""
    if not isinstance(v, Integral) or isinstance(v, bool):
        raise CmrError(f"{name} must be an integer, found {v!r}")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        hi_s = "" if hi is None else f" and <= {hi}"
        raise CmrError(f"{name} must be >= {lo}{hi_s}, found {v}")
    return int(v)


def ordered_range(name: str, pair, limit: float) -> tuple[float, float]:
    """(lo, hi) finite, lo <= hi, both within +-limit."""
    lo, hi = (number(name, v, -limit, limit) for v in pair)
    if lo > hi:
        raise CmrError(f"{name} must be LOW HIGH with LOW <= HIGH, found {lo:g} {hi:g}")
    return lo, hi


def numbers(name: str, v: object, n: int | None = None, lo: float | None = None, lo_open: bool = False) -> list[float]:
    """A list of finite reals (of length n when given), each >= lo (> lo when lo_open)."""
    if not isinstance(v, list | tuple):
        raise CmrError(f"{name} must be a list of numbers, found {v!r}")
    if n is not None and len(v) != n:
        raise CmrError(f"{name} has {len(v)} values, expected {n}")
    return [number(f"{name}[{i}]", x, lo=lo, lo_open=lo_open) for i, x in enumerate(v)]


def strings(name: str, v: object) -> list[str]:
    """A list of non-empty strings."""
    if not isinstance(v, list | tuple):
        raise CmrError(f"{name} must be a list of strings, found {v!r}")
    for i, s in enumerate(v):
        if not isinstance(s, str) or not s:
            raise CmrError(f"{name}[{i}] must be a non-empty string, found {s!r}")
    return list(v)


def string(name: str, v: object) -> str:
    if not isinstance(v, str):
        raise CmrError(f"{name} must be a string, found {v!r}")
    return v


def output_file(name: str, path: Path | None) -> None:
    """An output path we can write atomically: not a folder, its parent a folder (or creatable)."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise CmrError(f"{name} {path}: is a folder, expected a file path")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise CmrError(f"{name} {path}: {parent} is not a folder")


def input_file(name: str, path: Path) -> Path:
    """A file to read: it exists and is not a folder."""
    path = Path(path)
    if not path.exists():
        raise CmrError(f"{name} {path}: no such file")
    if not path.is_file():
        raise CmrError(f"{name} {path}: is not a file")
    return path
