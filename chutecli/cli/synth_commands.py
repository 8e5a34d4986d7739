"""``chute synth``: recordings from a DEM run with an effect concealed in it (issue 5's proof).

The command runs DEM on the case with one effect of :data:`chutecli.analysis.effects.EFFECTS`
switched on (or none: a null) and a new insertion seed, samples the run the way the rig
records (:mod:`chutecli.analysis.synth`) and writes a folder that ``chute diagnose`` can be
given as if it came from a rig::

    DIR/case.yaml              the case as given (no effect, its own seed), naming the recordings
    DIR/recordings/*.csv       hood.csv, spoon.csv, trajectory.csv (the zones that were recorded)
    DIR/truth.json             SEALED: the effect, its value, the DEM overrides, seed, sampling
    DIR/dem/                   SEALED: the DEM run (deck, logs, dumps, its own case.yaml)

``truth.json`` and ``dem/`` say how the recordings were made; ``chute diagnose`` must never
read either (the proof would be void), and nothing in ``case.yaml`` or the recordings says
which effect was concealed.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import click

from chutecli.cli.main import cli, domain_errors, progress_printer
from chutecli.cli.options import (
    case_argument,
    liggghts_option,
    np_option,
    out_option,
    overwrite_option,
    steady_from_option,
    timeout_option,
)
from chutecli.errors import OptionError

#: ``--seed N`` becomes the DEM insertion seed DEM_SEED_BASE + DEM_SEED_STRIDE * N.  The deck
#: turns a seed into the next primes above max(seed, 10007) (LIGGGHTS wants primes above
#: 10000), so seeds 1, 2, 3 taken literally would all give the *same* insertion; spaced
#: 10 000 apart (far more than the span of the four primes a deck draws) every N gives its own.
DEM_SEED_BASE = 100_000
DEM_SEED_STRIDE = 10_000
#: Largest --seed, so that the DEM seed stays a 32-bit integer.
MAX_SEED = 200_000
#: Marker a synth run leaves in its DEM folder, so that --dem-from knows what it reuses.
DEM_MARKER = "synth_dem.json"
SEALED = ("SEALED: how the recordings next to this file were made. chute diagnose must never read this file "
          "(nor the dem/ folder): the verdict may depend on the case file and the recordings only.")


def dem_seed(seed: int) -> int:
    """The DEM insertion seed behind ``--seed`` (see :data:`DEM_SEED_BASE`)."""
    return DEM_SEED_BASE + DEM_SEED_STRIDE * int(seed)


def parse_effect(text: Optional[str]) -> Optional[tuple[str, float]]:
    """``NAME=VALUE`` into the effect's name and value; None for no effect.

    Raises
    ------
    OptionError
        Malformed text, an unknown name, or a value that is not a finite number.
    """
    from chutecli.analysis.effects import EFFECTS

    if text is None:
        return None
    names = ", ".join(EFFECTS)
    name, sep, value = (part.strip() for part in text.partition("="))
    if not sep or not name or not value:
        raise OptionError("--effect", f"expected NAME=VALUE with NAME one of {names} (e.g. air_drag=1.0), got {text!r}")
    if name not in EFFECTS:
        raise OptionError("--effect", f"unknown effect {name!r}: expected one of {names}")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not math.isfinite(number):
        raise OptionError("--effect", f"expected a finite number for {name} ({EFFECTS[name].parameter}), got {value!r}")
    return name, number


def effect_overrides(case, effect: Optional[tuple[str, float]]) -> dict[str, Any]:
    """The case changes that switch the effect on in the DEM deck ({} for no effect).

    Raises
    ------
    OptionError
        The value is outside the effect's search range, the effect cannot act on this
        case, or DEM has no switch for it.
    """
    from chutecli.analysis.effects import EFFECTS

    if effect is None:
        return {}
    name, value = effect
    e = EFFECTS[name]
    lo, hi = e.search_range(case)
    if not lo <= value <= hi:
        raise OptionError("--effect", f"expected {name}'s {e.parameter} within its search range {lo:g}..{hi:g} "
                          f"[{e.unit}] for this case, got {value:g}")
    why = e.inapplicable(case)
    if why:
        raise OptionError("--effect", f"{name} cannot act on this case: {why}")
    overrides = e.dem(case, value)
    if overrides is None:
        raise OptionError("--effect", f"DEM has no switch for {name}: {e.dem_note or 'no DEM model of it'}")
    return dict(overrides)


def _reused_truth(dem_from: Path, case, effect: Optional[tuple[str, float]]) -> dict:
    """What a reused DEM run was made with: from its synth marker, else as --effect states."""
    from chutecli.dem.engine import read_manifest
    from chutecli.errors import EngineError

    try:
        manifest = read_manifest(dem_from)
    except EngineError as exc:
        raise OptionError("--dem-from", str(exc)) from None
    if manifest.case_name != case.name:
        raise OptionError("--dem-from", f"{dem_from} is a run of case {manifest.case_name!r}, "
                          f"not of {case.name!r}")
    marker = dem_from / DEM_MARKER
    if marker.is_file():
        made = json.loads(marker.read_text())
        made_effect = None if made["effect"] == "none" else (made["effect"], float(made["value"]))
        if effect is not None and effect != made_effect:
            stated = "none" if made_effect is None else f"{made_effect[0]}={made_effect[1]:g}"
            raise OptionError("--effect", f"the reused run {dem_from} was made with {stated}; "
                              "leave --effect out to take it from the run")
        return {**made, "effect_source": f"{dem_from / DEM_MARKER}"}
    seed = None
    run_case = dem_from / "case.yaml"
    if run_case.is_file():
        import yaml

        seed = ((yaml.safe_load(run_case.read_text()) or {}).get("dem") or {}).get("seed")
    return {
        "effect": "none" if effect is None else effect[0],
        "value": None if effect is None else effect[1],
        "dem_overrides": effect_overrides(case, effect),
        "dem_seed": seed if seed is not None else case.dem.seed,
        "effect_source": "as stated by --effect (the reused run has no synth marker; not verified)"
        if effect is not None else "none stated (the reused run has no synth marker; not verified)",
    }


def _check_out(out: Path, dem_from: Optional[Path], overwrite: bool) -> None:
    from chutecli.io import check_output_folder

    if dem_from is not None and out.resolve() in (dem_from.resolve(), *dem_from.resolve().parents):
        raise OptionError("--dem-from", f"{dem_from} lies inside --out {out}: write the resampled recordings elsewhere")
    check_output_folder(out, overwrite=overwrite)


@dataclass
class SynthPlan:
    """Everything ``chute synth`` will do, checked before anything is written."""

    case: Any  # the loaded Case
    settings: Any  # SamplingSettings
    truth_run: dict  # effect, value, DEM overrides, insertion seed (and where they were read from)
    run_case: Any = None  # the case DEM runs (None: a reused run)
    profile: Any = None  # the EngineProfile (None: a reused run)


def _plan(case: Path, effect: Optional[str], seed: int, n_procs: int, n_per_bin: int,
          speed_noise_mps: Optional[float], dem_from: Optional[Path], liggghts: Optional[str],
          timeout_s: Optional[float]) -> SynthPlan:
    """Step 1: load and check everything that can be refused (exit 2 or 3) before any output exists."""
    from chutecli.analysis.synth import SamplingSettings
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides

    loaded = load_case(case)
    concealed = parse_effect(effect)
    settings = SamplingSettings(n_per_bin=n_per_bin, min_per_bin=min(SamplingSettings().min_per_bin, n_per_bin),
                                **({} if speed_noise_mps is None else {"speed_noise_mps": speed_noise_mps}))
    if dem_from is not None:
        return SynthPlan(loaded, settings, _reused_truth(dem_from, loaded, concealed))
    from chutecli.dem.deck import render_deck
    from chutecli.dem.engine import EngineProfile

    overrides = {**effect_overrides(loaded, concealed), "dem.seed": dem_seed(seed)}
    run_case = with_overrides(loaded, overrides)
    render_deck(run_case, n_procs=n_procs)  # a deck the effect makes invalid is refused now
    profile = EngineProfile.find(liggghts, n_procs=n_procs, timeout_s=timeout_s)
    truth_run = {"effect": "none" if concealed is None else concealed[0],
                 "value": None if concealed is None else concealed[1],
                 "dem_overrides": overrides, "dem_seed": dem_seed(seed)}
    return SynthPlan(loaded, settings, truth_run, run_case, profile)


def _run_dem(plan: SynthPlan, dem_dir: Path, shown: Path, seed: int, steady_from_s: Optional[float]):
    """Step 2 (a new run): DEM with the effect, marked and reduced before it is swapped in at ``dem_dir``."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.dem.run import run_dem
    from chutecli.io import write_json
    from chutecli.report.outputs import write_dem_outputs
    from chutecli.spec.overrides import write_case

    def finish(directory: Path, manifest) -> None:
        # run_dem copies the case *file* (the original); the run's own case is the changed one
        write_case(plan.run_case, directory / "case.yaml", header="SEALED: the case this DEM run simulated (effect "
                   "and seed included). chute diagnose must never read it.")
        write_json(directory / DEM_MARKER, {**plan.truth_run, "seed": seed}, stamp=False)

    click.echo(f"running DEM in {shown} ...", err=True)
    manifest = run_dem(plan.run_case, dem_dir, plan.profile, on_progress=progress_printer(), before_swap=finish)
    if sys.stderr.isatty():
        click.echo("", err=True)
    result = reduce_run(dem_dir, steady_from_s=steady_from_s, keep_samples=True)
    write_dem_outputs(result)
    return result, manifest.wall_time_s


def _sample(result, seed: int, settings, dem_dir: Path):
    """Step 3: record the run the way the rig records."""
    import numpy as np

    from chutecli.analysis.synth import synthesize
    from chutecli.errors import EngineError

    rec = synthesize(result, np.random.default_rng(seed), settings)
    if not rec.zones:
        raise EngineError(f"{dem_dir}: the run's steady window holds no liner-layer samples and no free stream "
                          "to record")
    return rec


def _write_recordings(plan: SynthPlan, rec, folder: Path) -> tuple[dict, list[dict]]:
    """Step 4: the recordings and the case that names them (what chute diagnose is given)."""
    from chutecli import __version__
    from chutecli.analysis.synth import write_recordings
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides, write_case

    header = [f"SYNTHETIC recording made by chute synth (chute {__version__}) from a DEM run of the case, "
              "sampled the way the rig records:", *plan.settings.describe(),
              "how the run was made is sealed in truth.json (chute diagnose never reads it)"]
    files = write_recordings(rec, folder / "recordings", header)
    recordings = [{"zone": zone, "file": f"recordings/{files[zone].name}", "label": f"synthetic {zone}"}
                  for zone in rec.zones]
    synthetic_case = with_overrides(plan.case, {"recordings": recordings})
    write_case(synthetic_case, folder / "case.yaml", recordings_from=folder, header=(
        f"Synthetic recordings made by chute synth (chute {__version__}) from a DEM run of this case.\n"
        "The case is the one chute synth was given, unchanged but for its recordings.\n"
        "How the recordings were made is sealed in truth.json; chute diagnose never reads it."))
    load_case(folder / "case.yaml")  # what was written must be what `chute check` accepts
    return files, recordings


def _truth(plan: SynthPlan, case: Path, seed: int, rec, recordings: list[dict], result, dem_dir: Path,
           dem_from: Optional[Path], wall: Optional[float], started: float, steady_from_s: Optional[float]) -> dict:
    """Step 5: the sealed record of how the recordings were made."""
    import numpy as np

    from chutecli.analysis.effects import EFFECTS
    from chutecli.analysis.synth import settings_record

    truth_run, loaded = plan.truth_run, plan.case
    e = EFFECTS.get(truth_run["effect"])
    return {
        "sealed": SEALED,
        "case": str(case),
        "effect": truth_run["effect"],
        "parameter": e.parameter if e else None,
        "unit": e.unit if e else None,
        "value": truth_run["value"],
        "null_value": e.null(loaded) if e else None,
        "physical_range": list(e.physical_range(loaded)) if e else None,
        "search_range": list(e.search_range(loaded)) if e else None,
        "dem_overrides": truth_run["dem_overrides"],
        "seed": seed,
        "dem": {
            "directory": str(dem_dir),
            "reused": dem_from is not None,
            "note": (f"the DEM run was REUSED from {dem_from}, not run: these recordings resample it with seed {seed}; "
                     "other recordings from the same run share its DEM realisation")
            if dem_from is not None else "run by this command with the overrides above",
            "insertion_seed": truth_run.get("dem_seed"),
            "effect_source": truth_run.get("effect_source", "this command"),
            "wall_time_s": wall,
            "synth_time_s": time.monotonic() - started,
            "steady_window_s": [result.steady_from_s, result.steady_to_s],
            "steady_window_given": steady_from_s is not None,
            "warnings": result.warnings,
        },
        "sampling": settings_record(plan.settings),
        "recordings": {zone: {"file": recordings[i]["file"],
                              "rows": int(rec.envelope.x_m.size if zone == "trajectory" else rec.tables[zone].theta_deg.size),
                              "readings": None if zone == "trajectory" else int(np.nansum(rec.tables[zone].n))}
                       for i, zone in enumerate(rec.zones)},
    }


@cli.command()
@case_argument
@out_option()
@click.option("--effect", metavar="NAME=VALUE",
              help="Effect to conceal in the DEM run, e.g. air_drag=1.0 (see chutecli/analysis/effects.py). "
                   "Default: none (a null: only the seed differs).")
@click.option("--seed", type=click.IntRange(1, MAX_SEED), default=1, show_default=True,
              help=f"Seeds the sampling and, as {DEM_SEED_BASE} + {DEM_SEED_STRIDE} x SEED, the DEM insertion.")
@np_option
@liggghts_option
@timeout_option
@click.option("--n-per-bin", type=click.IntRange(1, 10**6), default=14, show_default=True,
              help="Most distinct tracked particles per 5 deg bin (Table 2 counts 8-31).")
@click.option("--speed-noise-mps", type=click.FloatRange(0, 10), default=None,
              help="Tracking noise per velocity component [m/s]. Default: sqrt(2) x 0.5 mm / 5 ms = 0.141.")
@click.option("--dem-from", type=click.Path(file_okay=False, exists=True, path_type=Path),
              help="Reuse this DEM run directory instead of running (resample it with another --seed).")
@steady_from_option
@overwrite_option
@domain_errors
def synth(case: Path, out: Path, effect: Optional[str], seed: int, n_procs: int, liggghts: Optional[str],
          timeout_s: Optional[float], n_per_bin: int, speed_noise_mps: Optional[float], dem_from: Optional[Path],
          steady_from_s: Optional[float], overwrite: bool) -> None:
    """Synthetic recordings of CASE from a DEM run with an effect concealed in it.

    Runs DEM on CASE with --effect switched on (none: a null) and a new insertion seed,
    samples the run the way the rig records (a few tracked particles per 5 deg bin with
    tracking noise; the free stream's envelope read off a grid) and writes OUT/case.yaml
    (CASE unchanged but for its recordings, which name OUT/recordings/*.csv), the sealed
    OUT/truth.json (how they were made: chute diagnose never reads it) and the run in OUT/dem.

    Example: chute synth cases/diagnose/smoke_transfer.yaml --out out/synth/drag --effect air_drag=1.0 --seed 7
    """
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.io import output_folder, write_json

    started = time.monotonic()
    plan = _plan(case, effect, seed, n_procs, n_per_bin, speed_noise_mps, dem_from, liggghts, timeout_s)
    _check_out(out, dem_from, overwrite)
    with output_folder(out, overwrite=overwrite) as folder:
        if plan.run_case is not None:
            dem_dir = out / "dem"
            result, wall = _run_dem(plan, folder / "dem", dem_dir, seed, steady_from_s)
        else:
            dem_dir, wall = dem_from, None
            result = reduce_run(dem_dir, steady_from_s=steady_from_s, keep_samples=True)
        rec = _sample(result, seed, plan.settings, dem_dir)
        files, recordings = _write_recordings(plan, rec, folder)
        truth = _truth(plan, case, seed, rec, recordings, result, dem_dir, dem_from, wall, started, steady_from_s)
        write_json(folder / "truth.json", truth)
    for zone in rec.zones:
        click.echo(f"  {zone}: {truth['recordings'][zone]['rows']} rows -> {out / files[zone].relative_to(folder)}")
    click.echo(f"synthetic case {out / 'case.yaml'} (sealed: {out / 'truth.json'}, {dem_dir})")
