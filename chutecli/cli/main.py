"""The ``chute`` command line: thin commands over the library.

Each command loads the case through :func:`chutecli.spec.loader.load_case`, calls the
domain code, and writes its outputs only once everything has been computed, so a bad
input never leaves a half-written or overwritten result behind.  Domain errors become
:class:`ChuteClickException` (exit status 2 for bad input) with a one-line message.
"""

from __future__ import annotations

import functools
import logging
import os
import sys
from pathlib import Path

import click

from chutecli import __version__
from chutecli.errors import ChuteError

log = logging.getLogger("chutecli")


#: Exit statuses of every command (documented in ``chute --help`` and docs/hardening-runs.md).
EXIT_STATUSES = {
    0: "success",
    1: "internal error (a bug): one line, the traceback in a log file it names",
    2: "bad input: a case, recordings or option value, or an output folder refused; nothing written",
    3: "engine or run failure: LIGGGHTS missing or failed, a run folder damaged; logs kept",
}
ERROR_LOG = "chute-error.log"


class ChuteClickException(click.ClickException):
    """A domain error shown as one line, with the error's own exit status."""

    def __init__(self, error: ChuteError | str, exit_code: int | None = None):
        super().__init__(str(error))
        self.exit_code = exit_code if exit_code is not None else error.exit_code


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def internal_error(exc: BaseException, folder: Path | None) -> ChuteClickException:
    """The one line shown for an unexpected exception; its traceback goes to a log file
    (``folder/chute-error.log`` when the command has an existing folder, else a temp file)."""
    import tempfile
    import traceback

    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    path = None
    if folder is not None and Path(folder).is_dir() and os.access(folder, os.W_OK):
        path = Path(folder) / ERROR_LOG
    try:
        if path is None:
            fd, name = tempfile.mkstemp(prefix="chute-error-", suffix=".log")
            os.close(fd)
            path = Path(name)
        path.write_text(f"chute {__version__}\n{' '.join(sys.argv)}\n\n{text}", encoding="utf-8")
        where = str(path)
    except OSError:
        where = "nowhere (the log could not be written)"
    message = _one_line(f"{type(exc).__name__}: {exc}")[:300]
    return ChuteClickException(f"internal error: {message}; details in {where}", exit_code=1)


def domain_errors(func):
    """Turn every error raised inside a command into one line and its exit status:
    :class:`ChuteError` its own status (2 or 3), anything unexpected an internal error (1)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except ChuteError as exc:
            raise ChuteClickException(exc) from None
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort, KeyboardInterrupt):
            raise
        except Exception as exc:  # noqa: BLE001 - the last line of defence: never a raw traceback
            folder = kwargs.get("out") or kwargs.get("directory")
            raise internal_error(exc, Path(folder) if folder else None) from None

    return wrapper


def _usage_line(exc: click.UsageError) -> ChuteClickException:
    """A usage error as one line (what is wrong, and the help to read), its exit status kept (2)."""
    where = exc.ctx.command_path if exc.ctx is not None else "chute"
    return ChuteClickException(f"{_one_line(exc.format_message())} (see '{where} --help')", exit_code=exc.exit_code)


class ChuteGroup(click.Group):
    """The root group: errors outside a command's body (a bad option, an option's callback,
    a bad option of chute itself) are one line too."""

    def parse_args(self, ctx, args):
        try:
            return super().parse_args(ctx, args)
        except getattr(click.exceptions, "NoArgsIsHelpError", ()):  # bare `chute`: the help, as click shows it
            raise
        except click.UsageError as exc:  # `chute --bogus`: click's usage, hint and error would be three lines
            raise _usage_line(exc) from None

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except ChuteError as exc:
            raise ChuteClickException(exc) from None
        except click.UsageError as exc:  # a bad option or argument of a command: one line, exit 2
            raise _usage_line(exc) from None
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort, KeyboardInterrupt):
            raise
        except Exception as exc:  # noqa: BLE001
            raise internal_error(exc, None) from None


# The shared options live in chutecli.cli.options; these names stay for the modules that import them here.
from chutecli.cli.options import case_argument, cases_argument, quiet_option, verbose_option  # noqa: E402,F401
from chutecli.cli.options import out_option as _out_option  # noqa: E402

out_option = _out_option()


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


@click.group(cls=ChuteGroup, context_settings={"help_option_names": ["-h", "--help"]},
             epilog="Exit status: " + "; ".join(f"{code} {what}" for code, what in EXIT_STATUSES.items()) + ".")
@click.version_option(__version__, prog_name="chute")
@verbose_option
@quiet_option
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
from chutecli.cli import design_commands  # noqa: E402,F401  (chute design)
