"""How much chute's DEM tables move under what recordings cannot pin down (issue 10, item 3).

    python benchmarks/structural_uncertainty.py [--cases CASE ...] [--out DIR] [--seeds 2] [--fresh]
                                                [--record cases/diagnose/results/structural]

For each case (default: the two smoke operating points ``cases/diagnose/smoke_transfer*.yaml``)
this runs, with ``--np 1`` through the sweep machinery (:mod:`chutecli.calibrate.sweep`,
engine ``dem``):

* ``base`` - the case as written;
* ``seed_K`` - the same deck with another insertion seed (``dem.seed``): the DEM's own
  scatter, against which every other change is judged;
* ``mesh`` - coarser facets (``dem.chord_tolerance`` 0.05 -> 0.25 of a particle diameter,
  ``dem.max_facet_deg`` 1 -> 4);
* ``timestep`` - half the time step (``dem.timestep_fraction`` x 0.5);
* ``insertion`` - a longer feed belt before the pulley (``dem.feed_length_m`` x 2): the
  particles settle on the belt longer after insertion;
* ``layer`` - no new run: the base run's dumps re-reduced with a liner layer two particle
  diameters deep instead of one (``reduce_run(layer_depth_m=...)``).

Each variant's speed table is compared with the base run's, bin by bin, per zone and per bin
position in flow order: ``entry`` (the first two bins the stream meets), ``exit`` (the last
bin) and ``interior`` (the rest); the envelope per limit.  The **structural share** of a
class is the RMS relative difference over the non-seed variants with the seed scatter (the
RMS over seed pairs, divided by sqrt(2) for a single run's deviation) removed in quadrature
(floored at 0): what a different but equally defensible set-up of the same transfer
changes beyond chance.

The record (``--record``, default ``cases/diagnose/results/structural``) gets
``structural.json`` (the per-class shares the error model reads,
:func:`chutecli.analysis.uncertainty.structural_sigma`), ``bins.csv`` (every compared bin)
and ``command.txt``.  The model-form term of an analytic baseline comes from
:func:`model_form` over the shipped full-scale DEM results (``cases/dem/results``), written to
``model_form.json`` in the same folder.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DEFAULT_CASES = ("cases/diagnose/smoke_transfer.yaml", "cases/diagnose/smoke_transfer_10tph.yaml")
DEFAULT_RECORD = ROOT / "cases" / "diagnose" / "results" / "structural"
#: The shipped full-scale DEM results whose case files Roberts and the trajectory methods
#: are compared against for the model-form term (each result's run.json names its case).
MODEL_FORM_RESULTS = ("uow_hood_table3_test2", "uow_hood_28tph_test2", "uow_trajectory_5mps_35tph")
SEED_BASE = 20011


def variants(case, seeds: int) -> dict[str, dict]:
    """The runs of one case: name -> dotted overrides (empty: the case as written)."""
    d = case.dem
    out: dict[str, dict] = {"base": {}}
    for k in range(seeds):
        out[f"seed_{k + 1}"] = {"dem.seed": SEED_BASE + 1000 * k}
    out["mesh"] = {"dem.chord_tolerance": 0.25, "dem.max_facet_deg": 4.0}
    out["timestep"] = {"dem.timestep_fraction": 0.5 * d.timestep_fraction}
    out["insertion"] = {"dem.feed_length_m": 2.0 * d.feed_length_m}
    return out


def position_class(rank: int, n: int) -> str:
    """Where a bin sits in flow order: ``entry`` (first two), ``exit`` (last), ``interior``."""
    if rank < 2:
        return "entry"
    if rank == n - 1:
        return "exit"
    return "interior"


#: Envelope points closer than this above the receiving belt are splash, not the stream [m].
ENVELOPE_CLEARANCE_M = 0.1
#: Envelope classes by throw distance: the rig's grid near the pulley, and beyond [m].
ENVELOPE_NEAR_M = 0.5


def speed_bins(tables, label: str) -> pd.DataFrame:
    """A DEM result's speed bins in flow order with their position class (envelope:
    ``near`` within :data:`ENVELOPE_NEAR_M` of the pulley, ``far`` beyond)."""
    rows = []
    for zone, t in tables.tables.items():
        ok = t.valid & (np.asarray(t.n) >= 10)
        theta = np.asarray(t.theta_deg)[ok]
        v = np.asarray(t.v_avg_mps)[ok]
        order = np.argsort(-theta if zone == "hood" else theta, kind="stable")
        for rank, i in enumerate(order):
            rows.append({"variant": label, "zone": zone, "position": float(theta[i]), "value": float(v[i]),
                         "rank": rank, "class": position_class(rank, order.size)})
    env = tables.envelope
    if env is not None:
        floor = tables.manifest.receiving_surface_z_m
        floor = -math.inf if floor is None else float(floor) + ENVELOPE_CLEARANCE_M
        for q, vals in (("z_lower", env.z_lower_m), ("z_upper", env.z_upper_m)):
            ok = np.isfinite(vals) & (np.asarray(vals) > floor)
            for x, z in zip(np.asarray(env.x_m)[ok], np.asarray(vals)[ok]):
                rows.append({"variant": label, "zone": f"trajectory_{q}", "position": float(x), "value": float(z),
                             "rank": -1, "class": "near" if x <= ENVELOPE_NEAR_M else "far"})
    return pd.DataFrame(rows)


def compare(base: pd.DataFrame, other: pd.DataFrame) -> pd.DataFrame:
    """Bins both have: relative difference for speeds, absolute [m] for the envelope."""
    m = base.merge(other, on=["zone", "position"], suffixes=("_base", ""))
    speed = ~m.zone.str.startswith("trajectory")
    m["difference"] = np.where(speed, (m["value"] - m["value_base"]) / m["value_base"], m["value"] - m["value_base"])
    m["class"] = m["class_base"]
    return m[["variant", "zone", "position", "class", "value_base", "value", "difference"]]


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def structural_shares(diffs: pd.DataFrame, seed_diffs: pd.DataFrame) -> dict:
    """Per zone and class: seed scatter, each factor's RMS difference and the structural share."""
    out: dict = {}
    zones = sorted(set(diffs.zone) | set(seed_diffs.zone))
    for zone in zones:
        out[zone] = {}
        for cls in sorted(set(diffs[diffs.zone == zone]["class"])):
            sel = (diffs.zone == zone) & (diffs["class"] == cls)
            ssel = (seed_diffs.zone == zone) & (seed_diffs["class"] == cls)
            # a difference of two independent runs has twice one run's variance
            seed = _rms(seed_diffs[ssel].difference) / math.sqrt(2) if ssel.any() else 0.0
            factors = {v: _rms(g.difference) for v, g in diffs[sel].groupby("variant")}
            factors = {v: x for v, x in factors.items() if np.isfinite(x)}
            # a factor run differs from base by its own change plus two runs' seed scatter
            raw = _rms(diffs[sel].difference)
            excess = max(raw**2 - 2 * (seed if np.isfinite(seed) else 0.0) ** 2, 0.0)
            out[zone][cls] = {"share" if not zone.startswith("trajectory") else "metres": math.sqrt(excess),
                              "seed_scatter": seed, "rms_all_factors": raw, "factors": factors,
                              "bins": int(sel.sum())}
    return out


def launch_of(run: Path) -> Optional[dict]:
    """The free stream's mean launch (speed [m/s], angle [deg]) of one DEM run's ``summary.json``."""
    path = run / "summary.json"
    launch = json.loads(path.read_text()).get("launch") if path.is_file() else None
    return launch or None


def launch_differences(runs: dict[str, Path], case: str) -> pd.DataFrame:
    """Each run's launch against the base run's: share of the speed, degrees of angle."""
    base = launch_of(runs["base"])
    rows = []
    for name, run in runs.items():
        launch = launch_of(run)
        if name == "base" or base is None or launch is None:
            continue
        rows.append({"case": case, "variant": name, "speed_mps": launch["speed_mps"], "angle_deg": launch["angle_deg"],
                     "base_speed_mps": base["speed_mps"], "base_angle_deg": base["angle_deg"],
                     "launch_speed_share": launch["speed_mps"] / base["speed_mps"] - 1.0,
                     "launch_angle_deg": launch["angle_deg"] - base["angle_deg"]})
    return pd.DataFrame(rows)


def setup_shares(launch: pd.DataFrame) -> dict:
    """The set-up term: how far the launch moves under the set-up factors beyond the seed scatter,
    one value for the whole throw.

    Each factor (mesh, time step, insertion) is a choice the rig and the model make independently,
    so their effects *add* in quadrature: ``share = sqrt(sum_f max(d_f^2 - 2 s^2, 0))`` with ``d_f``
    the factor's RMS launch difference over the cases and ``s`` one run's seed scatter.  The per-bin
    shares of :func:`structural_shares` average the factors instead (RMS over the variants: one
    factor differing at a time); that value is kept as ``*_rms_over_factors`` for comparison.
    """
    seeds = launch.variant.str.startswith("seed")
    out = {}
    for key in ("launch_speed_share", "launch_angle_deg"):
        seed = _rms(launch[seeds][key]) / math.sqrt(2) if seeds.any() else 0.0
        seed = seed if np.isfinite(seed) else 0.0
        factors = {v: _rms(g[key]) for v, g in launch[~seeds].groupby("variant")}
        out[key] = math.sqrt(sum(max(d**2 - 2 * seed**2, 0.0) for d in factors.values()))
        raw = _rms(launch[~seeds][key])
        out[f"{key}_rms_over_factors"] = math.sqrt(max(raw**2 - 2 * seed**2, 0.0))
        out[f"{key}_seed_scatter"] = seed
        out[f"{key}_factors"] = factors
    out["runs"] = int(len(launch))
    return out


def model_form(results: Sequence[str] = MODEL_FORM_RESULTS, results_dir: Path = ROOT / "cases" / "dem" / "results",
               extra: Sequence[tuple[str, Path, Path]] = ()) -> tuple[dict, pd.DataFrame]:
    """Roberts' and the trajectory methods' difference from the recorded full-scale DEM runs.

    Per zone and bin class: the RMS relative difference of Roberts' speed (the case's own
    chute_flow settings) from the DEM table on the DEM's own bins, and the RMS difference [m] of
    the discharge-test free flight (what the diagnosis's analytic baseline uses) from the DEM
    envelope.  The DEM's own structural share is not removed: these runs have one seed each.
    ``extra`` adds (name, DEM result dir, case file) triples: the smoke base runs, the only
    DEM with a spoon (smoke scale, 10 mm spheres; labelled by name in the bins table).
    """
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.analysis.diagnosis import analytic_values
    from chutecli.spec.loader import load_case

    rows = []
    triples = [(n, results_dir / n, ROOT / "cases" / "dem" / f"{n}.yaml") for n in results] + list(extra)
    for name, d, case_path in triples:
        tables = read_dem_results(d)
        case = load_case(case_path)
        dem = speed_bins(tables, "dem")
        requests = {}
        for zone, g in dem.groupby("zone"):
            key = (zone, "speed") if not zone.startswith("trajectory") else ("trajectory", zone.split("_", 1)[1])
            requests[key] = g.position.to_numpy(float)
        model = analytic_values(case, requests)
        for (zone, q), pos in requests.items():
            label = zone if zone != "trajectory" else f"trajectory_{q}"
            g = dem[dem.zone == label]
            values = model[(zone, q)]
            for (_, r), m in zip(g.iterrows(), values):
                diff = (m - r.value) / r.value if zone != "trajectory" else m - r.value
                rows.append({"result": name, "zone": label, "position": r.position, "class": r["class"],
                             "dem": r.value, "model": float(m), "difference": float(diff)})
    frame = pd.DataFrame(rows)
    out: dict = {"results": [t[0] for t in triples], "zones": {}}
    for zone, gz in frame.groupby("zone"):
        out["zones"][zone] = {cls: {("share" if not zone.startswith("trajectory") else "metres"): _rms(g.difference),
                                    "mean": float(np.nanmean(g.difference)), "bins": int(np.isfinite(g.difference).sum()),
                                    **correlated_split(g)}
                              for cls, g in gz.groupby("class")}
    return out, frame


def correlated_split(bins: pd.DataFrame) -> dict:
    """A class's model-form difference split into the part every bin of one result shares (the RMS
    over results of each result's mean difference: ``correlated``) and the scatter of the bins about
    their result's mean (pooled RMS: ``independent``).  Roberts' difference from DEM is smooth: it
    lies mostly in the first, which a per-bin term treats as if it averaged away over bins."""
    ok = bins[np.isfinite(bins.difference)]
    if ok.empty:
        return {"correlated": math.nan, "independent": math.nan}
    means = ok.groupby("result").difference.transform("mean")
    return {"correlated": _rms(ok.groupby("result").difference.mean()), "independent": _rms(ok.difference - means)}


#: The compact copy the error model reads (package data, so an installed chute has it).
TERMS = ROOT / "chutecli" / "analysis" / "structural_terms.json"


def terms_from(st: dict, mf: dict, source: str) -> dict:
    """The compact layout the error model reads, from a ``structural.json`` and a
    ``model_form.json`` record (the files or a held-out study's own)."""
    def compact(zones: dict) -> dict:
        return {z: {c: next(v[k] for k in ("share", "metres") if k in v) for c, v in cls.items()}
                for z, cls in zones.items()}

    return {
        "source": source,
        "written_by": "benchmarks/structural_uncertainty.py (write_terms)",
        "structural": {"command": st["command"], "definition": st["definition"], "classes": st["classes"],
                       "zones": compact(st["zones"]),
                       **({"setup": {k: st["setup"][k] for k in ("launch_speed_share", "launch_angle_deg")},
                           "setup_definition": st["setup_definition"]} if "setup" in st else {})},
        "model_form": {"command": mf["command"], "results": mf["results"], "zones": compact(mf["zones"]),
                       "split": {z: {c: {k: v[k] for k in ("correlated", "independent") if k in v} for c, v in cls.items()}
                                 for z, cls in mf["zones"].items()},
                       "split_definition": "correlated: RMS over results of each result's mean difference in the class "
                                           "(one offset shared by the class's bins); independent: pooled RMS of the bins "
                                           "about their result's mean"},
        "units": "speed zones: share of the speed; trajectory_z_*: metres",
    }


def write_terms(record: Path = DEFAULT_RECORD, terms: Path = TERMS) -> Path:
    """The per-zone, per-class shares of ``structural.json`` and ``model_form.json``, for
    :func:`chutecli.analysis.uncertainty.structural_sigma` and ``model_form_sigma``."""
    st = json.loads((record / "structural.json").read_text())
    mf = json.loads((record / "model_form.json").read_text())
    source = str(record.relative_to(ROOT)) if record.is_relative_to(ROOT) else str(record)
    terms.write_text(json.dumps(terms_from(st, mf, source), indent=2, allow_nan=True) + "\n")
    return terms


def _run_variants(case_path: Path, out: Path, seeds: int, fresh: bool, say) -> dict[str, Path]:
    from chutecli.calibrate.sweep import plan_sweep, run_sweep
    from chutecli.dem.engine import EngineProfile
    from chutecli.spec.loader import load_case

    case = load_case(case_path)
    runs = [{"run": name, **over} for name, over in variants(case, seeds).items()]
    # "base" has no override; the sweep needs a key per run, so it sets the seed it already has
    runs[0]["dem.seed"] = case.dem.seed
    sweep_dir = out / case_path.stem
    done = {r["run"]: sweep_dir / "runs" / r["run"] for r in runs}
    if not fresh and all((p / "dem_velocity.csv").is_file() for p in done.values()):
        say(f"{case_path.stem}: reusing the runs in {sweep_dir}")
        return done
    plan = plan_sweep(case, runs, engine="dem", n_procs=1)
    t0 = time.perf_counter()
    run_sweep(plan, sweep_dir, profile=EngineProfile.find(n_procs=1), jobs=1, overwrite=True, say=say)
    say(f"{case_path.stem}: {len(runs)} DEM runs in {time.perf_counter() - t0:.0f} s")
    return done


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES))
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "structural")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--record", type=Path, default=DEFAULT_RECORD)
    ap.add_argument("--fresh", action="store_true")
    ap.add_argument("--model-form-only", action="store_true", help="only the analytic baseline's model-form term")
    args = ap.parse_args(argv)

    def say(s):
        print(s, flush=True)

    args.record.mkdir(parents=True, exist_ok=True)
    command = "python benchmarks/structural_uncertainty.py " + shlex.join(argv if argv is not None else sys.argv[1:])

    def write_model_form(extra=()):
        mf, mf_frame = model_form(extra=extra)
        (args.record / "model_form.json").write_text(json.dumps({"command": command, **mf}, indent=2) + "\n")
        mf_frame.to_csv(args.record / "model_form_bins.csv", index=False)
        say(f"wrote {args.record / 'model_form.json'}")

    if args.model_form_only:
        bases = [(f"{Path(c).stem} (smoke)", args.out / Path(c).stem / "runs" / "base", ROOT / c) for c in args.cases]
        write_model_form([b for b in bases if (b[1] / "dem_velocity.csv").is_file()])
        if (args.record / "structural.json").is_file():
            say(f"wrote {write_terms(args.record)}")
        return 0

    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.report.outputs import write_dem_outputs
    from chutecli.spec.loader import load_case

    t0 = time.perf_counter()
    all_diffs, all_seed, all_launch = [], [], []
    for case in args.cases:
        runs = _run_variants(ROOT / case, args.out, args.seeds, args.fresh, say)
        all_launch.append(launch_differences(runs, Path(case).stem))
        base_tables = read_dem_results(runs["base"])
        base = speed_bins(base_tables, "base")
        # the layer variant: the base run's dumps reduced again with a deeper liner layer
        layer_dir = args.out / Path(case).stem / "layer"
        if args.fresh or not (layer_dir / "dem_velocity.csv").is_file():
            import shutil

            shutil.rmtree(layer_dir, ignore_errors=True)
            shutil.copytree(runs["base"], layer_dir, ignore=shutil.ignore_patterns("particles"))
            d = max(base_tables.manifest.particle_diameters_m)
            write_dem_outputs(reduce_run(layer_dir, layer_depth_m=2.0 * d))
        tables = {name: read_dem_results(p) for name, p in runs.items() if name != "base"}
        tables["layer"] = read_dem_results(layer_dir)
        per = {name: speed_bins(t, name) for name, t in tables.items()}
        seeds = [n for n in per if n.startswith("seed")]
        # seed scatter: every seed run against the base run (all are seeds of one deck)
        for n in seeds:
            c = compare(base, per[n]).assign(case=Path(case).stem)
            all_seed.append(c)
        for n in per:
            if n not in seeds:
                all_diffs.append(compare(base, per[n]).assign(case=Path(case).stem))
    diffs = pd.concat(all_diffs, ignore_index=True)
    seed_diffs = pd.concat(all_seed, ignore_index=True)
    shares = structural_shares(diffs, seed_diffs)
    record = {
        "command": command,
        "cases": list(args.cases),
        "variants": {**variants(load_case(ROOT / args.cases[0]), args.seeds),
                     "layer": {"layer_depth_m": "2 particle diameters (re-reduced base run)"}},
        "definition": "share = sqrt(max(RMS(rel. difference from base over mesh, timestep, insertion, layer)^2 "
                      "- 2 * seed_scatter^2, 0)); seed_scatter = RMS(seed run - base)/sqrt(2); envelope in metres",
        "classes": "entry: first two bins in flow order; exit: last bin; interior: the rest",
        "zones": shares,
        "setup": setup_shares(pd.concat(all_launch, ignore_index=True)),
        "setup_definition": "the free stream's mean launch (summary.json launch, over 0.05 m past the tangent point) "
                            "of each variant against base, speed share and angle [deg]: share = sqrt(sum over factors of "
                            "max(RMS_f^2 - 2 * seed_scatter^2, 0)) (independent factors add); one value for every "
                            "station of a throw",
        "wall_time_s": time.perf_counter() - t0,
    }
    (args.record / "structural.json").write_text(json.dumps(record, indent=2) + "\n")
    pd.concat([diffs, seed_diffs], ignore_index=True).to_csv(args.record / "bins.csv", index=False)
    pd.concat(all_launch, ignore_index=True).to_csv(args.record / "launch.csv", index=False)
    (args.record / "command.txt").write_text(command + "\n")
    write_model_form([(f"{Path(c).stem} (smoke)", args.out / Path(c).stem / "runs" / "base", ROOT / c)
                      for c in args.cases])
    say(json.dumps(shares, indent=1))
    say(f"wrote {args.record / 'structural.json'}")
    say(f"wrote {write_terms(args.record)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
