"""Time of `chute diagnose` (part of ``make bench``).

1. The analytic screening stage alone: the paper's Table 2 (hood, 2 m/s, 5 and 28 t/h)
   against Roberts, all six effects, best of 3 (goal: seconds).
2. A full diagnosis with its DEM confirmation on the smoke case: a baseline DEM run, a
   synthetic recording with air drag concealed (`chute synth`), then
   `chute diagnose --dem BASE --confirm-dem` (screening plus one more DEM run).
3. ``--resolve`` on the two smoke operating points (5 and 10 t/h) diagnosed together: a
   baseline and a drag recording per point, then `chute diagnose A B --dem BA --dem BB
   --resolve --jobs 2` (default: the best three candidates at two DEM values each, for both
   points: 12 DEM runs; issue 10's goal: <= 15 min on 2 cores).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "bench_diagnose"
CHUTE = [sys.executable, "-m", "chutecli", "-q"]


def screening_time(repeats: int = 3) -> tuple[float, str, int]:
    from chutecli.analysis.diagnosis import diagnose, operating_points
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings

    cases = [load_case(ROOT / "cases" / f) for f in ("uow_hood_2mps_5tph.yaml", "uow_hood_2mps_28tph.yaml")]
    recs = [load_recordings(c) for c in cases]
    best, verdict, evaluations = float("inf"), "", 0
    for _ in range(repeats):
        t = time.perf_counter()
        d = diagnose(operating_points(cases, recs, [None, None]))
        best = min(best, time.perf_counter() - t)
        verdict = d.verdict
    return best, verdict, evaluations


def _children_cpu_s() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


#: CPU seconds of the last :func:`_timed` command and its children (LIGGGHTS included): on a
#: shared machine the wall time says how loaded it was, the CPU time what the work costs.
LAST_CPU_S: list[float] = [0.0]


def _timed(cmd: list[str]) -> float:
    t, c = time.perf_counter(), _children_cpu_s()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    LAST_CPU_S[0] = _children_cpu_s() - c
    return time.perf_counter() - t


def full_with_dem() -> dict:
    if OUT.exists():
        shutil.rmtree(OUT)
    OUT.mkdir(parents=True)
    case = "cases/diagnose/smoke_transfer.yaml"
    base = OUT / "base"
    synth = OUT / "synth"
    diag = OUT / "diagnosis"
    times = {
        "baseline DEM run + analyse": _timed(CHUTE + ["dem", "run", case, "--out", str(base)]),
        "chute synth (air_drag=1.0, one DEM run)": _timed(
            CHUTE + ["synth", case, "--out", str(synth), "--effect", "air_drag=1.0", "--seed", "3"]),
        "chute diagnose --confirm-dem (screening + one DEM run)": _timed(
            CHUTE + ["diagnose", str(synth / "case.yaml"), "--dem", str(base), "--out", str(diag), "--confirm-dem"]),
    }
    import json

    d = json.loads((diag / "diagnosis.json").read_text())
    times["verdict"] = d["verdict"]
    times["screening_s (inside diagnose)"] = d["screening_s"]
    return times


def resolve_two_points(jobs: int = 2) -> dict:
    out = OUT / "resolve"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    cases = ["cases/diagnose/smoke_transfer.yaml", "cases/diagnose/smoke_transfer_10tph.yaml"]
    times = {}
    t, c = time.perf_counter(), _children_cpu_s()
    for i, case in enumerate(cases):
        subprocess.run(CHUTE + ["dem", "run", case, "--out", str(out / f"base{i}")], cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL)
        subprocess.run(CHUTE + ["synth", case, "--out", str(out / f"synth{i}"), "--effect", "air_drag=1.0", "--seed", "3"],
                       cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    times["baselines and recordings (4 DEM runs)"] = time.perf_counter() - t
    times["... their CPU time"] = _children_cpu_s() - c
    cmd = CHUTE + ["diagnose", *[str(out / f"synth{i}" / "case.yaml") for i in range(2)]]
    for i in range(2):
        cmd += ["--dem", str(out / f"base{i}")]
    times["chute diagnose --resolve (screening + DEM stage)"] = _timed(
        cmd + ["--out", str(out / "diagnosis"), "--resolve", "--jobs", str(jobs)])
    times["... its CPU time (all processes; / 2 = the wall time on 2 idle cores at best)"] = LAST_CPU_S[0]
    import os

    times["load average (1 min) at the end"] = f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    import json

    d = json.loads((out / "diagnosis" / "diagnosis.json").read_text())
    times["verdict (resolve; screening)"] = f"{d['verdict']}; {(d.get('resolve') or {}).get('screening_verdict')}"
    times["screening_s (inside diagnose)"] = d["screening_s"]
    times["DEM runs of the resolve stage"] = len((d.get("resolve") or {}).get("candidates") or []) and sum(
        len(c["values_run"]) - 1 for c in d["resolve"]["candidates"]) * 2
    return times


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["screening", "confirm", "resolve"], nargs="+",
                    default=["screening", "confirm", "resolve"])
    args = ap.parse_args(argv)
    if "screening" in args.only:
        t, verdict, _ = screening_time()
        print(f"  analytic screening, Table 2 (2 operating points, 18 bins, 6 effects): {t:.1f} s (verdict {verdict})")
    if "confirm" in args.only:
        for k, v in full_with_dem().items():
            print(f"  {k}: {v:.1f} s" if isinstance(v, float) else f"  {k}: {v}")
    if "resolve" in args.only:
        print("  --resolve on the two smoke operating points:")
        for k, v in resolve_two_points().items():
            print(f"    {k}: {v:.1f} s" if isinstance(v, float) else f"    {k}: {v}")


if __name__ == "__main__":
    main()
