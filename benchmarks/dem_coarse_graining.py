"""Coarse-graining against full size: the k > 1 runs' tables against the recorded k = 1 run.

    python benchmarks/dem_coarse_graining.py run  CASE_cgK.yaml ...   # run (one core each, in turn) and compare
    python benchmarks/dem_coarse_graining.py compare                  # compare the runs already in out/cg/

A case ``cases/dem/<base>_cg<K>.yaml`` is ``cases/dem/<base>.yaml`` with
``dem.coarse_graining: K`` (``1p5`` for 1.5).  Its run goes to out/cg/<case>/ and is
reduced with the current analysis; the tables are compared with the recorded full-size
run in cases/dem/results/<base>/ (reduced with the same lengths: at k = 1 the analysis
is unchanged).  Tolerances (issue 11): every hood and spoon bin within 3 %, the exit
within 2 %, the trajectory envelope within 10 mm where both runs have it.  The result
table goes to cases/dem/results/coarse_graining.csv.
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "cases" / "dem" / "results"
RUNS = ROOT / "out" / "cg"
CHUTE = [sys.executable, "-m", "chutecli"]
#: Tolerances of issue 11.
BIN_TOLERANCE = 0.03
EXIT_TOLERANCE = 0.02
ENVELOPE_TOLERANCE_M = 0.010
#: A reference's lower edge this close to the receiving belt is the belt's, not the stream's [m].
LANDED_MARGIN_M = 0.1
#: Bins with fewer samples than this in either run are reported, not judged.
MIN_SAMPLES = 100


def base_and_k(name: str) -> tuple[str, float]:
    m = re.fullmatch(r"(.+)_cg(\d+(?:p\d+)?)", name)
    if not m:
        raise SystemExit(f"{name}: expected <base>_cg<K> (K like 2 or 1p5)")
    return m.group(1), float(m.group(2).replace("p", "."))


def recorded_bins(case_file: Path) -> dict[str, set[float]]:
    """Per zone, the angles the case's recordings (the rig's tables) hold a speed at."""
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    case = load_case(case_file)
    out: dict[str, set[float]] = {}
    for rec in load_recordings(case):
        if rec.zone in ("hood", "spoon"):
            table = rec.data
            out.setdefault(rec.zone, set()).update(float(t) for t, v in zip(table.theta_deg, table.v_avg_mps) if np.isfinite(v))
    return out


def compare(run_dir: Path, ref_dir: Path, only_bins: dict[str, set[float]] | None = None) -> dict:
    """Worst deviations of a run's tables from the reference's, and the verdict.

    ``only_bins``: judge only these angles per zone (the bins a recording holds)."""
    vel, ref = pd.read_csv(run_dir / "dem_velocity.csv"), pd.read_csv(ref_dir / "dem_velocity.csv")
    if only_bins is not None:
        ref = ref[[float(t) in only_bins.get(z, set()) for z, t in zip(ref.zone, ref.theta_deg)]]
    merged = ref.merge(vel, on=["zone", "theta_deg"], suffixes=("_ref", ""), how="left")
    judged = merged[(merged["n_ref"] >= MIN_SAMPLES) & (merged["n"].fillna(0) >= MIN_SAMPLES)]
    dev = (judged["v_avg_mps"] - judged["v_avg_mps_ref"]) / judged["v_avg_mps_ref"]
    out = {"bins_judged": int(len(judged)), "bins_missing": int(len(merged) - len(judged))}
    worst = dev.abs().idxmax() if len(dev) else None
    out["worst_bin"] = None if worst is None else f"{judged.loc[worst, 'zone']} {judged.loc[worst, 'theta_deg']:g} deg"
    out["worst_bin_dev_pct"] = None if worst is None else 100 * float(dev.loc[worst])
    exits = []
    for zone, rows in ref.groupby("zone", sort=False):
        last = rows.iloc[-1]  # tables run in flow order: the last bin is the exit
        mine = vel[(vel.zone == zone) & (vel.theta_deg == last.theta_deg)]
        exits.append((zone, float(mine.v_avg_mps.iloc[0]) if len(mine) else np.nan, float(last.v_avg_mps)))
    out["exit"] = {z: {"v_mps": v, "ref_mps": r, "dev_pct": 100 * (v - r) / r} for z, v, r in exits}
    exit_dev = max((abs(e["dev_pct"]) for e in out["exit"].values()), default=np.nan)
    env, env_ref = pd.read_csv(run_dir / "dem_trajectory.csv"), pd.read_csv(ref_dir / "dem_trajectory.csv")
    lo_x, hi_x = max(env.x_m.min(), env_ref.x_m.min()), min(env.x_m.max(), env_ref.x_m.max())
    eref = env_ref[(env_ref.x_m >= lo_x) & (env_ref.x_m <= hi_x)]
    xs = eref.x_m.to_numpy()
    out["envelope_x_range_m"], out["envelope_dev_mm"], out["envelope_lower_bins_excluded"] = None, None, 0
    if xs.size:
        d_lo = np.interp(xs, env.x_m, env.z_lower_m) - eref.z_lower_m.to_numpy()
        d_hi = np.interp(xs, env.x_m, env.z_upper_m) - eref.z_upper_m.to_numpy()
        # The recorded full-size runs were reduced before the envelope excluded particles that
        # had landed on the receiving belt: where a reference's lower edge lies on that belt
        # it is not the stream's, and only the upper edge is judged there.
        surface = json.loads((ref_dir / "run.json").read_text()).get("receiving_surface_z_m")
        on_belt = (eref.z_lower_m.to_numpy() < surface + LANDED_MARGIN_M) if surface is not None else np.zeros(xs.size, bool)
        out["envelope_lower_bins_excluded"] = int(on_belt.sum())
        out["envelope_x_range_m"] = [float(xs.min()), float(xs.max())]
        out["envelope_dev_mm"] = 1000 * float(max(np.abs(d_lo[~on_belt]).max(initial=0.0), np.abs(d_hi).max()))
    has_bins = len(ref) > 0
    out["holds"] = bool(
        (not has_bins or (out["bins_judged"] > 0 and out["bins_missing"] == 0
                          and abs(out["worst_bin_dev_pct"]) <= 100 * BIN_TOLERANCE
                          and exit_dev <= 100 * EXIT_TOLERANCE))
        and (has_bins or out["envelope_dev_mm"] is not None)
        and (out["envelope_dev_mm"] is None or out["envelope_dev_mm"] <= 1000 * ENVELOPE_TOLERANCE_M))
    return out


def row_for(run_dir: Path) -> dict:
    base, k = base_and_k(run_dir.name)
    m = json.loads((run_dir / "run.json").read_text())
    s = json.loads((run_dir / "summary.json").read_text())
    ref_m = json.loads((RESULTS / base / "run.json").read_text())
    c = compare(run_dir, RESULTS / base)
    case_file = ROOT / "cases" / "dem" / f"{base}.yaml"
    bins = recorded_bins(case_file) if case_file.is_file() else {}
    on_recorded = compare(run_dir, RESULTS / base, bins) if bins else None
    hood = c["exit"].get("hood", {})
    return {
        "case": base, "k": k, "holds": c["holds"],
        "exit_v_mps": round(hood.get("v_mps", np.nan), 4), "exit_ref_mps": hood.get("ref_mps"),
        "exit_dev_pct": round(hood.get("dev_pct", np.nan), 2),
        "worst_bin": c["worst_bin"], "worst_bin_dev_pct": None if c["worst_bin_dev_pct"] is None else round(c["worst_bin_dev_pct"], 2),
        "bins_judged": c["bins_judged"], "bins_missing": c["bins_missing"],
        "holds_on_recorded_bins": None if on_recorded is None else on_recorded["holds"],
        "worst_recorded_bin_dev_pct": None if on_recorded is None or on_recorded["worst_bin_dev_pct"] is None
        else round(on_recorded["worst_bin_dev_pct"], 2),
        "envelope_dev_mm": None if c["envelope_dev_mm"] is None else round(c["envelope_dev_mm"], 1),
        "envelope_lower_bins_excluded": c["envelope_lower_bins_excluded"],
        "lost_share": round(s["mass_balance"]["lost_share"] or 0.0, 3),
        "lost_share_ref": round(json.loads((RESULTS / base / "summary.json").read_text())["mass_balance"]["lost_share"] or 0.0, 3),
        "final_atoms": m.get("final_atoms"), "final_atoms_ref": ref_m.get("final_atoms"),
        "wall_time_s": round(m.get("wall_time_s") or 0.0, 1), "n_procs": m.get("n_procs"),
        "wall_time_ref_s": round(ref_m.get("wall_time_s") or 0.0, 1), "n_procs_ref": ref_m.get("n_procs"),
        "command": f"chute dem run cases/dem/{run_dir.name}.yaml --out out/cg/{run_dir.name} --np {m.get('n_procs')} "
                   f"--no-analyse; chute dem analyse out/cg/{run_dir.name}",
    }


def run(case: Path, n_procs: int) -> None:
    out = RUNS / case.stem
    RUNS.mkdir(parents=True, exist_ok=True)
    with open(RUNS / f"{case.stem}.log", "w") as fh:
        subprocess.check_call(CHUTE + ["-q", "dem", "run", str(case), "--out", str(out), "--overwrite", "--np",
                                       str(n_procs), "--no-analyse"], cwd=ROOT, stdout=fh, stderr=subprocess.STDOUT)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("action", choices=["run", "compare"])
    ap.add_argument("cases", nargs="*")
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--reanalyse", action="store_true", help="reduce every run again (after an analysis change)")
    args = ap.parse_args(argv)
    for c in args.cases if args.action == "run" else []:
        run(Path(c).resolve(), args.np)
    rows = []
    for run_dir in sorted(p for p in RUNS.glob("*_cg*") if (p / "run.json").is_file() and not p.name.startswith(".")):
        if not (RESULTS / base_and_k(run_dir.name)[0] / "run.json").is_file():
            continue  # no full-size run to compare with (e.g. a changed case at its largest valid k)
        m = json.loads((run_dir / "run.json").read_text())
        if m.get("exit_code", 0) != 0 or m.get("final_atoms") is None:
            continue
        if args.reanalyse or not (run_dir / "summary.json").is_file() \
                or (run_dir / "summary.json").stat().st_mtime < (run_dir / "run.json").stat().st_mtime:
            t = time.perf_counter()
            subprocess.check_call(CHUTE + ["-q", "dem", "analyse", str(run_dir)], cwd=ROOT, stdout=subprocess.DEVNULL)
            print(f"analysed {run_dir.name} in {time.perf_counter() - t:.1f} s", file=sys.stderr)
        rows.append(row_for(run_dir))
    rows.sort(key=lambda r: (r["case"], r["k"]))
    table = pd.DataFrame(rows)
    print(table.drop(columns=["command"]).to_string(index=False))
    if rows:
        with open(RESULTS / "coarse_graining.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        for case, group in table.groupby("case"):
            ok = group[group.holds]
            ok_rec = group[group.holds_on_recorded_bins == True]  # noqa: E712 (None where there are no recordings)
            print(f"{case}: largest k that holds: {ok.k.max() if len(ok) else 'none'} on every bin; "
                  f"{ok_rec.k.max() if len(ok_rec) else 'none'} on the bins the recordings hold (tried {sorted(group.k)})")


if __name__ == "__main__":
    main()
