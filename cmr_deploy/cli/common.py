"""What every console script shares: one-line usage errors, exit code 2 for bad input, 130 on Ctrl-C."""

from __future__ import annotations

import functools
import sys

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
