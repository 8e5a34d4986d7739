"""The ``chute`` command line: thin commands over the library.

Each command loads the case through :func:`chutecli.spec.loader.load_case`, calls the
domain code, and writes its outputs only once everything has been computed, so a bad
input never leaves a half-written or overwritten result behind.  Domain errors become
:class:`ChuteClickException` (exit status 2 for bad input) with a one-line message.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

import click

from chutecli import __version__
from chutecli.errors import ChuteError

log = logging.getLogger("chutecli")


class ChuteClickException(click.ClickException):
    """A domain error shown as one line, with the error's own exit status."""

    def __init__(self, error: ChuteError):
        super().__init__(str(error))
        self.exit_code = error.exit_code


def domain_errors(func):
    """Turn :class:`ChuteError` raised inside a command into a click error."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except ChuteError as exc:
            raise ChuteClickException(exc) from None

    return wrapper


# Shared options, defined once so that every command spells them alike.
case_argument = click.argument("case", type=click.Path(dir_okay=False, path_type=Path))
cases_argument = click.argument("cases", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
out_option = click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder for the outputs (created if missing).",
)


def progress_printer():
    """An ``on_progress`` callback for engine runs: one updating line on a terminal,
    a line per tenth of the run otherwise (logs stay readable)."""
    import sys

    tty = sys.stderr.isatty()
    shown = {"tenth": -1}

    def show(progress) -> None:
        if tty:
            click.echo("\r" + progress.line(), nl=False, err=True)
        elif int(10 * progress.fraction) > shown["tenth"]:
            shown["tenth"] = int(10 * progress.fraction)
            click.echo(progress.line(), err=True)

    return show


def _configure_logging(verbose: int, quiet: int) -> None:
    level = logging.WARNING - 10 * verbose + 10 * quiet
    logging.basicConfig(level=max(level, logging.DEBUG), format="%(levelname)s: %(message)s")
    log.setLevel(max(level, logging.DEBUG))


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="chute")
@click.option("-v", "--verbose", count=True, help="More messages (repeat for debug output).")
@click.option("-q", "--quiet", count=True, help="Fewer messages (errors only with -q).")
def cli(verbose: int, quiet: int) -> None:
    """Design hood-and-spoon belt-conveyor transfers from one YAML case file.

    One YAML case file describes the material, the feed conveyor and head pulley, the
    hood, the spoon, the receiving conveyor and, optionally, rig recordings. From it
    chute predicts the discharge trajectory by every classic method and the stream
    velocity through hood, free fall and spoon with Roberts' chute-flow model.

    Examples:

      chute check cases/uow_hood_2mps_5tph.yaml

      chute trajectory cases/uow_trajectory_5mps.yaml --out out/traj

      chute flow cases/uow_hood_2mps_5tph.yaml --out out/flow
    """
    _configure_logging(verbose, quiet)


from chutecli.cli import commands  # noqa: E402,F401  (registers the subcommands)
from chutecli.cli import synth_commands  # noqa: E402,F401  (chute synth)
from chutecli.cli import calibrate_commands  # noqa: E402,F401  (registers calibrate, bench, sweep)
