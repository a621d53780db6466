"""What every console script shares: one-line usage errors, exit code 2 for bad input, 130 on Ctrl-C."""

from __future__ import annotations

import functools
import sys
from pathlib import Path

import click

from cmr_deploy.core.errors import CmrError, one_line

EXIT_BAD_INPUT = 2


class OneLineCommand(click.Command):
    """A click command whose own usage errors (a bad type, a missing value, an unknown option) are
    one line `error: ...` and exit code 2, like every other bad input."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.ClickException as e:
            click.echo(f"error: {one_line(e.format_message())}", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except click.Abort:
            click.echo("interrupted", err=True)
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)


def robot_value(ctx, param, value):
    """A --robot option's value: a file, or a shipped model by name (g1_23dof, g1_29dof_lock_waist)."""
    from cmr_deploy.core.robot_file import robot_file

    return robot_file(value) if value is not None else None


def motion_file_options(fn):
    """--motion and --motion-fps: a mimic policy's clip from a motion CSV (policy.motion_file), for every
    command that plays a clip."""
    fn = click.option("--motion-fps", type=float, help="The motion CSV's frames per second (it states none; an "
                      "npz states its own).")(fn)
    return click.option("--motion", type=click.Path(path_type=Path), help="A mimic policy's clip: a motion CSV "
                        "(root x y z, quaternion x y z w, the 29 joints in SDK order; a row per frame) or "
                        "BeyondMimic's npz.")(fn)


def command(**kw):
    """click.command with one-line usage errors and -h/--help."""
    return click.command(cls=OneLineCommand, context_settings={"help_option_names": ["-h", "--help"]}, **kw)


def one_line_errors(fn):
    """Turn CmrError (and a few expected OS errors) into `error: ...` and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except CmrError as e:
            click.echo(f"error: {e}", err=True)
            sys.exit(EXIT_BAD_INPUT)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            sys.exit(130)

    return wrapper


def config_options(cls, *others: tuple[str, type]):
    """click options made from configuration dataclass `cls`'s option fields (`core.options`), each named
    after its field and defaulting to None, so that what was not given keeps the configuration's own
    default, which its help names (with `others`' where one of them, (label, class), shares the flag
    with another default). The ranges are the configuration's to check."""
    from cmr_deploy.core.options import flag, options

    def shown(name: str, default) -> str:
        alt = [f"{label}: {g.default}" for label, other in others for g, p in options(other)
               if flag(g, p) == name and g.default != default]
        return f"[default: {'; '.join([str(default), *alt])}]"

    def deco(fn):
        for f, o in reversed(options(cls)):
            name = flag(f, o)
            help_ = f"{o.help} {shown(name, f.default)}".strip()
            if isinstance(f.default, bool):
                fn = click.option(f"{name}/--no-{name[2:]}", f.name, default=None, help=help_)(fn)
            else:
                kind = click.Choice(o.choices) if o.choices else type(f.default)
                fn = click.option(name, f.name, type=kind, default=None, help=help_)(fn)
        return fn

    return deco
