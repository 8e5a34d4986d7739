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


#: Interleaved repeats of each reading figure (chute's reader, then np.fromfile, and again).
READ_REPEATS = 9


def binary_read(directory: Path, repeats: int = READ_REPEATS) -> dict:
    """Reading a run's binary dumps: chute's reader (``read_series``, as the reduction reads them:
    every frame's bytes in memory, its columns as arrays) against ``np.fromfile`` on the same
    files, both from the page cache.  Both read eagerly (the reader reads each file with
    ``np.fromfile``, no memory map), so neither defers its work to a later touch.

    Returned: ``gb`` read, ``frames``, and per reader the median GB/s over ``repeats``
    interleaved repeats, by CPU time of this process (``*_cpu``: what reading costs, which the
    neighbours' load barely changes) and by wall time (``*_wall``: which on a shared machine
    measures the neighbours too).
    """
    from chutecli.dem.dumps import dump_files, read_series

    files = [f for f in dump_files(directory) if f.suffix == ".bin"]
    if not files:
        return {"gb": 0.0, "frames": 0}
    size = sum(f.stat().st_size for f in files) / 1e9

    def chute() -> int:
        return sum(1 for _ in read_series(directory))

    def raw() -> int:
        for f in files:
            np.fromfile(f, dtype=np.uint8)
        return len(files)

    n = chute()  # warm the page cache
    times: dict[str, list] = {"chute": [], "fromfile": []}
    for _ in range(repeats):
        for name, fn in (("chute", chute), ("fromfile", raw)):
            c0, w0 = time.process_time(), time.perf_counter()
            fn()
            times[name].append((time.process_time() - c0, time.perf_counter() - w0))
    out = {"gb": size, "frames": n}
    for name, t in times.items():
        t = np.array(t)
        out[f"{name}_cpu"], out[f"{name}_wall"] = size / np.median(t[:, 0]), size / np.median(t[:, 1])
    return out


def _traced_peak_mb(func) -> float:
    """Peak MB that ``func()`` allocates (``tracemalloc``; numpy's buffers are traced)."""
    tracemalloc.start()
    try:
        func()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def reduction_peak_mb(run_dir: Path) -> dict:
    """Peak MB of ``reduce_run`` (streaming), of ``reduce_run(keep_samples=True)`` (the samples
    kept, as the reduction did for every run before), and of holding every frame; the largest
    frame's MB."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.dem.dumps import read_series

    reduce_run(run_dir)  # once untraced: first-call allocations (imports, caches) are not the reduction's
    out = {"streaming": _traced_peak_mb(lambda: reduce_run(run_dir)),
           "samples_kept": _traced_peak_mb(lambda: reduce_run(run_dir, keep_samples=True)),
           "every_frame": _traced_peak_mb(lambda: list(read_series(run_dir / "dumps")))}
    out["largest_frame"] = max(sum(c.nbytes for c in f.columns.values()) for f in read_series(run_dir / "dumps")) / 1e6
    return out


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
            r = binary_read(run_dir / "dumps")
            if r["frames"]:
                print(f"binary dump reading ({label}, {run_dir.name}): {r['frames']} frames, {1000 * r['gb']:.1f} MB, "
                      f"median of {READ_REPEATS} interleaved repeats: chute {r['chute_cpu']:.2f} "
                      f"GB/s of CPU time ({r['chute_wall']:.2f} GB/s wall), np.fromfile on the same bytes "
                      f"{r['fromfile_cpu']:.2f} GB/s ({r['fromfile_wall']:.2f} wall); load {os.getloadavg()[0]:.1f}")
            m = reduction_peak_mb(run_dir)
            print(f"reduction peak memory ({label}): {m['streaming']:.1f} MB streaming, {m['samples_kept']:.1f} MB with "
                  f"the samples kept, {m['every_frame']:.1f} MB holding every frame; largest frame "
                  f"{m['largest_frame']:.1f} MB (streaming peak = {m['streaming'] / m['largest_frame']:.1f} frames)")

        # the 5 mm, 2 t/h transfer on 2 processes, full size and coarse-grained (k = 1.5)
        for name in ("bench_transfer_5mm_2tph", "bench_transfer_5mm_2tph_cg1p5"):
            transfer = ROOT / "cases" / "dem" / f"{name}.yaml"
            if mpirun and transfer.is_file():
                t = timed(CHUTE + ["dem", "run", str(transfer), "--out", str(tmp / name), "--np", "2"])
                m = json.loads((tmp / name / "run.json").read_text())
                print(f"{name}: {m['duration_s']:g} s simulated, 2 processes, k = {m.get('coarse_graining', 1.0):g}: "
                      f"{t:.1f} s wall, {LAST_CPU_S[0]:.1f} s CPU (run and analysis; engine {m['wall_time_s']:.1f} s, "
                      f"{m['final_atoms']} particles at the end); load {os.getloadavg()[0]:.1f}")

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
