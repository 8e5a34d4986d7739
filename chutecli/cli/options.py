"""Options shared by the commands, defined once so that every command spells and checks them alike.

One vocabulary: ``--liggghts PATH`` is the LIGGGHTS executable on every command that can
run it (default ``$CHUTE_LIGGGHTS``, then ``liggghts`` on PATH); ``--model roberts|dem``
is the choice of model (sweep); ``TEST`` is the bench test, the first argument of both
``chute bench`` and ``chute calibrate``.  The old spellings (``--engine PATH`` on dem run
and diagnose, ``--engine roberts|dem`` on sweep) are accepted for this release only,
hidden from the help, with a warning.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import click

#: The bench tests (chutecli.calibrate.bench builds their geometries).
BENCH_TESTS = ("slump", "hopper")
MODELS = ("roberts", "dem")


def _out_path(ctx, param, value):
    if value is not None and str(value).strip() in ("", "."):
        raise click.BadParameter("expected a folder for the outputs, got an empty path (or '.')")
    return value


def _finite_positive(ctx, param, value):
    if value is not None and not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"expected a finite number of seconds > 0, got {value!r}")
    return value


def _finite_non_negative(ctx, param, value):
    if value is not None and not (math.isfinite(value) and value >= 0):
        raise click.BadParameter(f"expected a finite number >= 0, got {value!r}")
    return value


case_argument = click.argument("case", type=click.Path(dir_okay=False, path_type=Path))
cases_argument = click.argument("cases", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
test_argument = click.argument("test", type=click.Choice(BENCH_TESTS))


def out_option(required: bool = True):
    return click.option("--out", "out", required=required, type=click.Path(file_okay=False, path_type=Path),
                        callback=_out_path,
                        help="Folder for the outputs (created if missing; refused if it holds files, "
                             "unless --overwrite).")


overwrite_option = click.option("--overwrite", is_flag=True,
                                help="Replace the results already in --out (the new ones are made beside them "
                                     "and swapped in only when the command succeeds).")
np_option = click.option("--np", "n_procs", type=click.IntRange(1, 4096), default=1, show_default=True,
                         help="MPI processes per LIGGGHTS run (mpirun is used above 1).")
jobs_option = click.option("--jobs", type=click.IntRange(1, 256), default=1, show_default=True,
                           help="Independent runs at once on this machine.")
liggghts_option = click.option("--liggghts", "liggghts", type=str, default=None, metavar="PATH",
                               help="LIGGGHTS executable (default: $CHUTE_LIGGGHTS, then 'liggghts' on PATH).")
timeout_option = click.option("--timeout", "timeout_s", type=float, default=None, callback=_finite_positive,
                              metavar="SECONDS", help="Stop each engine run after this much wall-clock time.")
steady_from_option = click.option("--steady-from", "steady_from_s", type=float, default=None,
                                  callback=_finite_non_negative, metavar="SECONDS",
                                  help="Start of the steady window [s] (default: found from the flow).")
model_option = click.option("--model", "model", type=click.Choice(MODELS), default="roberts", show_default=True,
                            help="roberts: the analytic chute-flow model; dem: LIGGGHTS runs reduced to tables.")


def deprecated_engine_path(func):
    """Accept ``--engine PATH`` (hidden) as the old spelling of ``--liggghts PATH``, with a warning."""

    @click.option("--engine", "deprecated_engine", type=str, default=None, hidden=True)
    @functools.wraps(func)
    def wrapper(*args, deprecated_engine=None, **kwargs):
        if deprecated_engine is not None:
            click.echo("warning: --engine PATH is deprecated and goes in the next release; use --liggghts PATH",
                       err=True)
            if kwargs.get("liggghts") is None:
                kwargs["liggghts"] = deprecated_engine
        return func(*args, **kwargs)

    return wrapper


def deprecated_engine_model(func):
    """Accept ``--engine roberts|dem`` (hidden) as the old spelling of ``--model``, with a warning."""

    @click.option("--engine", "deprecated_engine", type=click.Choice(MODELS), default=None, hidden=True)
    @functools.wraps(func)
    def wrapper(*args, deprecated_engine=None, **kwargs):
        if deprecated_engine is not None:
            click.echo("warning: sweep --engine roberts|dem is deprecated and goes in the next release; "
                       "use --model roberts|dem", err=True)
            kwargs["model"] = deprecated_engine
        return func(*args, **kwargs)

    return wrapper


views_option = click.option("--views/--no-views", "views", default=True, show_default=True, envvar="CHUTE_VIEWS",
                            show_envvar=True,
                            help="Open the report's geometry section with off-screen 3-D views of the transfer and "
                                 "of the DEM frame (a few seconds each).")
verbose_option = click.option("-v", "--verbose", count=True,
                              help="More messages on stderr: -v also lists every file written and what runs; "
                                   "-vv adds debug output.")
quiet_option = click.option("-q", "--quiet", count=True,
                            help="Fewer log messages on stderr: -q hides warnings, -qq also errors logged on the "
                                 "way. A command's results and its final error line are printed at any level.")
