"""Time of `chute diagnose` (part of ``make bench``).

1. The analytic screening stage alone: the paper's Table 2 (hood, 2 m/s, 5 and 28 t/h)
   against Roberts, all six effects, best of 3 (goal: seconds).
2. A full diagnosis with its DEM confirmation on the smoke case: a baseline DEM run, a
   synthetic recording with air drag concealed (`chute synth`), then
   `chute diagnose --dem BASE --confirm-dem` (screening plus one more DEM run).
3. ``--resolve`` on the two smoke operating points (5 and 10 t/h) diagnosed together: a
   baseline and a drag recording per point, then `chute diagnose A B --dem BA --dem BB
   --resolve --jobs 2` (default: the best three candidates at two DEM values each, for both
   points: 12 DEM runs, plus one per candidate and point whose DEM fit stops at its emulator's
   edge; issue 10's goal: <= 15 min on 2 cores).

``make bench-diagnose`` prints 1 and 3 alone (``--only screening resolve``); ``make bench`` all three.
Wall times measure the machine's load as much as the work: the CPU times (this process's for the
screening, every child's - LIGGGHTS included - for the DEM) and the load average are printed beside.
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
    best, verdict, cpu = float("inf"), "", float("inf")
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        d = diagnose(operating_points(cases, recs, [None, None]))
        best = min(best, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
        verdict = d.verdict
    return best, verdict, cpu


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
    times["whole --resolve benchmark (4 DEM runs + diagnose), wall"] = time.perf_counter() - t
    times["... CPU"] = _children_cpu_s() - c
    import os

    times["load average (1 min) at the end"] = f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    import json

    d = json.loads((out / "diagnosis" / "diagnosis.json").read_text())
    times["verdict (resolve; screening)"] = f"{d['verdict']}; {(d.get('resolve') or {}).get('screening_verdict')}"
    times["screening_s (inside diagnose)"] = d["screening_s"]
    r = d.get("resolve") or {}
    plan = json.loads((out / "diagnosis" / "resolve" / "resolve_plan.json").read_text())
    times["DEM runs of the resolve stage (planned, with any added at an edge)"] = len(plan["runs"])
    times["... used by the refit (both operating points complete)"] = sum(
        len(c["values_run"]) - 1 for c in r.get("candidates") or []) * 2
    for note in r.get("notes") or []:
        times[f"    note {len([k for k in times if k.strip().startswith('note')]) + 1}"] = note
    times["... of them added at an emulator's edge"] = len(r.get("extended") or []) * 2
    for c in r.get("candidates") or []:
        lo, hi = c["interval"]
        times[f"    {c['effect']}"] = (f"DEM value {c['value']:.4g} (95 % {lo:.4g}-{hi:.4g}; screening "
                                      f"{c['screening_value']:.4g}), values run {[round(v, 4) for v in c['values_run']]}, "
                                      f"{'accepted' if c['accepted'] else 'rejected: ' + '; '.join(c['rejected_because'])}")
    return times


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["screening", "confirm", "resolve"], nargs="+",
                    default=["screening", "confirm", "resolve"])
    args = ap.parse_args(argv)
    import os

    print(f"  load average (1 min) at the start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    if "screening" in args.only:
        t, verdict, cpu = screening_time()
        print(f"  analytic screening, Table 2 (2 operating points, 18 bins, 6 effects): {t:.1f} s wall, "
              f"{cpu:.1f} s CPU, best of 3 (verdict {verdict})")
    if "confirm" in args.only:
        for k, v in full_with_dem().items():
            print(f"  {k}: {v:.1f} s" if isinstance(v, float) else f"  {k}: {v}")
    if "resolve" in args.only:
        print("  --resolve on the two smoke operating points:")
        for k, v in resolve_two_points().items():
            print(f"    {k}: {v:.1f} s" if isinstance(v, float) else f"    {k}: {v}")


if __name__ == "__main__":
    main()
