"""Which sphere size gives the slump test's results at full size?  (issue 14, docs/calibration.md#full-size)

Runs the paper's slump case (cases/calibration/uow_pellets_slump.yaml) at each
rolling friction, seed and sphere diameter asked for, one LIGGGHTS process at a time,
and measures each run as the rig would (heap diameter, height, time to form it, angle of
repose from the side profile, spread radius, share of the fill in the heap), with the
engine's CPU time (getrusage of the children).  Each size is then compared with full size
(4.65 mm, the pellets' equivalent volume diameter, Table 1) on the same value and seed,
against the stated measurement uncertainties (diameter ±5 mm, height ±2.5 mm, spread
radius ±2.5 mm, time ±0.08 s, angle: the two fits' standard errors in quadrature, at least
0.5° each).

    .venv/bin/python benchmarks/calibration_sizes.py --mu-r 0.1,0.2 --seeds 1,2 --sizes 0.01,0.006,0.00465 \
        --out out/sizes [--record]

``--seeds`` are replicate indices: dem.seed + i x 1 000 003 with i = index - 1 (so 1 is the
case's own seed).  Writes ``OUT/sizes.json``; a run already measured in ``OUT`` is reused.
The recorded result is ``cases/calibration/results/sizes/sizes.json``.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from chutecli.calibrate.bench import run_bench  # noqa: E402
from chutecli.calibrate.measure import angle_of_repose, measure_run  # noqa: E402
from chutecli.calibrate.procedure import replicate_seed  # noqa: E402
from chutecli.dem.engine import EngineProfile  # noqa: E402
from chutecli.spec.loader import load_case  # noqa: E402
from chutecli.spec.overrides import with_overrides  # noqa: E402

CASE = ROOT / "cases" / "calibration" / "uow_pellets_slump.yaml"
FULL_SIZE_M = 0.00465
RECORDED = ROOT / "cases" / "calibration" / "results" / "sizes"
#: Stated measurement uncertainties of a side / top camera (docs/calibration.md), SI units.
UNCERTAINTY = {"heap_diameter_m": 0.005, "heap_height_m": 0.0025, "spread_radius_m": 0.0025, "heap_time_s": 0.08}
ANGLE_FLOOR_DEG = 0.5


def _children_cpu_s() -> float:
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return kids.ru_utime + kids.ru_stime


def one_run(mu_r: float, index: int, size_m: float, out: Path, profile: EngineProfile) -> dict:
    """One slump run at rolling friction ``mu_r``, replicate ``index`` and sphere diameter
    ``size_m`` [m]; its measured quantities and the engine's CPU time [s]."""
    base = load_case(CASE)
    seed = replicate_seed(base.dem.seed, index - 1)
    case = with_overrides(base, {"material.rolling_friction": mu_r, "dem.seed": seed,
                                 "dem.particle_diameter_m": size_m})
    folder = out / f"mu{mu_r:g}_seed{index}_d{size_m * 1000:g}mm"
    record = folder / "size_run.json"
    if record.is_file():
        return json.loads(record.read_text())
    cpu0 = _children_cpu_s()
    run_bench(case, "slump", folder, profile, overwrite=True)
    cpu = _children_cpu_s() - cpu0
    m = measure_run(folder)
    q = m.quantities
    row = {"mu_r": mu_r, "seed_index": index, "seed": seed, "size_m": size_m, "engine_cpu_s": cpu,
           "wall_s": m.wall_time_s, "quantities": q, "flags": m.flags,
           "heap_share": m.final.get("mass_in_heap_share"), "fill_mass_kg": m.fill_mass_kg,
           "angle_se_deg": angle_of_repose(m.profile["x_m"].to_numpy(), m.profile["z_m"].to_numpy())[1]}
    record.write_text(json.dumps(row, indent=1) + "\n")
    return row


def compare(row: dict, full: dict) -> dict:
    """Each quantity's difference from full size on the same value and seed, in stated
    uncertainties; ``matches`` when every one is within 1."""
    out = {}
    for key, u in UNCERTAINTY.items():
        a, b = row["quantities"].get(key), full["quantities"].get(key)
        if a is None or b is None:
            continue
        out[key] = {"difference": a - b, "in_uncertainties": (a - b) / u}
    a, b = row["quantities"].get("angle_of_repose_deg"), full["quantities"].get("angle_of_repose_deg")
    if a is not None and b is not None:
        sa = max(row.get("angle_se_deg") or 0.0, ANGLE_FLOOR_DEG)
        sb = max(full.get("angle_se_deg") or 0.0, ANGLE_FLOOR_DEG)
        out["angle_of_repose_deg"] = {"difference": a - b, "in_uncertainties": (a - b) / (sa**2 + sb**2) ** 0.5}
    return {"differences": out, "matches": all(abs(v["in_uncertainties"]) <= 1 for v in out.values())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu-r", default="0.1,0.2")
    ap.add_argument("--seeds", default="1,2", help="replicate indices (1 = the case's own dem.seed)")
    ap.add_argument("--sizes", default="0.01,0.006,0.00465", help="sphere diameters [m]; 0.00465 is compared against")
    ap.add_argument("--runs", default="", help="only these mu_r:index pairs, e.g. 0.2:2,0.1:1 (default: every pair)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "sizes")
    ap.add_argument("--record", action="store_true", help=f"copy sizes.json into {RECORDED}")
    args = ap.parse_args(argv)
    profile = EngineProfile.find(None, n_procs=1)
    sizes = [float(s) for s in args.sizes.split(",")]
    pairs = ([(float(m), int(i)) for m, i in (p.split(":") for p in args.runs.split(","))] if args.runs else
             [(float(m), int(i)) for m in args.mu_r.split(",") for i in args.seeds.split(",")])
    args.out.mkdir(parents=True, exist_ok=True)
    rows, comparisons = [], []
    for mu_r, index in pairs:
        runs = {}
        for size in sizes:
            r = one_run(mu_r, index, size, args.out, profile)
            rows.append(r)
            runs[size] = r
            q = r["quantities"]
            print(f"mu_r {mu_r:g} seed {index} d {size * 1000:g} mm: "
                  + ", ".join(f"{k} {v:.4g}" for k, v in q.items() if isinstance(v, float))
                  + f"; {r['engine_cpu_s']:.0f} s CPU", flush=True)
        if FULL_SIZE_M in runs:
            for size, r in runs.items():
                if size != FULL_SIZE_M:
                    c = compare(r, runs[FULL_SIZE_M]) | {"mu_r": mu_r, "seed_index": index, "size_m": size}
                    comparisons.append(c)
                    print(json.dumps(c), flush=True)
        summary = {"case": str(CASE.relative_to(ROOT)), "full_size_m": FULL_SIZE_M, "uncertainty": UNCERTAINTY,
                   "command": "benchmarks/calibration_sizes.py " + " ".join(argv or sys.argv[1:]),
                   "runs": rows, "comparisons": comparisons}
        (args.out / "sizes.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.record:
        RECORDED.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out / "sizes.json", RECORDED / "sizes.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
