"""Subcommands of ``chute``: each loads, computes, then writes."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from chutecli.cli.main import cli, domain_errors, progress_printer
from chutecli.cli.options import (
    case_argument,
    cases_argument,
    deprecated_engine_path,
    liggghts_option,
    np_option,
    out_option,
    views_option,
    overwrite_option,
    steady_from_option,
    timeout_option,
)
from chutecli.io import output_folder

log = logging.getLogger("chutecli")


@cli.command()
@case_argument
@domain_errors
def check(case: Path) -> None:
    """Validate CASE (and its recordings) without computing anything else.

    Exit status 0 when the case is valid, 2 with a one-line message naming the file,
    the key and what was expected when it is not.
    """
    from chutecli.predict.transfer import check_runnable
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    loaded = load_case(case)
    recs = load_recordings(loaded)
    check_runnable(loaded)
    parts = [p for p in ("hood", "spoon", "receiving_conveyor") if getattr(loaded, p) is not None]
    click.echo(
        f"{case}: valid - {loaded.name!r}; "
        f"{', '.join(parts) if parts else 'trajectory only'}; {len(recs)} recording(s)"
    )


@cli.command()
def methods() -> None:
    """List the trajectory methods with their references and validity limits."""
    from chutecli.physics.trajectory_methods import TRAJECTORY_METHODS

    for name, m in TRAJECTORY_METHODS.items():
        tag = " [reconstructed]" if m.reconstructed else ""
        drag = ", with air drag" if m.drag else ""
        click.echo(f"{name:16s} {m.label}{drag}{tag}")
        click.echo(f"{'':16s} {m.reference}")


@cli.command()
@case_argument
@out_option()
@click.option("--method", "method_names", multiple=True, help="Only this method (repeatable). Default: the case's list.")
@overwrite_option
@domain_errors
def trajectory(case: Path, out: Path, method_names: tuple[str, ...], overwrite: bool) -> None:
    """Discharge trajectories from the head pulley by every classic method.

    Writes OUT/trajectory.csv (method, stream, x_m, z_m in the pulley frame),
    OUT/trajectory.png (all methods, like the paper's Figure 8) and OUT/summary.json
    (regime and discharge angles per stream and method).
    """
    from chutecli.predict.trajectory import study_trajectories
    from chutecli.report.outputs import write_trajectory_outputs
    from chutecli.spec.loader import load_case

    loaded = load_case(case)
    study = study_trajectories(loaded, methods=list(method_names) or None)
    with output_folder(out, overwrite=overwrite) as folder:
        files = write_trajectory_outputs(study, folder)
    for line in study.describe():
        click.echo(line)
    _log_written(files, folder, out)
    click.echo(f"outputs in {out}")


def _log_written(files, folder: Path, out: Path) -> None:
    """Log the files written (in the folder that was swapped in at ``out``) by their final names."""
    for f in files:
        log.info("wrote %s", out / Path(f).relative_to(folder))


@cli.command()
@case_argument
@out_option()
@overwrite_option
@domain_errors
def flow(case: Path, out: Path, overwrite: bool) -> None:
    """Stream velocity through hood, free fall and spoon by Roberts' chute-flow model.

    Writes OUT/flow.csv (zone, theta_deg, v_mps, depth_m at every 1 deg and at the
    recordings' angles), OUT/flow.png against the recordings when the case has them,
    and OUT/summary.json with entry and exit velocities per zone and the design checks.
    """
    from chutecli.predict.transfer import predict_flow
    from chutecli.report.outputs import write_flow_outputs
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    loaded = load_case(case)
    recordings = load_recordings(loaded)
    result = predict_flow(loaded, recordings=recordings)
    with output_folder(out, overwrite=overwrite) as folder:
        files = write_flow_outputs(result, recordings, folder)
    for line in result.describe():
        click.echo(line)
    _log_written(files, folder, out)
    click.echo(f"outputs in {out}")


# ---------------------------------------------------------------------------- DEM
@cli.group()
def dem() -> None:
    """The DEM model of the transfer (LIGGGHTS): render, run, analyse."""


@dem.command("render")
@case_argument
@out_option()
@np_option
@overwrite_option
@domain_errors
def dem_render(case: Path, out: Path, n_procs: int, overwrite: bool) -> None:
    """Write the meshes (STL), the LIGGGHTS deck and geometry.pvd for CASE, without running.

    geometry.pvd opens in ParaView and shows every surface of the model, one block each.
    """
    from chutecli.dem.run import render_inputs
    from chutecli.spec.loader import load_case

    manifest = render_inputs(load_case(case), out, n_procs=n_procs, overwrite=overwrite)
    click.echo(f"deck {out / manifest.deck}: {manifest.n_steps} steps of {manifest.timestep_s:.3g} s; "
               f"meshes in {out / 'meshes'}; geometry {out / 'geometry.pvd'}")


@dem.command("run")
@case_argument
@out_option()
@np_option
@click.option("--hostfile", type=click.Path(dir_okay=False, path_type=Path), help="MPI hostfile for a cluster run.")
@liggghts_option
@timeout_option
@click.option("--analyse/--no-analyse", default=True, show_default=True, help="Reduce the dumps when the run ends.")
@overwrite_option
@deprecated_engine_path
@domain_errors
def dem_run(case: Path, out: Path, n_procs: int, hostfile: Path | None, liggghts: str | None, timeout_s: float | None,
            analyse: bool, overwrite: bool) -> None:
    """Run LIGGGHTS on CASE in OUT, with a progress bar; then reduce the dumps.

    The run is made beside OUT and put in its place when it succeeds; with --overwrite
    an earlier run in OUT stays whole until then. A failed run keeps its logs
    (screen.log, log.liggghts): in OUT when OUT was empty, else in OUT.failed (the
    message says which). Exit status 3 for a failed or stopped run.
    """
    import sys

    from chutecli.dem.engine import EngineProfile
    from chutecli.dem.run import run_dem
    from chutecli.spec.loader import load_case

    loaded = load_case(case)
    profile = EngineProfile.find(liggghts, n_procs=n_procs, hostfile=hostfile, timeout_s=timeout_s)
    try:
        manifest = run_dem(loaded, out, profile, overwrite=overwrite, on_progress=progress_printer())
    finally:
        if sys.stderr.isatty():
            click.echo("", err=True)
    click.echo(f"run finished in {manifest.wall_time_s:.1f} s wall time ({manifest.final_atoms} particles in the domain)")
    if analyse:
        _analyse(out)


@dem.command("analyse")
@click.argument("directory", type=click.Path(file_okay=False, exists=True, path_type=Path))
@steady_from_option
@domain_errors
def dem_analyse(directory: Path, steady_from_s: float | None) -> None:
    """Reduce a run's dumps: velocity by angle, trajectory envelope, mass balance.

    Writes DIRECTORY/dem_velocity.csv, dem_trajectory.csv, summary.json and
    particles.pvd with particles/*.vtu (the steady frames as a time series that ParaView
    opens, particles coloured by speed, zone or layer), and records them in
    DIRECTORY/run.json as this run's tables. A damaged run folder (dumps cut short,
    columns missing, run.json unreadable) is one line naming the file and the line,
    exit status 3.
    """
    _analyse(directory, steady_from_s)


def _analyse(directory: Path, steady_from_s: float | None = None) -> None:
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.report.outputs import write_dem_outputs

    result = reduce_run(directory, steady_from_s=steady_from_s)
    write_dem_outputs(result)
    s = result.summary()
    click.echo(f"steady from {result.steady_from_s:.2f} s to {result.steady_to_s:.2f} s ({result.n_frames_used} frames)")
    for zone, z in s["zones"].items():
        click.echo(f"  {zone}: {z['entry_v_avg_mps']:.3f} m/s at {z['entry_theta_deg']:g} deg -> "
                   f"{z['exit_v_avg_mps']:.3f} m/s at {z['exit_theta_deg']:g} deg ({z['samples']} samples)")
    mb = result.mass_balance
    click.echo(f"  mass: inserted {mb['inserted_kg']:.3f} kg, in domain {mb['in_domain_kg']:.3f}, "
               f"delivered {mb['delivered_kg']:.3f}, lost {mb['lost_kg']:.4f}")
    if "liner_maps" in s:
        click.echo(f"  {s['liner_maps']}")
    for w in result.warnings:
        click.echo(f"  warning: {w}")
    click.echo(f"outputs in {directory}")


@cli.command()
@click.argument("run", type=click.Path(file_okay=False, exists=True, path_type=Path))
@out_option()
@overwrite_option
@domain_errors
def view(run: Path, out: Path, overwrite: bool) -> None:
    """Draw the 3-D views of a run folder as PNG, off screen.

    transfer_3d.png: the surfaces with Roberts' stream and the trajectory methods (from the
    case.yaml the run keeps); dem_3d.png: the last DEM frame, particles coloured by speed;
    liners_3d.png: the liner map, when the run has one (liners.vtu). ParaView opens the
    run's geometry.pvd and particles.pvd for views of one's own.

    Example: chute view out/smoke --out out/smoke_views
    """
    from chutecli.io import atomic_write
    from chutecli.report.views import run_views

    with output_folder(out, overwrite=overwrite) as folder:
        views = run_views(run)
        files = [atomic_write(folder / f"{v.stem}.png", lambda p, b=v.png: p.write_bytes(b)) for v in views]
    for v in views:
        click.echo(f"{out / (v.stem + '.png')}: {v.title}")
    _log_written(files, folder, out)


# ---------------------------------------------------------------------------- comparison report
@cli.command()
@cases_argument
@out_option()
@click.option("--dem", "dem_dirs", multiple=True, metavar="DIR",
              help="DEM result directory of each case, in order (repeat once per case; NONE: no DEM for that case).")
@click.option("--run-dem", is_flag=True, help="Run DEM for every case into OUT/dem_<n> (LIGGGHTS), then compare.")
@liggghts_option
@np_option
@timeout_option
@click.option("--mu-e", "mu_e", multiple=True, type=click.FloatRange(0, 1.5, min_open=True),
              help="Add a Roberts variant with this constant equivalent friction (repeatable).")
@click.option("--wear-constant", "wear_constant", type=click.FloatRange(0, 1, min_open=True), metavar="M3_PER_J",
              help="Liner wear constant k [m³/J] for the liner section's wear life (none known for the paper's "
                   "materials: state its source with --wear-source).")
@click.option("--wear-source", default="not stated", show_default=True,
              help="Where the wear constant comes from, printed beside the wear life.")
@click.option("--liner-thickness", "liner_thickness_m", type=click.FloatRange(0, 1, min_open=True), default=0.006,
              show_default=True, metavar="M", help="Liner thickness to wear through [m] (the paper's 6 mm Polystone).")
@views_option
@overwrite_option
@domain_errors
def compare(cases: tuple[Path, ...], out: Path, dem_dirs: tuple[str, ...], run_dem: bool, liggghts: str | None,
            n_procs: int, timeout_s: float | None, mu_e: tuple[float, ...], wear_constant: float | None,
            wear_source: str, liner_thickness_m: float, views: bool, overwrite: bool) -> None:
    """Compare every method with the recordings of each case, in one HTML report.

    Per case and zone (hood, spoon, trajectory): Roberts (the case as written and each
    --mu-e variant), DEM (--dem or --run-dem) and every trajectory method against the
    recordings: RMSE, bias, exit error in percent, share inside the min-max band and
    standardised residuals. Writes OUT/report.html (self-contained), every plot as PNG,
    every table as CSV and OUT/summary.json.

    Example: chute compare cases/uow_hood_2mps_5tph.yaml --out out/report --mu-e 0.303
    """
    from chutecli.analysis.comparison import compare_operating_point
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.report.html import write_report
    from chutecli.report.liner_report import WearBasis
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    if dem_dirs and run_dem:
        raise click.UsageError("give either --dem (one per case) or --run-dem, not both")
    if dem_dirs and len(dem_dirs) != len(cases):
        raise click.UsageError(f"--dem is given {len(dem_dirs)} time(s) for {len(cases)} case(s): give it once per case "
                               "(NONE for a case without DEM)")
    loaded = [load_case(c) for c in cases]
    recordings = [load_recordings(c) for c in loaded]
    dems = [None if d.upper() == "NONE" else read_dem_results(Path(d)) for d in dem_dirs] or [None] * len(loaded)
    profile = None
    if run_dem:
        from chutecli.dem.engine import EngineProfile

        profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)
    with output_folder(out, overwrite=overwrite) as folder:
        if profile is not None:
            dems = [_run_and_reduce(case, folder / f"dem_{i}", out / f"dem_{i}", profile)
                    for i, case in enumerate(loaded, start=1)]
        ops = [compare_operating_point(i, case, recs, mu_e, dem)
               for i, (case, recs, dem) in enumerate(zip(loaded, recordings, dems), start=1)]
        wear = WearBasis(wear_constant, liner_thickness_m, wear_source) if wear_constant is not None else None
        files = write_report(ops, folder, views=views, wear=wear)
    for op in ops:
        for row in op.comparison.rows:
            if row.get("exit_error_pct") is not None and row.get("bins"):
                click.echo(f"{op.case.name} | {row['zone']} | {row['method']}: exit error {row['exit_error_pct']:+.1f} %, "
                           f"RMSE {row['rmse_mps']:.3f} m/s")
    _log_written(files, folder, out)
    click.echo(f"report {out / 'report.html'}")


def _run_and_reduce(case, directory: Path, shown: Path, profile):
    """Run DEM of ``case`` into ``directory`` (shown to the user as ``shown``), reduce it, read its tables."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.dem.run import run_dem
    from chutecli.report.outputs import write_dem_outputs

    click.echo(f"running DEM for {case.name} in {shown} ...", err=True)
    run_dem(case, directory, profile)
    write_dem_outputs(reduce_run(directory))
    return read_dem_results(directory)


@cli.command()
@cases_argument
@out_option()
@click.option("--dem", "dem_dirs", multiple=True, metavar="DIR",
              help="DEM result of each case, in order, as the baseline simulation (repeat once per case). "
                   "Default: Roberts' model and the discharge trajectory.")
@click.option("--effect", "effects", multiple=True, metavar="NAME",
              help="Only these candidate effects (repeatable). Default: the whole library.")
@click.option("--confirm-dem", is_flag=True,
              help="Re-run DEM of every case with the chosen effect switched on and show before and after.")
@click.option("--resolve", is_flag=True,
              help="After screening, run the best candidates in DEM at two or more values each, for every case, "
                   "and decide on the DEM responses (runs in OUT/resolve).")
@click.option("--resolve-top", default=3, show_default=True, type=click.IntRange(1, 6),
              help="Candidates resolved with DEM (accepted or within reach of the best fit).")
@click.option("--resolve-points", default=2, show_default=True, type=click.IntRange(1, 4),
              help="DEM values per candidate besides the baseline (2 or more: a quadratic emulator).")
@click.option("--jobs", default=1, show_default=True, type=click.IntRange(1, 64), help="DEM runs at once for --resolve.")
@click.option("--emit-jobs", is_flag=True, help="With --resolve: write the DEM runs as jobs (jobs.txt, slurm_array.sh "
                                                  "per case in OUT/resolve) instead of running them.")
@click.option("--collect", is_flag=True, help="With --resolve: read the finished runs of an earlier --emit-jobs in "
                                                "OUT/resolve (OUT is then rewritten around them).")
@np_option
@liggghts_option
@timeout_option
@views_option
@overwrite_option
@deprecated_engine_path
@domain_errors
def diagnose(cases: tuple[Path, ...], out: Path, dem_dirs: tuple[str, ...], effects: tuple[str, ...],
             confirm_dem: bool, resolve: bool, resolve_top: int, resolve_points: int, jobs: int, emit_jobs: bool,
             collect: bool, n_procs: int, liggghts: str | None, timeout_s: float | None, views: bool,
             overwrite: bool) -> None:
    """Locate where simulation and recordings part, name the physics left out, fit it.

    Uses every zone and operating point the CASES' recordings cover, jointly: an error
    model per bin, a scan for the mismatch (family-wise p-value), the library of
    candidate effects (air_drag, wall_friction, rolling_resistance, belt_slip,
    cohesion, stream_depth) fitted on the analytic surrogates, and a verdict from
    likelihood-ratio test, BIC, a held-out check and posterior probabilities from
    bench-based priors. With --resolve the best candidates are run in DEM and the
    verdict comes from their DEM responses. Reads only the case files, their
    recordings and the given DEM results.

    Writes OUT/diagnosis.json, OUT/report.html (the comparison report with a diagnosis
    section), residual and profile plots, and prints a plain-language summary. OUT is
    written beside itself and swapped in at the end: a failure leaves no partial outputs.

    Example: chute diagnose cases/uow_hood_2mps_5tph.yaml cases/uow_hood_2mps_28tph.yaml --out out/diagnosis
    """
    from chutecli.analysis.comparison import compare_operating_point
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.analysis.diagnosis import diagnose as run_diagnosis
    from chutecli.analysis.diagnosis import operating_points
    from chutecli.analysis.effects import EFFECTS
    from chutecli.report.diagnosis import diagnosis_plots, diagnosis_section, write_diagnosis
    from chutecli.report.html import write_report
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import check_diagnosable, load_recordings

    unknown = [e for e in effects if e not in EFFECTS]
    if unknown:
        raise click.BadParameter(f"unknown effect {unknown[0]!r} (known: {', '.join(EFFECTS)})", param_hint="--effect")
    if dem_dirs and len(dem_dirs) != len(cases):
        raise click.UsageError(f"--dem is given {len(dem_dirs)} time(s) for {len(cases)} case(s): give it once per case")
    loaded = [load_case(c) for c in cases]
    recordings = [load_recordings(c) for c in loaded]
    for recs in recordings:
        check_diagnosable(recs)
    dems = [read_dem_results(Path(d)) for d in dem_dirs] or [None] * len(loaded)
    ops = operating_points(loaded, recordings, dems)
    if (emit_jobs or collect) and not resolve:
        raise click.UsageError("--emit-jobs and --collect belong to --resolve")
    if emit_jobs and collect:
        raise click.UsageError("give --emit-jobs or --collect, not both")
    result = run_diagnosis(ops, list(effects) or None)

    profile = None
    if (confirm_dem or (resolve and not emit_jobs and not collect)):
        from chutecli.dem.engine import EngineProfile

        profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)

    # --collect rewrites OUT around the runs an earlier --emit-jobs left in OUT/resolve
    with output_folder(out, overwrite=overwrite or collect, seed_from_existing=("resolve",) if collect else ()) as folder:
        if resolve:
            from chutecli.analysis.resolve import apply_resolve, collect_resolve, run_resolve

            if collect:
                resolved = collect_resolve(result, folder / "resolve")
            else:
                resolved = run_resolve(result, folder / "resolve", profile=profile, jobs=jobs, n_procs=n_procs,
                                       top=resolve_top, points=resolve_points, emit_only=emit_jobs,
                                       overwrite=overwrite, say=lambda s: click.echo(s, err=True))
            if resolved is not None:
                apply_resolve(result, resolved)
        confirmation = None
        if confirm_dem and result.chosen() is not None:
            confirmation = _confirm(result, folder, out, profile)
        elif confirm_dem:
            click.echo("no single effect chosen: nothing to confirm with DEM", err=True)
        plots = diagnosis_plots(result)
        section = diagnosis_section(result, plots, confirmation)
        files = write_diagnosis(result, folder, plots, confirmation)
        compared = [compare_operating_point(i, case, recs, (), dem)
                    for i, (case, recs, dem) in enumerate(zip(loaded, recordings, dems), start=1)]
        files += write_report(compared, folder, section, views=views)
    for line in result.summary_lines:
        click.echo(line)
    if confirmation:
        for r in confirmation["rows"]:
            click.echo(f"  DEM with {confirmation['effect']}: {r['operating_point']} {r['zone']}: RMSE "
                       f"{r['rmse_before']:.3f} -> {r['rmse_after']:.3f} (RMS z {r['z_rms_before']:.2f} -> {r['z_rms_after']:.2f})")
    _log_written(files, folder, out)
    click.echo(f"verdict {result.verdict}; report {out / 'report.html'}")


def _confirm(result, folder: Path, out: Path, profile) -> dict:
    """``diagnose --confirm-dem``: DEM with the chosen effect, runs made in ``folder`` (to be ``out``)."""
    from chutecli.analysis.confirm import confirm_with_dem
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.dem.run import run_dem
    from chutecli.report.outputs import write_dem_outputs

    def run(case, directory):
        click.echo(f"running DEM for {case.name} in {out / Path(directory).relative_to(folder)} ...", err=True)
        run_dem(case, directory, profile)

    from chutecli.analysis.resolve import resolved_value

    chosen = result.chosen()
    value = resolved_value(result)  # the DEM stage's value when --resolve ran
    return confirm_with_dem(result, chosen.effect, chosen.value if value is None else value, folder, run,
                            lambda directory: write_dem_outputs(reduce_run(directory)))
