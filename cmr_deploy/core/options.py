"""A configuration dataclass's command-line face, declared once on its fields: a field made by `option`
carries its flag, its range and its help in the field's metadata; a command makes its options from them
(`cli.common.config_options`) and the configuration checks itself with them (`check_ranges`), so a
default, a bound or a help text is written in one place and a configuration built in code is checked
as the command's is."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError


@dataclass(frozen=True)
class Opt:
    help: str = ""
    lo: float | None = None  # the range; None: open on that side
    hi: float | None = None
    lo_open: bool = False  # (lo, hi] rather than [lo, hi]
    flag: str = ""  # the option's name; "" = --<the field's name, dashes for underscores>
    choices: tuple[str, ...] = ()


def option(default, help: str = "", *, lo=None, hi=None, lo_open=False, flag="", choices=()) -> dataclasses.Field:
    """A dataclass field with its default and its command-line option."""
    return dataclasses.field(default=default, metadata={"option": Opt(help, lo, hi, lo_open, flag, tuple(choices))})


def options(cls) -> list[tuple[dataclasses.Field, Opt]]:
    """The fields of dataclass `cls` that are options, in their order, each with its `Opt`."""
    return [(f, f.metadata["option"]) for f in dataclasses.fields(cls) if "option" in f.metadata]


def flag(f: dataclasses.Field, o: Opt) -> str:
    return o.flag or "--" + f.name.replace("_", "-")


def check_ranges(cfg) -> None:
    """Every option field of `cfg` of its type, among its choices and in its range: one line naming the
    flag, the range and the value found."""
    for f, o in options(type(cfg)):
        v, name = getattr(cfg, f.name), flag(f, o)
        if o.choices:
            if v not in o.choices:
                raise CmrError(f"{name} must be one of {', '.join(o.choices)}, found {v!r}")
        elif isinstance(f.default, bool):
            if not isinstance(v, bool):
                raise CmrError(f"{name} must be true or false, found {v!r}")
        elif isinstance(f.default, int):
            checks.integer(name, v, o.lo, o.hi)
        elif isinstance(f.default, float):
            checks.number(name, v, o.lo, o.hi, lo_open=o.lo_open)
