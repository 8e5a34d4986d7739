"""Does ``chute calibrate`` find again what it measured?  (issue 14, docs/calibration.md#recovery)

For the slump and the hopper test (cases/calibration/recovery_{slump,hopper}.yaml, 10 mm
spheres), three "measurements" are made by chute itself at known rolling frictions
(low, middle, high of the default bracket 0..0.5), each with a seed that none of the
calibration's own runs uses; each is written as the rig would give it (a measured CSV
of diameter, height, time(s) and a side-image profile CSV of edge points), and
calibrated against with the default procedure (3 seeds per value, 2 refinements, the
confirming run).  The bracket runs are shared between the three calibrations through
``--cache`` (runs by deck hash): the initial bracket is run once, refinements where the
truths' adaptive brackets agree are run once.

Pass criteria (issue 14): every truth inside its stated 95 % interval, and within
±0.1 × the range span (0.5, so ±0.05) of the truth.

    .venv/bin/python benchmarks/calibration_recovery.py [--tests slump,hopper] [--jobs 2] [--out out/recovery]
        [--again slump:0.4=80000027,81000031]    # the same truth measured again on fresh seeds
        [--reanalyse]                            # the runs already in OUT analysed again
    .venv/bin/python benchmarks/calibration_recovery.py --bench   # only time one calibration per test

writes ``OUT/recovery.json`` (and each calibration's folder); the recorded result is
``cases/calibration/results/recovery/recovery.json``.  ``one_calibration`` times one
calibration (``make bench``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from chutecli.calibrate.bench import run_bench  # noqa: E402
from chutecli.calibrate.measure import measure_run, write_measurement  # noqa: E402
from chutecli.calibrate.measured import load_measured, with_profile, write_measured_csv, write_profile_csv  # noqa: E402
from chutecli.calibrate.procedure import DEFAULT_VALUES, CalibrationError, calibrate, replicate_seed  # noqa: E402
from chutecli.dem.engine import EngineProfile  # noqa: E402
from chutecli.spec.loader import load_case  # noqa: E402
from chutecli.spec.overrides import with_overrides  # noqa: E402

PARAMETER = "material.rolling_friction"
CASES = {t: ROOT / "cases" / "calibration" / f"recovery_{t}.yaml" for t in ("slump", "hopper")}
#: The known values: low, middle, high of the default bracket (none on its grid of midpoints).
TRUTHS = (0.1, 0.22, 0.4)
#: The truths' seeds: far from the calibration's (dem.seed + i x 1000003, i < 3).
TRUTH_SEEDS = (77_000_011, 78_000_017, 79_000_023)
SPAN = DEFAULT_VALUES[PARAMETER][-1] - DEFAULT_VALUES[PARAMETER][0]
TOLERANCE = 0.1 * SPAN
RECORDED = ROOT / "cases" / "calibration" / "results" / "recovery"


def make_truth(test: str, truth: float, seed: int, folder: Path, profile: EngineProfile):
    """One measurement by chute at a known value: the run, its measured CSV and profile CSV."""
    case = with_overrides(load_case(CASES[test]), {PARAMETER: truth, "dem.seed": seed})
    run = folder / "run"
    if not (run / "bench.json").is_file():
        run_bench(case, test, run, profile, overwrite=True)
    result = measure_run(run)
    write_measurement(result)
    command = f"benchmarks/calibration_recovery.py: {PARAMETER} = {truth:g}, dem.seed = {seed}"
    measured = write_measured_csv(result, folder / "measured.csv", command=command, leave_out=("angle_of_repose_deg",))
    profile_csv = write_profile_csv(result, folder / "profile.csv", command=command)
    return with_profile(load_measured(measured, test), profile_csv)


def recover(test: str, out: Path, jobs: int, profile: EngineProfile, truths=TRUTHS,
            extra: tuple[tuple[float, int], ...] = (), reanalyse: bool = False) -> list[dict]:
    """Calibrate against each truth (its seed from TRUTH_SEEDS) and the ``extra`` truths
    (value, seed): further measurements at a known value on fresh seeds.  ``reanalyse``:
    analyse the runs already in ``out`` again (no engine run unless a confirming run's
    value changed)."""
    rows = []
    case = load_case(CASES[test])
    planned = [(truth, seed, f"truth_{truth:g}") for truth, seed in zip(truths, TRUTH_SEEDS)]
    planned += [(truth, seed, f"truth_{truth:g}_seed{seed}") for truth, seed in extra]
    for truth, seed, name in planned:
        folder = out / test / name
        measured = make_truth(test, truth, seed, folder, profile)
        t0 = time.monotonic()
        try:
            res = calibrate(case, test, measured, folder / "calibration", profile, parameter=PARAMETER, jobs=jobs,
                            seeds=3, refine=2, cache=out / "cache", overwrite=True, reanalyse=reanalyse,
                            say=lambda s: print(s, flush=True))
        except CalibrationError as exc:
            rows.append({"test": test, "truth": truth, "truth_seed": seed, "error": str(exc)})
            continue
        lo, hi = res.interval
        row = {
            "test": test, "truth": truth, "truth_seed": seed, "estimate": res.overall,
            "uncertainty": res.overall_uncertainty, "interval_95": [lo, hi], "inside_interval": lo <= truth <= hi,
            "error": res.overall - truth, "within_tolerance": abs(res.overall - truth) <= TOLERANCE,
            "tolerance": TOLERANCE, "bracket": res.values, "refinements": res.refinements,
            "used": [q.quantity for q in res.quantities if q.determinable and q.parameter is not None],
            "not_determining": {q.quantity: q.note for q in res.quantities if not q.determinable},
            "smallest_resolvable_change": res.smallest_resolvable_change,
            "undetermined_stretches": res.unresolved,
            "identifiability": res.identifiability,
            "consistency": res.consistency,
            "flags": [f for f in res.flags if not f.startswith("run at ")],
            "confirm_average_error_pct": res.average_error_pct,
            "runs": len(res.runs) + (res.confirm is not None), "wall_time_s": time.monotonic() - t0,
        }
        print(json.dumps({k: row[k] for k in ("test", "truth", "estimate", "interval_95", "inside_interval",
                                              "within_tolerance", "wall_time_s")}), flush=True)
        rows.append(row)
    return rows


def one_calibration(test: str, jobs: int = 2, truth: float = TRUTHS[1]) -> dict:
    """One default calibration on ``jobs`` processes, no cache (make bench): its wall time
    [s], the CPU time of its engine runs and of chute itself [s], the runs it made and the
    load average over it (on a shared machine the wall time measures the load too)."""
    import os
    import resource
    import tempfile

    def cpu() -> tuple[float, float]:
        own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime

    profile = EngineProfile.find(None, n_procs=1)
    with tempfile.TemporaryDirectory() as tmp:
        measured = make_truth(test, truth, TRUTH_SEEDS[1], Path(tmp) / "truth", profile)
        (own0, kids0), load0, t0 = cpu(), os.getloadavg()[0], time.monotonic()
        res = calibrate(load_case(CASES[test]), test, measured, Path(tmp) / "cal", profile, parameter=PARAMETER,
                        jobs=jobs, seeds=3, refine=2)
        wall, (own1, kids1), load1 = time.monotonic() - t0, cpu(), os.getloadavg()[0]
    return {"wall_s": wall, "engine_cpu_s": kids1 - kids0, "chute_cpu_s": own1 - own0,
            "runs": len(res.runs) + (res.confirm is not None), "load_before": load0, "load_after": load1}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", default="slump,hopper")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "recovery")
    ap.add_argument("--record", action="store_true", help=f"copy recovery.json into {RECORDED}")
    ap.add_argument("--again", action="append", default=[], metavar="TEST:VALUE=SEED[,SEED...]",
                    help="also calibrate against TEST's truth VALUE measured with these fresh seeds (repeatable), "
                         "e.g. slump:0.4=80000027,81000031")
    ap.add_argument("--reanalyse", action="store_true",
                    help="analyse the runs already in --out again (after a change of the analysis; no engine run "
                         "unless a confirming run's value changed)")
    ap.add_argument("--bench", action="store_true",
                    help="only time one default calibration of each test, no cache (what make bench prints)")
    args = ap.parse_args(argv)
    if args.bench:
        import os

        for test in args.tests.split(","):
            t = one_calibration(test, jobs=args.jobs)
            print(f"{test}: {t['wall_s']:.1f} s wall on {os.cpu_count()} cores (--jobs {args.jobs}), {t['runs']} runs, "
                  f"{t['engine_cpu_s']:.0f} s CPU in LIGGGHTS + {t['chute_cpu_s']:.0f} s in chute, "
                  f"load {t['load_before']:.1f} -> {t['load_after']:.1f}", flush=True)
        return 0
    extra: dict[str, list[tuple[float, int]]] = {}
    for text in args.again:
        test, _, rest = text.partition(":")
        value, _, seeds = rest.partition("=")
        try:
            extra.setdefault(test, []).extend((float(value), int(s)) for s in seeds.split(","))
        except ValueError:
            ap.error(f"--again: expected TEST:VALUE=SEED[,SEED...], got {text!r}")
        if test not in CASES:
            ap.error(f"--again: unknown test in {text!r}")
        # fresh: no truth's and none of the calibration's own (3 replicates, dem.seed + i x stride)
        used = set(TRUTH_SEEDS) | {replicate_seed(load_case(CASES[test]).dem.seed, i) for i in range(3)}
        if any(s in used for _, s in extra[test]):
            ap.error(f"--again: {text!r} names a seed already used")
    profile = EngineProfile.find(None, n_procs=1)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for test in args.tests.split(","):
        rows += recover(test, args.out, args.jobs, profile, extra=tuple(extra.get(test, ())), reanalyse=args.reanalyse)
        summary = {"parameter": PARAMETER, "span": SPAN, "tolerance": TOLERANCE, "truths": TRUTHS,
                   "command": "benchmarks/calibration_recovery.py " + " ".join(argv or sys.argv[1:]),
                   "results": rows,
                   "passed": sum(bool(r.get("inside_interval") and r.get("within_tolerance")) for r in rows),
                   "of": len(rows)}
        (args.out / "recovery.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"{summary['passed']} of {summary['of']} recovered within their 95 % interval and ±{TOLERANCE:g}")
    if args.record:
        RECORDED.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out / "recovery.json", RECORDED / "recovery.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
