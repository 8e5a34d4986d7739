"""Observation-model nulls (issue 18): set-ups fed differently give no centre-line mismatch, slip does.

    python benchmarks/observation_nulls.py [--runs out/observe] [--seeds 5] [--out cases/observe/results]
    python benchmarks/observation_nulls.py --set fresh      # the pre-registered confirmation -> nulls_fresh.{csv,md}

Needs the DEM runs of ``cases/observe/*.yaml`` in ``--runs`` (one LIGGGHTS process each)::

    for v in smoke_trajectory_longfeed smoke_trajectory_longfeed_seed2 smoke_trajectory_droplong \\
             smoke_trajectory_feed15 smoke_trajectory smoke_trajectory_drop smoke_trajectory_longfeed_slip092; do
      chute dem run cases/observe/$v.yaml --out out/observe/$v --np 1
    done

``smoke_trajectory_longfeed`` is the baseline (chute's belt insertion, 0.9 m of feed belt: the
burden has settled before the pulley).  Every other
run is a *truth*: it is recorded the way the rig records its trajectory (``grid_envelope``,
:mod:`chutecli.analysis.observe`, via :func:`chutecli.analysis.synth.synthesize`, sampling seeds
1..``--seeds``), the recordings are handed to ``chute diagnose`` with the baseline as its DEM
(the case handed on is the *baseline's*: the truth's set-up is not told), and the diagnosis's
scan is read for the envelope's centre line (``z_centre``) and width (``z_width``) separately.
The seeds resample one DEM run per truth: they test the reading, while the truth runs' DEM
realisation is one per set-up.

The error model's **set-up term** (one launch speed share and angle for every station of a
centre line, measured by ``benchmarks/structural_uncertainty.py`` on the smoke *transfer* cases,
never on these runs) is what separates a feed difference from a shift.  ``--setup`` judges the
same readings three ways: ``recorded`` (the shipped term: independent factors added in
quadrature), ``rms`` (the factors averaged, the per-bin terms' definition) and ``none`` (no
set-up term, the error model before it); each gets its own table.

``--set fresh`` is the pre-registered confirmation (``cases/observe/results/fresh_preregistration.md``):
DEM runs made after the definition above was frozen and used to set nothing (:data:`FRESH_RUNS`, new
insertion seeds, drop and belt insertion on 0.9, 1.2 and 1.5 m feed belts, belt slip 0.92 on new seeds),
each read with sampling seeds 1-3, judged with the frozen definition (:data:`FROZEN_SETUP`,
:data:`FROZEN_WIDTH_FLOOR_M`; the script refuses to judge with any other) and scored by the
pre-registered criteria (:func:`fresh_criteria`).  Runs not made are listed, not replaced.

Writes ``nulls.csv`` (one row per set-up term, truth and seed: the centre line's chi-square over
its stations - with the set-up term's correlation - its scan p-value, mean residual; the same for
the width; the verdict) and ``nulls.md`` (the summary tables with Wilson 95 % intervals, also
printed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BASELINE = "smoke_trajectory_longfeed"
#: truth run -> (what differs from the baseline, expected: "null" or "shift")
TRUTHS = {
    "smoke_trajectory_longfeed_seed2": ("another insertion seed", "null"),
    "smoke_trajectory_droplong": ("dropped onto the belt instead of inserted on it", "null"),
    "smoke_trajectory_feed15": ("a 1.5 m feed belt instead of 0.9 m", "null"),
    "smoke_trajectory": ("a 0.3 m feed belt: the inserted burden has not settled at the pulley", "shift?"),
    "smoke_trajectory_drop": ("dropped onto a 0.3 m feed belt: still bouncing at the pulley", "shift"),
    "smoke_trajectory_longfeed_slip092": ("belt slip 0.92", "shift"),
}

#: The pre-registered fresh set (cases/observe/results/fresh_preregistration.md), in the order the runs
#: are made: truth run -> (what differs from the baseline, expected).  Made after the definition was
#: frozen; none of them set any term.
FRESH_RUNS = {
    f"smoke_trajectory_fresh_{name}": (what, expected) for name, what, expected in [
        ("belt09_s310000", "inserted on a 0.9 m feed belt, seed 310000", "null"),
        ("drop09_s340000", "dropped onto a 0.9 m feed belt, seed 340000", "null"),
        ("belt12_s380000", "inserted on a 1.2 m feed belt, seed 380000", "null"),
        ("drop12_s410000", "dropped onto a 1.2 m feed belt, seed 410000", "null"),
        ("slip092_belt09_s460000", "belt slip 0.92, inserted on a 0.9 m feed belt, seed 460000", "shift"),
        ("drop15_s440000", "dropped onto a 1.5 m feed belt, seed 440000", "null"),
        ("belt09_s320000", "inserted on a 0.9 m feed belt, seed 320000", "null"),
        ("drop09_s350000", "dropped onto a 0.9 m feed belt, seed 350000", "null"),
        ("belt12_s390000", "inserted on a 1.2 m feed belt, seed 390000", "null"),
        ("drop12_s420000", "dropped onto a 1.2 m feed belt, seed 420000", "null"),
        ("slip092_drop09_s480000", "belt slip 0.92, dropped onto a 0.9 m feed belt, seed 480000", "shift (secondary)"),
        ("drop09_s360000", "dropped onto a 0.9 m feed belt, seed 360000", "null"),
        ("belt09_s330000", "inserted on a 0.9 m feed belt, seed 330000", "null"),
        ("belt12_s400000", "inserted on a 1.2 m feed belt, seed 400000", "null"),
        ("drop12_s430000", "dropped onto a 1.2 m feed belt, seed 430000", "null"),
        ("drop15_s450000", "dropped onto a 1.5 m feed belt, seed 450000", "null"),
        ("drop09_s370000", "dropped onto a 0.9 m feed belt, seed 370000", "null"),
        ("slip092_belt09_s470000", "belt slip 0.92, inserted on a 0.9 m feed belt, seed 470000", "shift"),
    ]}
#: The frozen definition the fresh set is judged with (structural_terms.json's set-up term and
#: uncertainty.ENVELOPE_WIDTH_FLOOR_M at the freeze).
FROZEN_SETUP = {"launch_speed_share": 0.0063894750474354145, "launch_angle_deg": 0.4954023958400264}
FROZEN_WIDTH_FLOOR_M = 0.06
#: Sampling seeds per fresh run (pre-registered): more DEM runs rather than more readings of one.
FRESH_SEEDS = 3
#: A run mismatches when at least this many of its FRESH_SEEDS readings do (a majority).
RUN_MAJORITY = 2


def _with_setup(terms: dict, key: str) -> dict:
    """The recorded terms with the set-up term replaced by the structural record's ``key`` variant."""
    record = ROOT / "cases" / "diagnose" / "results" / "structural" / "structural.json"
    import json

    setup = json.loads(record.read_text())["setup"]
    return {**terms, "structural": {**terms["structural"], "setup": {
        k: setup[f"{k}{key}"] for k in ("launch_speed_share", "launch_angle_deg")}}}


#: How the centre line's set-up term is taken: name -> the terms to diagnose with.
SETUP_TERMS = {
    "recorded": lambda terms: terms,
    "rms": lambda terms: _with_setup(terms, "_rms_over_factors"),
    "none": lambda terms: {**terms, "structural": {k: v for k, v in terms["structural"].items() if k != "setup"}},
}
SETUP_LABELS = {
    "recorded": lambda t: ("recorded (structural_terms.json: factors in quadrature, launch speed "
                           f"{100 * t['structural']['setup']['launch_speed_share']:.2f} %, angle "
                           f"{t['structural']['setup']['launch_angle_deg']:.2f} deg)"),
    "rms": lambda t: ("factors averaged (RMS over the variants, the per-bin terms' definition: launch speed "
                      f"{100 * _with_setup(t, '_rms_over_factors')['structural']['setup']['launch_speed_share']:.2f} %, angle "
                      f"{_with_setup(t, '_rms_over_factors')['structural']['setup']['launch_angle_deg']:.2f} deg)"),
    "none": lambda t: "none (the error model before the set-up term)",
}


def quantity_scan(d, quantity: str) -> dict:
    """Chi-square (with the set-up term's correlation), its p-value and the smallest scan-window
    p-value of one quantity of a diagnosis."""
    from chutecli.analysis.diagnosis import chi_square

    obs = d.obs
    sel = (obs.quantity == quantity).to_numpy()
    chi2 = chi_square(obs, d.base_prediction, sel)
    z = ((obs.observed - d.base_prediction) / obs.sigma).to_numpy()[sel]
    z = z[np.isfinite(z)]
    windows = [w for w in d.windows if w.quantity == quantity]
    return {"stations": int(z.size), "chi2": chi2, "p_chi2": float(stats.chi2.sf(chi2, z.size)),
            "mean_z": float(np.mean(z)) if z.size else float("nan"),
            "mean_residual_mm": float(1000 * np.mean((obs.observed - d.base_prediction).to_numpy()[sel])),
            "scan_p": min((w.p_value for w in windows), default=1.0)}


def fresh_criteria(frame: pd.DataFrame) -> list[str]:
    """The pre-registered pass criteria, scored on the ``recorded`` rows of the fresh set.

    C1 centre line and C3 width: over the null readings, mismatch (scan p < ALPHA) not significantly
    above the nominal false-alarm rate ALPHA - the Wilson 95 % interval's lower limit at or below it -
    both per reading and per DEM run (a run mismatches when RUN_MAJORITY of its readings do).
    C2 slip: every primary slip run (expected ``shift``) mismatches on the centre line in at least
    all but one of its readings.
    """
    from benchmarks.diagnose_proof import wilson_interval
    from chutecli.analysis.diagnosis import ALPHA

    rec = frame[frame.setup_term == "recorded"]
    nulls = rec[rec.expected == "null"]
    out = []

    def rate(label: str, flags: pd.Series, unit: str) -> bool:
        k, n = int(flags.sum()), int(flags.size)
        lo, hi = wilson_interval(k, n)
        ok = n > 0 and lo <= ALPHA
        out.append(f"- {label} per {unit}: {k} of {n} mismatch (Wilson 95 % {100 * lo:.0f}-{100 * hi:.0f} %): "
                   f"{'PASS' if ok else 'FAIL'} (lower limit {'<=' if ok else '>'} {100 * ALPHA:.0f} %)")
        return ok

    for code, q, label in (("C1", "z_centre", "centre line"), ("C3", "z_width", "width")):
        flags = nulls[f"{q}_scan_p"] < ALPHA
        per_run = flags.groupby(nulls.truth, sort=False).sum() >= RUN_MAJORITY
        a = rate(f"{code} {label}", flags, "reading")
        b = rate(f"{code} {label}", per_run, f"DEM run (a run mismatches when >= {RUN_MAJORITY} of its readings do)")
        out.append(f"- **{code} {label}: {'PASS' if a and b else 'FAIL'}** "
                   f"({nulls.truth.nunique()} independent DEM runs, {len(nulls)} readings)")
    slips = rec[rec.expected == "shift"]
    ok_all = not slips.empty
    for truth, g in slips.groupby("truth", sort=False):
        k = int((g.z_centre_scan_p < ALPHA).sum())
        ok = k >= len(g) - 1
        ok_all &= ok
        named = int((g.verdict == "belt_slip").sum())
        out.append(f"- C2 slip {truth}: centre line shifted in {k} of {len(g)} readings "
                   f"({'PASS' if ok else 'FAIL'}; named belt_slip in {named} of {len(g)}, reported, not a criterion)")
    out.append(f"- **C2 slip 0.92 shifted: {'PASS' if ok_all else 'FAIL'}** ({slips.truth.nunique()} DEM runs)")
    return out


def launch_lines(runs: Path, truths: list[str], terms: dict) -> list[str]:
    """Each truth run's recorded launch against the baseline's, beside the set-up term (reported,
    not judged): what the set-up term is meant to cover."""
    from benchmarks.structural_uncertainty import launch_differences

    setup = terms["structural"]["setup"]
    diffs = launch_differences({"base": runs / BASELINE, **{t: runs / t for t in truths}}, BASELINE)
    if diffs.empty:
        return []
    lines = [f"**Launch against the baseline's** (`summary.json` `launch`; set-up term {100 * setup['launch_speed_share']:.2f} % "
             f"and {setup['launch_angle_deg']:.2f} deg; in terms: the two in units of the term, added in quadrature)", "",
             "| truth | launch speed [m/s] | speed difference [%] | angle difference [deg] | in terms |", "|---|---|---|---|---|"]
    for r in diffs.itertuples():
        k = np.hypot(r.launch_speed_share / setup["launch_speed_share"], r.launch_angle_deg / setup["launch_angle_deg"])
        lines.append(f"| {r.variant} | {r.speed_mps:.4f} | {100 * r.launch_speed_share:+.2f} | {r.launch_angle_deg:+.2f} | {k:.2f} |")
    return lines + [""]


def main(argv=None) -> int:
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.analysis.dem_tables import read_dem_results
    from chutecli.analysis.diagnosis import ALPHA, diagnose, operating_points
    from chutecli.analysis.synth import SamplingSettings, synthesize, write_recordings
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides, write_case
    from chutecli.spec.recordings import load_recordings

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=ROOT / "out" / "observe")
    ap.add_argument("--set", dest="truth_set", choices=["development", "fresh"], default="development",
                    help="development: the runs the definition was made on; fresh: the pre-registered confirmation")
    ap.add_argument("--seeds", type=int, default=None, help="sampling seeds per run (5; fresh: 3, pre-registered)")
    ap.add_argument("--out", type=Path, default=ROOT / "cases" / "observe" / "results")
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "observe" / "nulls")
    ap.add_argument("--setup", nargs="+", default=["recorded", "rms", "none"], choices=list(SETUP_TERMS))
    args = ap.parse_args(argv)
    from chutecli.analysis import uncertainty as unc
    from benchmarks.diagnose_proof import wilson_interval

    fresh = args.truth_set == "fresh"
    seeds = args.seeds or (FRESH_SEEDS if fresh else 5)
    base_case = load_case(ROOT / "cases" / "observe" / f"{BASELINE}.yaml")
    baseline = read_dem_results(args.runs / BASELINE)
    recorded = unc.structural_terms()
    truths = TRUTHS
    missing = []
    if fresh:
        if seeds != FRESH_SEEDS:
            ap.error(f"--set fresh is pre-registered with {FRESH_SEEDS} sampling seeds per run")
        got = {k: recorded["structural"]["setup"][k] for k in FROZEN_SETUP}
        if got != FROZEN_SETUP or unc.ENVELOPE_WIDTH_FLOOR_M != FROZEN_WIDTH_FLOOR_M:
            raise SystemExit(f"the code's definition ({got}, width floor {unc.ENVELOPE_WIDTH_FLOOR_M} m) is not the "
                             "pre-registered one: judge the fresh set at the freeze commit")
        missing = [t for t in FRESH_RUNS if not (args.runs / t / "summary.json").is_file()]
        truths = {t: v for t, v in FRESH_RUNS.items() if t not in missing}
    rows = []
    readings = []
    for truth, (what, expected) in truths.items():
        result = reduce_run(args.runs / truth, keep_samples=True)
        for seed in range(1, seeds + 1):
            folder = args.work / f"{truth}_s{seed}"
            rec = synthesize(result, np.random.default_rng(seed), SamplingSettings())
            files = write_recordings(rec, folder / "recordings", ["observation null (issue 18): a DEM run read off the grid"])
            case = with_overrides(base_case, {"recordings": [{"zone": "trajectory", "file": "recordings/trajectory.csv"}]})
            write_case(case, folder / "case.yaml", recordings_from=folder)
            loaded = load_case(folder / "case.yaml")
            assert files["trajectory"].is_file()
            readings.append((truth, what, expected, seed, loaded))
    for setup in args.setup:
        with unc.terms_in_place(SETUP_TERMS[setup](recorded)):
            for truth, what, expected, seed, loaded in readings:
                d = diagnose(operating_points([loaded], [load_recordings(loaded)], [baseline]))
                row = {"setup_term": setup, "truth": truth, "set_up": what, "expected": expected, "seed": seed,
                       "verdict": d.verdict}
                for q in ("z_centre", "z_width"):
                    row.update({f"{q}_{k}": v for k, v in quantity_scan(d, q).items()})
                rows.append(row)
                print(f"[{setup}] {truth} seed {seed}: centre scan p {row['z_centre_scan_p']:.3g} chi2 "
                      f"{row['z_centre_chi2']:.1f}/{row['z_centre_stations']}, width scan p {row['z_width_scan_p']:.3g}; "
                      f"verdict {d.verdict}", flush=True)
    frame = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "nulls_fresh" if fresh else "nulls"
    frame.to_csv(args.out / f"{stem}.csv", index=False, float_format="%.5g")

    def count(k: int, n: int) -> str:
        lo, hi = wilson_interval(k, n)
        return f"{k} of {n} ({100 * lo:.0f}-{100 * hi:.0f} %)"

    lines = []
    for setup, gs in frame.groupby("setup_term", sort=False):
        lines += [f"**Set-up term: {SETUP_LABELS[setup](recorded)}**", "",
                  "| truth (set-up) | expected | seeds | centre line: mismatch (scan p < 0.05; Wilson 95 %) | centre mean "
                  "residual [mm] | centre χ²/stations | width: mismatch | width mean residual [mm] | verdicts |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for truth, g in gs.groupby("truth", sort=False):
            verdicts = ", ".join(f"{v} {n}" for v, n in g.verdict.value_counts().items())
            lines.append(f"| {truth} ({g.set_up.iloc[0]}) | {g.expected.iloc[0]} | {len(g)} | "
                         f"{count(int((g.z_centre_scan_p < ALPHA).sum()), len(g))} | {g.z_centre_mean_residual_mm.mean():+.1f} | "
                         f"{(g.z_centre_chi2 / g.z_centre_stations).mean():.2f} | {int((g.z_width_scan_p < ALPHA).sum())} of {len(g)} | "
                         f"{g.z_width_mean_residual_mm.mean():+.1f} | {verdicts} |")
        nulls = gs[gs.expected == "null"]
        lines += ["", f"Nulls fed differently, all together: centre-line mismatch in "
                      f"{count(int((nulls.z_centre_scan_p < ALPHA).sum()), len(nulls))}, width mismatch in "
                      f"{count(int((nulls.z_width_scan_p < ALPHA).sum()), len(nulls))} "
                      f"({nulls.truth.nunique()} DEM runs).", ""]
    lines += launch_lines(args.runs, list(truths), recorded)
    if fresh:
        lines = (["**Pre-registered criteria** (cases/observe/results/fresh_preregistration.md; set-up term as recorded):",
                  ""] + fresh_criteria(frame)
                 + ["", "Runs of the pre-registered set not made: " + (", ".join(missing) if missing else "none"), ""]
                 + lines)
    text = "\n".join(lines) + "\n"
    (args.out / f"{stem}.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
