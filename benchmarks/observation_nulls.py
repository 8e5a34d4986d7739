"""Observation-model nulls (issue 18): set-ups fed differently give no centre-line mismatch, slip does.

    python benchmarks/observation_nulls.py [--runs out/observe] [--seeds 5] [--out cases/observe/results]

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

Writes ``nulls.csv`` (one row per truth and seed: the centre line's chi-square over its
stations, its scan p-value, mean residual; the same for the width; the verdict) and
``nulls.md`` (the summary table, also printed).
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


def quantity_scan(d, quantity: str) -> dict:
    """Chi-square, its p-value and the smallest scan-window p-value of one quantity of a diagnosis."""
    obs = d.obs
    sel = (obs.quantity == quantity).to_numpy()
    z = ((obs.observed - d.base_prediction) / obs.sigma).to_numpy()[sel]
    z = z[np.isfinite(z)]
    windows = [w for w in d.windows if w.quantity == quantity]
    return {"stations": int(z.size), "chi2": float(np.sum(z**2)), "p_chi2": float(stats.chi2.sf(np.sum(z**2), z.size)),
            "mean_z": float(np.mean(z)) if z.size else float("nan"),
            "mean_residual_mm": float(1000 * np.mean((obs.observed - d.base_prediction).to_numpy()[sel])),
            "scan_p": min((w.p_value for w in windows), default=1.0)}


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
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "cases" / "observe" / "results")
    ap.add_argument("--work", type=Path, default=ROOT / "out" / "observe" / "nulls")
    args = ap.parse_args(argv)

    base_case = load_case(ROOT / "cases" / "observe" / f"{BASELINE}.yaml")
    work = args.work
    baseline = read_dem_results(args.runs / BASELINE)
    rows = []
    for truth, (what, expected) in TRUTHS.items():
        result = reduce_run(args.runs / truth, keep_samples=True)
        for seed in range(1, args.seeds + 1):
            folder = args.work / f"{truth}_s{seed}"
            rec = synthesize(result, np.random.default_rng(seed), SamplingSettings())
            files = write_recordings(rec, folder / "recordings", ["observation null (issue 18): a DEM run read off the grid"])
            case = with_overrides(base_case, {"recordings": [{"zone": "trajectory", "file": "recordings/trajectory.csv"}]})
            write_case(case, folder / "case.yaml", recordings_from=folder)
            loaded = load_case(folder / "case.yaml")
            assert files["trajectory"].is_file()
            d = diagnose(operating_points([loaded], [load_recordings(loaded)], [baseline]))
            row = {"truth": truth, "set_up": what, "expected": expected, "seed": seed, "verdict": d.verdict}
            for q in ("z_centre", "z_width"):
                row.update({f"{q}_{k}": v for k, v in quantity_scan(d, q).items()})
            rows.append(row)
            print(f"{truth} seed {seed}: centre scan p {row['z_centre_scan_p']:.3g} chi2 {row['z_centre_chi2']:.1f}/"
                  f"{row['z_centre_stations']}, width scan p {row['z_width_scan_p']:.3g}; verdict {d.verdict}", flush=True)
    frame = pd.DataFrame(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(args.out / "nulls.csv", index=False, float_format="%.5g")
    lines = ["| truth (set-up) | expected | seeds | centre line: mismatch (scan p < 0.05) | centre mean residual [mm] | "
             "centre χ²/stations | width: mismatch | width mean residual [mm] |", "|---|---|---|---|---|---|---|---|"]
    for truth, g in frame.groupby("truth", sort=False):
        lines.append(f"| {truth} ({g.set_up.iloc[0]}) | {g.expected.iloc[0]} | {len(g)} | "
                     f"{int((g.z_centre_scan_p < ALPHA).sum())} of {len(g)} | {g.z_centre_mean_residual_mm.mean():+.1f} | "
                     f"{(g.z_centre_chi2 / g.z_centre_stations).mean():.2f} | {int((g.z_width_scan_p < ALPHA).sum())} of {len(g)} | "
                     f"{g.z_width_mean_residual_mm.mean():+.1f} |")
    text = "\n".join(lines) + "\n"
    (args.out / "nulls.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
