"""DEM benchmarks (part of ``make bench``): every figure issue 11's "Must show" asks for, in one go.

Real LIGGGHTS runs, about 10 minutes on an idle 2-core machine (CPU time is printed beside every
wall time: on a shared machine the wall time measures the neighbours too):
* ``chute dem run --no-analyse`` against ``liggghts -in in.transfer`` by hand on the same deck
  (the smoke case, cases/smoke_hood.yaml), interleaved pairs, CPU-time ratio per pair;
* particle-timesteps per CPU second and process: the smoke case on 1 and 2 processes, and the
  engine variants of benchmarks/dem_engine_floor.py (the shipped deck, the text dumps it replaced,
  and the changes tried and left), and the cost per simulated second once the stream is steady;
* the 5 mm, 2 t/h transfer (hood, spoon, trajectory; 2 s simulated) on 2 processes at k = 1.5 and
  at full size, and k = 1.5's tables judged against full size (issue 11's tolerances);
* the 28 t/h hood and the 35 t/h trajectory at their largest valid k on 2 processes, judged
  against the recorded full-size runs in cases/dem/results/;
* binary dump reading (GB/s) against ``np.fromfile`` on the same bytes, and the streaming
  reduction's peak memory (``tracemalloc``) against holding every frame, on the smoke run and
  the 35 t/h trajectory.
"""

from __future__ import annotations

import compileall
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
sys.path.insert(0, str(ROOT))  # run as a script (make bench-dem), its sibling benchmarks are imported as a package
SMOKE = ROOT / "cases" / "smoke_hood.yaml"
CHUTE = [sys.executable, "-m", "chutecli", "-q"]
#: ``chute`` run in-process by benchmarks/chute_own_cpu.py, which records its own CPU apart from the engine's.
CHUTE_OWN_CPU = [sys.executable, str(ROOT / "benchmarks" / "chute_own_cpu.py")]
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


def engine_clock(t: np.ndarray) -> np.ndarray:
    """The thermo's time column [s] made cumulative over the deck's ``run`` commands.  LIGGGHTS restarts
    it at every ``run`` (the transfer deck has two or three: ``run 1``, the contact window's ``run ... upto``
    and the last), so its last value is the last run's alone; before this, ``particle_steps_per_s`` divided
    the whole run's particle-timesteps by that (13.3 M on the smoke case, 2026-12-16: about 4 x too high) and
    the steady cost came out negative.  It is rank 0's elapsed time (wall clock), not CPU time."""
    c = t[:, 3]
    step = np.diff(c, prepend=0.0)
    step[step < 0] = c[step < 0]  # a restart: the new run's first value is its own time since it began
    return np.cumsum(step)


def particle_steps(screen: Path) -> float:
    """Particle-timesteps of a run: each thermo interval's steps times its mean particle count."""
    t = thermo(screen)
    return float(np.sum(np.diff(t[:, 0]) * 0.5 * (t[1:, 2] + t[:-1, 2])))


def particle_steps_per_s(screen: Path) -> float:
    """Particle-timesteps per second of the engine's own clock (:func:`engine_clock`: elapsed, rank 0)."""
    t = thermo(screen)
    return particle_steps(screen) / float(engine_clock(t)[-1])


def steady_cost(screen: Path, t_from: float = 0.7) -> float:
    """Engine seconds (rank 0's clock, :func:`engine_clock`) per simulated second over t >= t_from."""
    t = thermo(screen)
    clock = engine_clock(t)
    sel = t[:, 1] >= t_from
    return float((clock[sel][-1] - clock[sel][0]) / (t[sel, 1][-1] - t[sel, 1][0]))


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


#: Interleaved pairs of the wrapper measurement (chute dem run, liggghts by hand) on the smoke case.
WRAPPER_PAIRS = 5

#: The issue's full-scale runs at their largest valid k, run on 2 processes, each with its full-size
#: reference (recorded tables in cases/dem/results/) and the bins judged: (case, reference, judged on).
FULL_SCALE = (
    ("uow_hood_28tph_test2_cg2", "uow_hood_28tph_test2", "the bins Table 2 records"),
    ("uow_trajectory_5mps_35tph_feed1m_cg2", "uow_trajectory_5mps_35tph_feed1m", "the envelope"),
)
#: The 5 mm, 2 t/h transfer: full size first (the reference), then the coarse-grained runs judged against it.
TRANSFER_5MM = ("bench_transfer_5mm_2tph", "bench_transfer_5mm_2tph_cg1p25", "bench_transfer_5mm_2tph_cg1p5")
#: Engine variants whose particle-timesteps per CPU second are printed (benchmarks/dem_engine_floor.py):
#: the shipped deck, the changes issue 11 took (binary dumps) and the ones it tried and left.
ENGINE_VARIANTS = ("baseline", "text dumps (before binary)", "rolling cdt (in the optimised set)",
                   "atom sort every 1000 steps", "skin x 1.5", "bin size x 1.5")


def spread(values) -> str:
    """Median and range of a few measurements, as text."""
    v = np.asarray(values, dtype=float)
    return f"{np.median(v):.3g} (range {v.min():.3g}-{v.max():.3g}, n = {v.size})"


def load() -> str:
    return "load average {:.1f} / {:.1f} / {:.1f}".format(*os.getloadavg())


def wrapper_pairs(tmp: Path, case: Path, pairs: int = WRAPPER_PAIRS) -> Path:
    """``chute dem run --no-analyse`` against ``liggghts -in in.transfer`` by hand on the same deck,
    ``pairs`` interleaved pairs (the order swapped every pair), CPU time (user + system) of each:
    chute's own process and the engine together against the engine alone.  Returns one chute run."""
    engine = shutil.which("liggghts")
    subprocess.run(CHUTE + ["dem", "render", str(case), "--out", str(tmp / "hand_deck")], check=True,
                   stdout=subprocess.DEVNULL)
    rows = {"chute": [], "hand": []}
    own = []  # chute's own CPU per run (RUSAGE_SELF of its process: start-up, imports, deck, reading the engine)
    for i in range(pairs):
        for who in (("chute", "hand") if i % 2 == 0 else ("hand", "chute")):
            if who == "chute":
                wall = timed(CHUTE_OWN_CPU + [str(tmp / f"w{i}.cpu.json"), "-q", "dem", "run", str(case),
                                              "--out", str(tmp / f"w{i}"), "--no-analyse"])
                own.append(json.loads((tmp / f"w{i}.cpu.json").read_text())["self_s"])
            else:
                shutil.copytree(tmp / "hand_deck", tmp / f"h{i}")
                with open(tmp / f"h{i}" / "screen.log", "w") as screen:
                    before = resource.getrusage(resource.RUSAGE_CHILDREN)
                    t0 = time.perf_counter()
                    subprocess.run([engine, "-in", "in.transfer"], cwd=tmp / f"h{i}", stdout=screen,
                                   stderr=subprocess.STDOUT, check=True)
                    wall = time.perf_counter() - t0
                    after = resource.getrusage(resource.RUSAGE_CHILDREN)
                LAST_CPU_S[0] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
            rows[who].append((LAST_CPU_S[0], wall))
    c, h = np.array(rows["chute"]), np.array(rows["hand"])
    print(f"  chute dem run --no-analyse: CPU {spread(c[:, 0])} s, wall {spread(c[:, 1])} s")
    print(f"  liggghts by hand:           CPU {spread(h[:, 0])} s, wall {spread(h[:, 1])} s")
    print(f"  ratio per pair (issue: <= 1.05): CPU {spread(c[:, 0] / h[:, 0])}, wall {spread(c[:, 1] / h[:, 1])}; {load()}")
    print(f"  of chute's CPU, its own process (getrusage RUSAGE_SELF; the rest is the engine): {spread(own)} s")
    per_cpu = [particle_steps(tmp / f"h{i}" / "screen.log") / h[i, 0] for i in range(pairs)]
    print(f"  engine by hand, 1 process: {spread(np.array(per_cpu) / 1e6)} M particle-timesteps per CPU second "
          f"({particle_steps(tmp / 'h0' / 'screen.log') / 1e6:.1f} M particle-timesteps a run)")
    return tmp / "w0"


def chute_run(case: Path, out: Path, n_procs: int) -> dict | None:
    """``chute dem run`` with its analysis on ``n_procs`` processes: wall and CPU of the whole command,
    the engine's wall time and the parcels at the end (from the manifest); None (said) if it failed."""
    try:
        wall = timed(CHUTE + ["dem", "run", str(case), "--out", str(out), "--np", str(n_procs)])
    except subprocess.CalledProcessError as exc:
        print(f"  {case.stem}: chute dem run failed with exit status {exc.returncode} (logs in {out})")
        return None
    m = json.loads((out / "run.json").read_text())
    return {"wall": wall, "cpu": LAST_CPU_S[0], "engine_wall": m["wall_time_s"], "atoms": m["final_atoms"],
            "k": m.get("coarse_graining", 1.0), "duration": m["duration_s"]}


def run_and_say(case: Path, out: Path, n_procs: int, done: dict) -> bool:
    """:func:`chute_run`, its figures printed on one line and the run added to ``done``; False if it failed."""
    r = chute_run(case, out, n_procs)
    if r is None:
        return False
    done[case.stem] = out
    print(f"  {case.stem}: k = {r['k']:g}, {r['duration']:g} s simulated, {r['wall']:.1f} s wall for chute dem run "
          f"with its analysis (engine {r['engine_wall']:.1f} s), {r['cpu']:.1f} s CPU, {r['atoms']} particles at the "
          f"end; {load()}")
    return True


def judged(run_dir: Path, ref_dir: Path, on: str, case: Path) -> str:
    """The run's tables against its full-size reference, with issue 11's tolerances, as one line."""
    from benchmarks.dem_coarse_graining import compare, recorded_bins

    if not (ref_dir / "dem_velocity.csv").is_file():
        return f"no full-size reference in {ref_dir.relative_to(ROOT)}: not validated"
    bins = recorded_bins(case) if on.startswith("the bins") else None
    c = compare(run_dir, ref_dir, bins)
    exits = ", ".join(f"{z} exit {e['dev_pct']:+.2f} %" for z, e in c["exit"].items())
    worst = f"worst bin {c['worst_bin']} {c['worst_bin_dev_pct']:+.2f} % of {c['bins_judged']}" if c["worst_bin"] else "no bins"
    env = f"envelope {c['envelope_dev_mm']:.1f} mm" if c["envelope_dev_mm"] is not None else "no envelope"
    return (f"against k = 1 ({ref_dir.name}) on {on}: {worst}, {exits}, {env} "
            f"(3 % / 2 % / 10 mm): {'HOLDS' if c['holds'] else 'does NOT hold'}")


def main() -> None:
    engine = shutil.which("liggghts")
    if engine is None:
        print("DEM benchmarks skipped: LIGGGHTS is not installed")
        return
    # chute as pip installs it: its modules compiled to bytecode.  An editable install under
    # PYTHONDONTWRITEBYTECODE=1 (this environment) otherwise compiles them on every command (~0.06 s of CPU).
    compileall.compile_dir(str(ROOT / "chutecli"), quiet=1)
    print(f"  chutecli compiled to bytecode first (compileall), as pip install does; "
          f"PYTHONDONTWRITEBYTECODE={os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}")
    mpirun = shutil.which("mpirun")
    print(f"  start: {load()} (CPU time is the figure on a shared machine; wall time on a quiet one)")
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        case = case_variant(tmp)
        print(f"\n  [must show] chute dem run against liggghts by hand, smoke case, {WRAPPER_PAIRS} interleaved pairs:")
        smoke = wrapper_pairs(tmp, case)

        # dump parsing (text: the recorded frames; the transfer deck writes binary dumps)
        from chutecli.dem.dumps import iter_frames

        files = sorted((ROOT / "tests" / "data" / "smoke_run").glob("particles_*.dump"))
        size = sum(f.stat().st_size for f in files)
        t0 = time.process_time()
        n_frames = sum(1 for f in files for _ in iter_frames(f))
        t_parse = time.process_time() - t0
        mb = size / 1e6
        print(f"\n  text dump parsing (recorded smoke frames): {n_frames} frames, {mb:.1f} MB, {mb / t_parse:.0f} MB/s of CPU")

        print("\n  [must show] particle-timesteps per CPU second and process, before and after each engine change:")
        rate1 = particle_steps_per_s(smoke / "screen.log")
        if mpirun:
            timed(CHUTE + ["dem", "run", str(case), "--out", str(tmp / "np2"), "--np", "2", "--no-analyse"])
            rate2 = particle_steps_per_s(tmp / "np2" / "screen.log")
            print(f"  smoke case: {rate1 / 1e6:.2f} M on 1 process, {rate2 / 1e6:.2f} M on 2 (x{rate2 / rate1:.2f}) "
                  f"particle-timesteps per second of the engine's elapsed clock (rank 0's thermo, summed over the "
                  f"deck's runs)")
        from benchmarks.dem_engine_floor import main as floor_main

        floor_main(["--duration", "0.4", "--only", *ENGINE_VARIANTS, "--quiet"])

        long_case = case_variant(tmp, duration_s=2 * yaml.safe_load(SMOKE.read_text())["dem"]["duration_s"])
        timed(CHUTE + ["dem", "run", str(long_case), "--out", str(tmp / "long"), "--no-analyse"])
        c1, c2 = steady_cost(smoke / "screen.log"), steady_cost(tmp / "long" / "screen.log")
        c2_late = steady_cost(tmp / "long" / "screen.log", t_from=1.2)
        print(f"  steady cost per simulated second: {c1:.1f} s (smoke run), {c2:.1f} s (twice as long), "
              f"{c2_late:.1f} s over its second half (flat: ratio {c2_late / c1:.2f})")

        n_procs = 2 if mpirun else 1
        done = {"smoke": smoke}  # the runs that succeeded, by name
        print(f"\n  [must show] the 5 mm, 2 t/h transfer (hood, spoon, trajectory; 2 s simulated) on {n_procs} processes "
              f"(issue: <= 60 s on 2 cores):")
        for name in TRANSFER_5MM:
            transfer = ROOT / "cases" / "dem" / f"{name}.yaml"
            if not run_and_say(transfer, tmp / name, n_procs, done) or name == TRANSFER_5MM[0]:
                continue
            print(f"    {judged(tmp / name, ROOT / 'cases' / 'dem' / 'results' / TRANSFER_5MM[0], 'every bin', transfer)}")
            if TRANSFER_5MM[0] in done:
                print(f"    against this bench's own k = 1 run: {judged(tmp / name, tmp / TRANSFER_5MM[0], 'every bin', transfer)}")

        print(f"\n  [must show] 28 t/h hood and 35 t/h trajectory at their largest valid k on {n_procs} processes "
              f"(issue: <= 10 min wall each):")
        for name, ref_name, on in FULL_SCALE:
            transfer = ROOT / "cases" / "dem" / f"{name}.yaml"
            if run_and_say(transfer, tmp / name, n_procs, done):
                print(f"    {judged(tmp / name, ROOT / 'cases' / 'dem' / 'results' / ref_name, on, transfer)}")

        print("\n  [must show] binary dump reading (>= 1 GB/s) and the reduction's peak memory (a few frames):")
        for label, name in (("smoke run", "smoke"), ("35 t/h trajectory at k = 2", FULL_SCALE[1][0])):
            if name not in done:
                continue
            run_dir = done[name]
            r = binary_read(run_dir / "dumps")
            if r["frames"]:
                print(f"  reading, {label}: {r['frames']} frames, {1000 * r['gb']:.1f} MB, median of {READ_REPEATS} "
                      f"interleaved repeats: chute {r['chute_cpu']:.2f} GB/s of CPU time ({r['chute_wall']:.2f} GB/s wall), "
                      f"np.fromfile on the same bytes {r['fromfile_cpu']:.2f} GB/s ({r['fromfile_wall']:.2f} wall); {load()}")
            m = reduction_peak_mb(run_dir)
            print(f"  reduction peak, {label}: {m['streaming']:.1f} MB streaming, {m['samples_kept']:.1f} MB with "
                  f"the samples kept, {m['every_frame']:.1f} MB holding every frame; largest frame "
                  f"{m['largest_frame']:.1f} MB (streaming peak = {m['streaming'] / m['largest_frame']:.1f} frames)")
    print(f"  end: {load()}")


if __name__ == "__main__":
    main()
