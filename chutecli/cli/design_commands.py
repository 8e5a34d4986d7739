"""``chute design``: hood and spoon synthesised from a brief (chutecli.design)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from chutecli.cli.main import cli, domain_errors
from chutecli.cli.options import case_argument, liggghts_option, np_option, out_option, overwrite_option, timeout_option
from chutecli.io import output_folder


@cli.command()
@case_argument
@out_option()
@click.option("--verify-dem", is_flag=True,
              help="Run the design in DEM (LIGGGHTS) at the envelope's corners, coarse-grained where valid, and read "
                   "the belt-speed and stall rules from the DEM tables (runs in OUT/dem, table OUT/dem_checks.csv).")
@np_option
@liggghts_option
@timeout_option
@overwrite_option
@domain_errors
def design(case: Path, out: Path, verify_dem: bool, n_procs: int, liggghts: str | None, timeout_s: float | None,
           overwrite: bool) -> None:
    """Design hood and spoon for CASE's conveyors, material and design: section.

    Optimises (scipy) the hood's and spoon's centres, radii and angles on Roberts'
    chute-flow and the trajectory models so that every rule of design.rules holds at
    every operating point of design.envelope (the worst case counts). Writes
    OUT/designed.yaml (a valid, commented case file; compromise.yaml and exit status 2
    when no design keeps every rule, the message naming the rule and by how much),
    OUT/checks.csv (every rule at every operating point, designed and given geometry),
    OUT/side_by_side.csv, OUT/pareto.csv, OUT/summary.json, OUT/design.png and
    OUT/speeds.png.

    Example: chute design cases/design/uow_rig.yaml --out out/design
    """
    from chutecli.design.outputs import write_design_outputs
    from chutecli.design.search import DesignInfeasible, design_transfer, infeasible_message, where
    from chutecli.errors import CaseError
    from chutecli.spec.loader import load_case

    from chutecli.io import check_output_folder

    check_output_folder(out, overwrite=overwrite)  # before minutes of search, not after
    loaded = load_case(case, check_recordings=False)
    if loaded.design is None:
        raise CaseError(case, "design", "missing: chute design needs a design: section (docs/design.md)")
    profile = None
    if verify_dem:
        from chutecli.dem.engine import EngineProfile

        profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)
    start = time.perf_counter()
    result = design_transfer(loaded, say=lambda s: click.echo(s, err=True))
    seconds = time.perf_counter() - start
    problem = infeasible_message(result)
    with output_folder(out, overwrite=overwrite) as folder:
        write_design_outputs(result, folder, seconds)
        verified = revised = None
        if profile is not None and problem is None:
            verified = _verify(result, folder, profile)
            revised = _revise_once(loaded, result, verified, folder, profile)
    e = result.chosen
    click.echo(f"{loaded.name}: {len(e.points)} operating points, {result.evaluations} designs evaluated "
               f"in {seconds:.1f} s")
    if e.hood is not None:
        h = e.hood
        click.echo(f"  hood: centre ({h.centre_m[0]:g}, {h.centre_m[1]:g}) m, R {h.radius_m:g} m, "
                   f"{h.theta_start_deg:g} -> {h.theta_end_deg:g} deg")
    s = e.spoon
    click.echo(f"  spoon: centre ({s.centre_m[0]:g}, {s.centre_m[1]:g}) m, R {s.radius_m:g} m, "
               f"{s.theta_start_deg:g} -> {s.theta_end_deg:g} deg")
    for rule, (r, p) in e.worst().items():
        click.echo(f"  {rule}: {'ok' if r.ok else 'BROKEN'} - worst {r.value:.3g} (limit {r.limit:.3g}) {where(rule, p, r.note)}")
    if verified is not None:
        for row in verified.to_dict("records"):
            click.echo(f"  DEM at {row['belt_speed_mps']:g} m/s, {row['feed_rate_tph']:g} t/h (k = {row['coarse_graining']:g}): "
                       f"spoon exit {row['dem_exit_mps']:.2f} ± {row['dem_exit_half_interval_mps']:.2f} m/s "
                       f"({row['samples']:.0f} samples, {row['dem_exit_interval']}"
                       + (f", {row['dem_exit_batches']:.0f} batches, {row['dem_exit_effective_samples']:.0f} effective"
                          if row['dem_exit_interval'] == "batch means" else "") + ") against "
                       f"Roberts {row['roberts_exit_mps']:.2f}; belt speed rule "
                       f"{'ok' if row['dem_exit_vs_belt_speed_ok'] else 'BROKEN'}, "
                       f"{'no stall' if row['dem_no_stall'] else 'STALL'}, "
                       f"{100 * row['spilled_share']:.1f} % of the mass spilled")
    if revised is not None:
        click.echo(f"  {revised}")
    if problem is not None:
        raise DesignInfeasible(f"{problem}; the best compromise is in {out}"
                               + ("; --verify-dem not run" if profile is not None else ""))
    click.echo(f"outputs in {out}")


def _verify(result, folder: Path, profile):
    """--verify-dem: the corners in DEM, each reduced like ``chute dem run``; the table in dem_checks.csv."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.dem.run import run_dem
    from chutecli.design.verify import verify_with_dem
    from chutecli.errors import EngineError
    from chutecli.io import write_csv
    from chutecli.report.outputs import write_dem_outputs

    def run(case, directory):
        run_dem(case, directory, profile)
        try:
            reduced = reduce_run(directory, keep_samples=True)
        except EngineError as exc:
            # a short verification run may not level off by the reduction's test: read its second half,
            # as `chute dem analyse --steady-from` would (the tables' summary.json carries the warning)
            click.echo(f"warning: {exc}; reading from {case.dem.duration_s / 2:g} s instead", err=True)
            reduced = reduce_run(directory, steady_from_s=case.dem.duration_s / 2, keep_samples=True)
        write_dem_outputs(reduced)
        spoon = reduced.layer_samples.get("spoon")
        if spoon is not None:  # the exit bin's interval is read from them (batch means); kept beside the tables
            write_csv(directory / "spoon_layer_samples.csv", spoon)
        return spoon

    table = verify_with_dem(result, folder, run, read_dem_results, say=lambda s: click.echo(s, err=True))
    write_csv(folder / "dem_checks.csv", table)
    return table


def _revise_once(brief, result, table, folder: Path, profile):
    """Where DEM's spoon exit speed differs from Roberts' beyond DEM's interval: Roberts refitted at those
    corners, the design searched again (OUT/revised/) and run in DEM once more; never a second revision."""
    import json

    from chutecli.design.outputs import write_design_outputs
    from chutecli.design.search import design_transfer, infeasible_message
    from chutecli.design.verify import revised_brief, revision
    from chutecli.io import write_text

    rev = revision(result.case, table)
    if rev is None:
        return "DEM agrees with Roberts at every corner within its interval: design not revised"
    click.echo(rev.describe(), err=True)
    start = time.perf_counter()
    again = design_transfer(revised_brief(brief, rev), say=lambda s: click.echo(s, err=True))
    write_design_outputs(again, folder / "revised", time.perf_counter() - start)
    write_text(folder / "revised" / "revision.json", json.dumps(rev.__dict__, indent=1) + "\n")
    problem = infeasible_message(again)
    if problem is not None:
        return f"{rev.describe()}; no revised design keeps every rule: {problem}"
    rechecked = _verify(again, folder / "revised", profile)
    ok = rechecked[["dem_exit_vs_belt_speed_ok", "dem_no_stall", "dem_contained"]].all(axis=None)
    return (f"{rev.describe()}; the revised design (OUT/revised) in DEM: "
            f"{'every DEM check kept' if ok else 'DEM checks still broken'} (OUT/revised/dem_checks.csv)")

