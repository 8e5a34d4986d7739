"""DEM benchmarks (part of ``make bench``): wrapper overhead, dump parsing, engine throughput.

Every figure is measured on the smoke case (cases/smoke_hood.yaml), real LIGGGHTS runs:
* wrapper overhead: ``chute dem run --no-analyse`` against the engine run by hand on the
  same deck (``liggghts -in in.transfer`` in a copy of the rendered folder), wall-time ratio;
* dump parsing throughput (MB/s) of the run's dump series, against reading the same bytes
  with numpy (``np.fromfile``) and against ``np.loadtxt`` on the same frames, and the time
  this parser needs for 1 GB at that rate;
* particle-timesteps per second for 1 and 2 MPI processes (domain split across the belt),
  from the engine's own thermo output (atoms x steps over CPU time);
* cost per simulated second once the stream is steady (from 0.7 s on), for the smoke run and
  a run twice as long: it must stay flat, since particles past the receiving belt are deleted;
* binary dump reading (GB/s) of the smoke run's dumps, and of the largest binary run under
  out/ when there is one, against reading the same bytes with ``np.fromfile``;
* peak memory of the streaming reduction (``tracemalloc``) against holding every frame of
  the same run, as the reduction did before (``list(read_series(...))``);
* a 5 mm, 2 t/h transfer (hood, spoon, trajectory; 2 s simulated) on 2 processes, wall time;
* the full-scale figures at the largest valid coarse-graining factor, from the recorded
  runs' manifests in cases/dem/results (re-run them with benchmarks/paper_dem.py).
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "cases" / "smoke_hood.yaml"
CHUTE = [sys.executable, "-m", "chutecli", "-q"]
_THERMO = re.compile(r"^\s*(\d+)\s+([-+0-9.eE]+)\s+(\d+)\s+(?:[-+0-9.eE]+\s+){5}([-+0-9.eE]+)\s*$")


def thermo(screen: Path) -> np.ndarray:
    """(step, time, atoms, cpu) rows of a screen log."""
    rows = [tuple(float(g) for g in m.groups()) for m in map(_THERMO.match, screen.read_text().splitlines()) if m]
    return np.array(rows)


#: CPU seconds (user + system) of the children of the last :func:`timed` command.
LAST_CPU_S = [0.0]


def timed(cmd, cwd=None) -> float:
    """Wall seconds of a command; its CPU seconds (with its children's) go to LAST_CPU_S."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    LAST_CPU_S[0] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall


def case_variant(tmp: Path, **dem) -> Path:
    data = yaml.safe_load(SMOKE.read_text())
    data["dem"].update(dem)
    for rec in data.get("recordings", []):
        rec["file"] = str(ROOT / "cases" / rec["file"])
    path = tmp / f"smoke_{'_'.join(f'{k}{v}' for k, v in dem.items()) or 'base'}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def particle_steps_per_s(screen: Path) -> float:
    t = thermo(screen)
    steps = np.diff(t[:, 0])
    atoms = 0.5 * (t[1:, 2] + t[:-1, 2])
    cpu = t[-1, 3] - t[0, 3]
    return float(np.sum(steps * atoms) / cpu)


def steady_cost(screen: Path, t_from: float = 0.7) -> float:
    """CPU seconds per simulated second over t >= t_from."""
    t = thermo(screen)
    sel = t[t[:, 1] >= t_from]
    return float((sel[-1, 3] - sel[0, 3]) / (sel[-1, 1] - sel[0, 1]))


def binary_read(directory: Path) -> tuple[float, float, float, int]:
    """(GB read, GB/s chute's reader, GB/s np.fromfile, frames) over a run's binary dumps."""
    from chutecli.dem.dumps import dump_files, read_series

    files = [f for f in dump_files(directory) if f.suffix == ".bin"]
    if not files:
        return 0.0, 0.0, 0.0, 0
    size = sum(f.stat().st_size for f in files) / 1e9
    for f in files:  # both readers from the page cache
        np.fromfile(f, dtype=np.uint8)
    t0 = time.perf_counter()
    n = sum(1 for _ in read_series(directory))  # as the reduction reads them
    t_read = time.perf_counter() - t0
    t0 = time.perf_counter()
    for f in files:
        np.fromfile(f, dtype=np.uint8)
    t_raw = time.perf_counter() - t0
    return size, size / t_read, size / t_raw, n


def reduction_peak_mb(run_dir: Path) -> tuple[float, float, float]:
    """(peak MB of reduce_run, peak MB of holding every frame, MB of the largest frame)."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.dem.dumps import read_series

    tracemalloc.start()
    reduce_run(run_dir)
    _, peak_stream = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    tracemalloc.start()
    frames = list(read_series(run_dir / "dumps"))
    _, peak_all = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    biggest = max(sum(c.nbytes for c in f.columns.values()) for f in frames)
    del frames
    return peak_stream / 1e6, peak_all / 1e6, biggest / 1e6


def largest_binary_run() -> Path | None:
    runs = [p.parent.parent for p in (ROOT / "out").glob("**/dumps/columns.txt")
            if (p.parent.parent / "run.json").is_file() and any(p.parent.glob("particles_*.bin"))]
    size = {r: sum(f.stat().st_size for f in (r / "dumps").glob("particles_*.bin")) for r in runs}
    return max(size, key=size.get) if size else None


#: Full-scale runs at their largest valid coarse-graining factor (docs/coarse-graining.md).
RECORDED_FULL_SCALE = ("uow_hood_28tph_test2", "uow_hood_table3_test2_cg1p5", "uow_trajectory_5mps_35tph_cg2",
                       "uow_trajectory_5mps_35tph_feed1m_cg2")


def main() -> None:
    engine = shutil.which("liggghts")
    if engine is None:
        print("DEM benchmarks skipped: LIGGGHTS is not installed")
        return
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        case = case_variant(tmp)
        # wrapper overhead
        t_chute = timed(CHUTE + ["dem", "run", str(case), "--out", str(tmp / "w"), "--no-analyse"])
        c_chute = LAST_CPU_S[0]
        subprocess.run(CHUTE + ["dem", "render", str(case), "--out", str(tmp / "h")], check=True)
        t_hand = timed(["stdbuf", "-o0", "-e0", engine, "-in", "in.transfer"], cwd=tmp / "h")
        c_hand = LAST_CPU_S[0]
        # CPU time as well: on a shared machine the wall-time ratio measures the neighbours too
        print(f"wrapper overhead: chute dem run {t_chute:.1f} s wall / {c_chute:.1f} s CPU, engine by hand "
              f"{t_hand:.1f} s wall / {c_hand:.1f} s CPU; ratio {t_chute / t_hand:.3f} wall, {c_chute / c_hand:.3f} CPU")

        # dump parsing
        from chutecli.dem.dumps import dump_files, iter_frames

        files = [f for f in dump_files(tmp / "w" / "dumps") if f.suffix == ".dump"]
        if not files:  # the transfer deck writes binary dumps: parse the recorded text frames instead
            files = sorted((ROOT / "tests" / "data" / "smoke_run").glob("particles_*.dump"))
        size = sum(f.stat().st_size for f in files)
        t0 = time.perf_counter()
        n_frames = sum(1 for f in files for _ in iter_frames(f))
        t_parse = time.perf_counter() - t0
        t0 = time.perf_counter()
        for f in files:
            np.fromfile(f, dtype=np.uint8)
        t_raw = time.perf_counter() - t0
        t0 = time.perf_counter()
        for f in files:
            np.loadtxt(f, skiprows=9)
        t_loadtxt = time.perf_counter() - t0
        mb = size / 1e6
        print(f"dump parsing: {n_frames} frames, {mb:.1f} MB: chute {mb / t_parse:.0f} MB/s "
              f"(1 GB in {1000 / (mb / t_parse):.0f} s), np.fromfile (raw bytes) {mb / t_raw:.0f} MB/s, "
              f"np.loadtxt {mb / t_loadtxt:.0f} MB/s")

        # throughput, 1 and 2 MPI processes
        rate1 = particle_steps_per_s(tmp / "w" / "screen.log")
        mpirun = shutil.which("mpirun")
        if mpirun:
            timed(CHUTE + ["dem", "run", str(case), "--out", str(tmp / "np2"), "--np", "2", "--no-analyse"])
            rate2 = particle_steps_per_s(tmp / "np2" / "screen.log")
            print(f"throughput: {rate1 / 1e6:.2f} M particle-timesteps/s on 1 process, {rate2 / 1e6:.2f} M on 2 "
                  f"(x{rate2 / rate1:.2f}; the per-process CPU clock of rank 0)")
        else:
            print(f"throughput: {rate1 / 1e6:.2f} M particle-timesteps/s on 1 process (no mpirun for 2)")

        # steady cost, run twice as long
        long_case = case_variant(tmp, duration_s=2 * yaml.safe_load(SMOKE.read_text())["dem"]["duration_s"])
        timed(CHUTE + ["dem", "run", str(long_case), "--out", str(tmp / "long"), "--no-analyse"])
        c1, c2 = steady_cost(tmp / "w" / "screen.log"), steady_cost(tmp / "long" / "screen.log")
        c2_late = steady_cost(tmp / "long" / "screen.log", t_from=1.2)
        print(f"steady cost per simulated second: {c1:.1f} s (smoke run), {c2:.1f} s (twice as long), "
              f"{c2_late:.1f} s over its second half (flat: ratio {c2_late / c1:.2f})")

        # binary dumps and the streaming reduction
        for label, run_dir in (("smoke run", tmp / "w"), ("largest binary run in out/", largest_binary_run())):
            if run_dir is None:
                continue
            gb, rate, raw, n = binary_read(run_dir / "dumps")
            if n:
                print(f"binary dump reading ({label}, {run_dir.name}): {n} frames, {1000 * gb:.1f} MB: "
                      f"{rate:.2f} GB/s (np.fromfile on the same bytes {raw:.2f} GB/s)")
            stream, held, frame = reduction_peak_mb(run_dir)
            print(f"reduction peak memory ({label}): {stream:.1f} MB streaming against {held:.1f} MB holding every "
                  f"frame; largest frame {frame:.1f} MB (peak = {stream / frame:.1f} frames)")

        # the 5 mm, 2 t/h transfer on 2 processes
        transfer = ROOT / "cases" / "dem" / "bench_transfer_5mm_2tph.yaml"
        if mpirun and transfer.is_file():
            t = timed(CHUTE + ["dem", "run", str(transfer), "--out", str(tmp / "t5"), "--np", "2"])
            m = json.loads((tmp / "t5" / "run.json").read_text())
            print(f"5 mm, 2 t/h transfer, {m['duration_s']:g} s simulated, 2 processes: {t:.1f} s wall "
                  f"(run and analysis; engine {m['wall_time_s']:.1f} s, {m['final_atoms']} particles at the end)")

    # the full-scale runs, as recorded
    for name in RECORDED_FULL_SCALE:
        path = ROOT / "cases" / "dem" / "results" / name / "run.json"
        if path.is_file():
            m = json.loads(path.read_text())
            print(f"recorded full-scale run {name}: k = {m.get('coarse_graining', 1.0):g}, {m['duration_s']:g} s "
                  f"simulated, {m['wall_time_s']:.0f} s wall on {m['n_procs']} process(es), "
                  f"{m['final_atoms']} particles at the end")


if __name__ == "__main__":
    main()
