"""``chute calibrate``, ``chute bench`` and ``chute sweep``: thin commands over chutecli.calibrate."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Optional

import click

from chutecli.cli.main import cli, domain_errors
from chutecli.cli.options import (
    case_argument,
    deprecated_engine_model,
    jobs_option,
    liggghts_option,
    model_option,
    np_option,
    out_option,
    overwrite_option,
    test_argument,
    timeout_option,
)

log = logging.getLogger("chutecli")


def _say(text: str) -> None:
    click.echo(text, err=True)


def _assignments(values: tuple[str, ...], option: str) -> dict:
    from chutecli.spec.overrides import parse_assignment

    out = {}
    for text in values:
        try:
            key, items = parse_assignment(text)
        except ValueError as exc:
            raise click.UsageError(f"{option}: {exc}") from None
        if key in out:
            raise click.UsageError(f"{option}: {key} given twice")
        out[key] = items
    return out


# ---------------------------------------------------------------------------- calibrate
@cli.command()
@test_argument
@case_argument
@click.option("--measured", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Measured quantities: CSV (quantity,value,uncertainty) or YAML.")
@out_option()
@click.option("--profile", "profile_csv", type=click.Path(dir_okay=False, path_type=Path),
              help="Side-image edge points of the measured heap (CSV x_m,z_m): adds its angle of repose.")
@click.option("--parameter", default="material.rolling_friction", show_default=True,
              help="Key path of the parameter: material.rolling_friction, material.restraint (the paper's), "
                   "material.particle_friction, material.restitution or liners.<name>.wall_friction.")
@click.option("--values", help="Bracketing values V1,V2[,V3...] (default 0,0.25,0.5 for rolling friction, "
                                "0,1 for restraint).")
@click.option("--seeds", type=click.IntRange(1, 20), default=3, show_default=True,
              help="Runs of every bracketing value, each with another seed: their spread enters the uncertainty.")
@click.option("--refine", type=click.IntRange(0, 10), default=2, show_default=True,
              help="Values the adaptive bracket may add where the answer lies (each run at every seed).")
@click.option("--cache", type=click.Path(file_okay=False, path_type=Path),
              help="Folder of earlier bench runs by deck hash: a deck run before is taken from it, not run again.")
@click.option("--fit", type=click.Choice(["auto", "local", "linear", "quadratic"]), default="auto", show_default=True,
              help="auto: 2 values interpolate, more: local (lines between neighbouring values); "
                   "linear, quadratic: least squares.")
@jobs_option
@np_option
@liggghts_option
@timeout_option
@click.option("--confirm/--no-confirm", default=True, show_default=True, help="Run the test at the calibrated value.")
@click.option("--reanalyse", is_flag=True,
              help="Measure the runs already in OUT/runs again and redo the analysis (no new bracketing runs).")
@overwrite_option
@domain_errors
def calibrate(test: str, case: Path, measured: Path, out: Path, profile_csv: Optional[Path], parameter: str,
              values: Optional[str], seeds: int, refine: int, cache: Optional[Path], fit: str,
              jobs: int, n_procs: int, liggghts: Optional[str], timeout_s: Optional[float], confirm: bool,
              reanalyse: bool, overwrite: bool) -> None:
    """Calibrate the DEM material against bench test TEST (slump or hopper) on CASE.

    Runs the test at bracketing values of one parameter (by default the rolling
    friction mu_r, each value with --seeds seeds, the bracket refined where the answer
    lies), finds for each measured quantity the value that reproduces it, combines them
    (weighted by each quantity's uncertainty and run-to-run spread over its
    sensitivity), prints the smallest parameter change the quantities resolve and the
    95 % interval, confirms with one more run and writes the calibrated case into OUT,
    never over the input.

    slump: a tube on a belt, filled, lifted; heap diameter, height and time to form it
    (the paper: 63 % restraint, 8.5 % error). hopper: a hopper discharging onto a belt;
    heap diameter, height, time to form it and discharge time (the paper: 88 %
    restraint, 5.2 % error).

    Example: chute calibrate slump cases/calibration/uow_pellets_slump.yaml
    --measured cases/calibration/uow_pellets_slump_measured.csv --out out/calibrate_slump
    """
    from chutecli.calibrate.measured import load_measured, with_profile
    from chutecli.calibrate.procedure import calibrate as run_calibration
    from chutecli.dem.engine import EngineProfile
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import parse_value

    loaded = load_case(case)
    meas = load_measured(measured, test)
    if profile_csv is not None:
        meas = with_profile(meas, profile_csv)
    vals = None
    if values:
        vals = []
        for text in values.split(","):
            v = parse_value(text.strip())
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise click.UsageError(f"--values: expected numbers separated by commas, got {values!r}")
            vals.append(float(v))
    profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)
    result = run_calibration(loaded, test, meas, out, profile, parameter=parameter, values=vals, kind=fit, jobs=jobs,
                             confirm=confirm, overwrite=overwrite, reanalyse=reanalyse, seeds=seeds, refine=refine,
                             cache=cache, say=_say)
    for line in result.describe():
        click.echo(line)
    click.echo(f"calibrated case {result.calibrated_case}; outputs in {out}")


# ---------------------------------------------------------------------------- bench
@cli.command()
@test_argument
@case_argument
@out_option()
@click.option("--set", "assignments", multiple=True, metavar="KEY=VALUE",
              help="Run the case with this key changed (repeatable), e.g. --set material.restraint=0.63.")
@click.option("--measured-out", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the measured quantities as a CSV that chute calibrate reads.")
@click.option("--profile-out", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the heap's side-image edge points (x_m,z_m) for chute calibrate --profile "
                   "(the angle of repose is then left out of --measured-out).")
@np_option
@liggghts_option
@timeout_option
@overwrite_option
@domain_errors
def bench(test: str, case: Path, out: Path, assignments: tuple[str, ...], measured_out: Optional[Path],
          profile_out: Optional[Path], n_procs: int, liggghts: Optional[str], timeout_s: Optional[float],
          overwrite: bool) -> None:
    """Run one bench test (slump or hopper) on CASE and measure it as the rig would.

    Writes the run (deck, meshes, dumps, logs), OUT/bench.json (heap diameter, height,
    time to form it, discharge time) and OUT/heap_series.csv (the heap in every dump).
    """
    from chutecli.calibrate.bench import run_bench
    from chutecli.calibrate.measure import measure_run, write_measurement
    from chutecli.calibrate.measured import write_measured_csv, write_profile_csv
    from chutecli.dem.engine import EngineProfile
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides

    loaded = load_case(case)
    changes = _assignments(assignments, "--set")
    over = {}
    for key, items in changes.items():
        if len(items) != 1:
            raise click.UsageError(f"--set: {key} takes one value")
        over[key] = items[0]
    if over:
        loaded = with_overrides(loaded, over)
    for option, path in (("--measured-out", measured_out), ("--profile-out", profile_out)):
        if path is not None and path.exists() and not overwrite:
            raise click.UsageError(f"{option}: {path} exists; pass --overwrite to replace it")
    profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)
    manifest = run_bench(loaded, test, out, profile, overwrite=overwrite)
    result = measure_run(out)
    write_measurement(result)
    click.echo(f"{test} run finished in {manifest.wall_time_s:.1f} s wall time; filled {result.fill_mass_kg:.4g} kg")
    for k, v in result.quantities.items():
        click.echo(f"  {k}: {v:.4g}")
    for f in result.flags:
        click.echo(f"  note: {f}")
    command = " ".join(["chute bench", test, str(case), "--out", str(out)] + [f"--set {a}" for a in assignments])
    if measured_out is not None:
        write_measured_csv(result, measured_out, command=command,
                           leave_out=("angle_of_repose_deg",) if profile_out is not None else ())
        click.echo(f"measured quantities in {measured_out}")
    if profile_out is not None:
        write_profile_csv(result, profile_out, command=command)
        click.echo(f"side-image edge points in {profile_out}")
    click.echo(f"outputs in {out}")


# ---------------------------------------------------------------------------- sweep
@cli.command()
@click.argument("case", required=False, type=click.Path(dir_okay=False, path_type=Path))
@out_option(required=False)
@click.option("--vary", "vary", multiple=True, metavar="KEY=V1,V2,...",
              help="Vary a case key over these values (repeatable: the Cartesian product).")
@click.option("--design", type=click.Path(dir_okay=False, path_type=Path),
              help="A listed design instead: CSV with one run per row (columns = key paths), or YAML.")
@model_option
@jobs_option
@np_option
@liggghts_option
@timeout_option
@click.option("--emit-jobs", is_flag=True,
              help="Write one self-contained command per run and a SLURM array script into OUT; run nothing.")
@click.option("--collect", "collect_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Gather the results of a sweep whose runs were made elsewhere (see --emit-jobs).")
@overwrite_option
@deprecated_engine_model
@domain_errors
def sweep(case: Optional[Path], out: Optional[Path], vary: tuple[str, ...], design: Optional[Path], model: str, jobs: int,
          n_procs: int, liggghts: Optional[str], timeout_s: Optional[float], emit_jobs: bool, collect_dir: Optional[Path],
          overwrite: bool) -> None:
    """Run CASE over a set of changed keys and tabulate the outputs (the paper's Table 3 study).

    Writes OUT/sweep.csv (one row per run: the varied values, entry and exit of the hood
    and spoon), OUT/sweep_velocity.csv (speed against angle, every run), one PNG per
    output, and each run's own tables in OUT/runs/<run>/.

    Example: chute sweep cases/dem/uow_hood_table3_test2.yaml --vary material.particle_friction=0.222,0.966
    --vary liners.polystone.wall_friction=0.282,0.35,0.45 --out out/sweep
    """
    from chutecli.calibrate import sweep as sw

    if collect_dir is not None:
        if case is not None or vary or design or emit_jobs:
            raise click.UsageError("--collect DIR takes no CASE, --vary, --design or --emit-jobs")
        result = sw.collect(collect_dir)
        _report_sweep(result, collect_dir)
        return
    if case is None:
        raise click.UsageError("give CASE (or --collect DIR)")
    if out is None:
        raise click.UsageError("give --out DIR")
    if bool(vary) == bool(design):
        raise click.UsageError("give either --vary KEY=V1,V2 (repeatable) or --design FILE")
    from chutecli.spec.loader import load_case

    loaded = load_case(case)
    runs = sw.design_from_file(design, loaded) if design else sw.cartesian(_assignments(vary, "--vary"))
    plan = sw.plan_sweep(loaded, runs, engine=model, n_procs=n_procs)
    from chutecli.io import output_folder

    if emit_jobs:
        with output_folder(out, overwrite=overwrite) as folder:
            sw.emit_jobs(plan, folder, overwrite=True)
        files = {"commands": out / sw.JOBS, "slurm": out / sw.SLURM}
        click.echo(f"{len(plan.runs)} run(s) written as jobs: {files['commands']} (one command per line), "
                   f"{files['slurm']} (sbatch); gather with: chute sweep --collect {out}")
        return
    profile = None
    if model == "dem":
        from chutecli.dem.engine import EngineProfile

        profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)
    # Written beside OUT and swapped in when every run has been tried: an interrupted or
    # crashed sweep leaves OUT as it was (failed runs are results: they are in sweep.csv).
    with output_folder(out, overwrite=overwrite) as folder:
        result = sw.run_sweep(plan, folder, profile=profile, jobs=jobs, overwrite=True, say=_say, shown=out)
    result.out = out
    _report_sweep(result, out)


def _report_sweep(result, out: Path) -> None:
    for line in result.describe():
        click.echo(line)
    click.echo(f"outputs in {out}")
    failed = [r for r in result.rows if r["status"] != "ok"]
    if failed:
        from chutecli.errors import EngineError

        raise EngineError(f"{len(failed)} of {len(result.rows)} run(s) failed: see {out / 'sweep.csv'}")
