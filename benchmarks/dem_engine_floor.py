"""The engine near its floor: particle-timesteps/s per process for one deck and its variants.

    python benchmarks/dem_engine_floor.py [CASE.yaml] [--duration 1.0] [--only NAME ...] [--np N]

The case's deck is rendered once; each variant edits one thing in it (the registry
``VARIANTS`` below says what) and is run by hand with ``liggghts -in in.transfer`` on
``--np`` processes.  The figure: atoms x steps between the engine's thermo lines (the
work), over the CPU time (user + system) the engine's processes used, per process.
The thermo ``cpu`` column is wall-clock time, which on a shared, loaded machine
measures the neighbours' load as much as the engine, so it is reported alongside only.  The tables of a variant that changes the
physics are compared with the baseline's by re-running it through chute (not here:
docs/benchmarks-dem.md says which).  Results go to stdout and
out/engine_floor/results.csv.
"""

from __future__ import annotations

import argparse
import csv
import re
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.dem_bench import thermo  # noqa: E402  (the thermo reader of make bench)

OUT = ROOT / "out" / "engine_floor"
DEFAULT_CASE = ROOT / "cases" / "dem" / "uow_hood_table3_test2_cg1p5.yaml"
CHUTE = [sys.executable, "-m", "chutecli", "-q"]


def _sub(pattern: str, repl: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        new, n = re.subn(pattern, repl, text, flags=re.M)
        if n == 0:
            raise SystemExit(f"variant pattern {pattern!r} not in the deck")
        return new
    return edit


def _chain(*edits: Callable[[str], str]) -> Callable[[str], str]:
    def edit(text: str) -> str:
        for e in edits:
            text = e(text)
        return text
    return edit


def _scale_line(keyword: str, factor: float) -> Callable[[str], str]:
    def edit(text: str) -> str:
        def repl(m):
            return f"{m.group(1)}{float(m.group(2)) * factor:.9g}{m.group(3)}"
        new, n = re.subn(rf"^({keyword}\s+)([0-9.eE+-]+)(.*)$", repl, text, flags=re.M)
        if n == 0:
            raise SystemExit(f"no {keyword!r} line in the deck")
        return new
    return edit


def _binsize(factor: float) -> Callable[[str], str]:
    def edit(text: str) -> str:
        return re.sub(r"binsize ([0-9.eE+-]+)", lambda m: f"binsize {float(m.group(1)) * factor:.9g}", text)
    return edit


#: What each variant changes in the rendered deck.
VARIANTS: dict[str, Callable[[str], str]] = {
    "baseline": lambda text: text,
    "rolling cdt (in the optimised set)": _sub(r"rolling_friction epsd2", "rolling_friction cdt"),
    "rolling off (floor, not a model)": _chain(_sub(r" rolling_friction epsd2", ""),
                                              _sub(r"^fix m_mur .*\n(    .*\n)+", "")),
    "atom sort every 1000 steps": _sub(r"^atom_modify   map array sort 0 0\.0.*$",
                                       "atom_modify   map array sort 1000 BIN"),
    "skin x 0.5": _scale_line("neighbor", 0.5),
    "skin x 1.5": _scale_line("neighbor", 1.5),
    "bin size x 0.5": _binsize(0.5),
    "bin size x 1.5": _binsize(1.5),
    "no dumps": _sub(r"^dump .*\n(dump_modify .*\n)?", ""),
    "text dumps (before binary)": _sub(r"particles_\*\.bin", "particles_*.dump"),
    "skin x 2.0": _scale_line("neighbor", 2.0),
    "dump unsorted": _sub(r"^dump_modify dmp sort id\n", ""),
}


def particle_steps(screen: Path) -> tuple[float, float]:
    """(particle-timesteps, wall-clock seconds the engine's thermo reports) of a screen log."""
    rows = thermo(screen)  # (step, time, atoms, cpu) per thermo line
    steps = np.diff(rows[:, 0])
    atoms = 0.5 * (rows[1:, 2] + rows[:-1, 2])
    return float(np.sum(steps * atoms)), float(rows[-1, 3] - rows[0, 3])


def run_variant(base: Path, name: str, edit: Callable[[str], str], n_procs: int) -> dict:
    slug = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    work = OUT / f"np{n_procs}_{slug}"
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(base, work)
    text = edit((base / "in.transfer").read_text())
    binsize = re.search(r"binsize ([0-9.eE+-]+)", text).group(1)
    text = text.replace("sort 1000 BIN", f"sort 1000 {binsize}")
    if n_procs > 1:
        text = re.sub(r"^processors .*$", "processors    * * 1", text, flags=re.M)
    (work / "in.transfer").write_text(text)
    engine = [shutil.which("liggghts"), "-in", "in.transfer", "-log", "log.liggghts"]
    cmd = (["mpirun", "--allow-run-as-root", "-np", str(n_procs)] + engine) if n_procs > 1 else engine
    t0 = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(work / "screen.log", "w") as fh:
        code = subprocess.call(cmd, cwd=work, stdout=fh, stderr=subprocess.STDOUT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter() - t0
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if code != 0:
        return {"variant": name, "exit_code": code, "error": (work / "screen.log").read_text().splitlines()[-1:]}
    steps, thermo_wall = particle_steps(work / "screen.log")
    dumps = sorted((work / "dumps").glob("particles_*"))
    return {"variant": name, "n_procs": n_procs, "particle_steps_per_cpu_s": steps / cpu,
            "particle_steps": steps, "cpu_s": cpu, "wall_s": wall, "thermo_wall_s": thermo_wall,
            "dump_mb": sum(p.stat().st_size for p in dumps) / 1e6, "exit_code": 0}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", nargs="?", default=str(DEFAULT_CASE))
    ap.add_argument("--duration", type=float, default=1.0, help="simulated seconds [s]")
    ap.add_argument("--only", nargs="*", help="variant names (default: all)")
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--quiet", action="store_true", help="one short line per variant (make bench)")
    args = ap.parse_args(argv)
    case = Path(args.case).resolve()
    data = yaml.safe_load(case.read_text())
    data["dem"]["duration_s"] = args.duration
    for rec in data.get("recordings", []):
        rec["file"] = str((case.parent / rec["file"]).resolve())
    OUT.mkdir(parents=True, exist_ok=True)
    variant_case = OUT / f"{case.stem}_floor.yaml"
    variant_case.write_text(yaml.safe_dump(data, sort_keys=False))
    base = OUT / "rendered"
    subprocess.run(CHUTE + ["dem", "render", str(variant_case), "--out", str(base), "--overwrite", "--np", str(args.np)],
                   check=True, stdout=subprocess.DEVNULL)
    names = args.only or list(VARIANTS)
    rows = []
    for name in names:
        row = run_variant(base, name, VARIANTS[name], args.np)
        row["case"] = case.name
        row["duration_s"] = args.duration
        rows.append(row)
        if not args.quiet:
            print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
        elif "particle_steps_per_cpu_s" in row:
            rate, first = row["particle_steps_per_cpu_s"], rows[0].get("particle_steps_per_cpu_s")
            against = f" ({100 * (rate / first - 1):+.0f} % against {names[0]})" if first and row is not rows[0] else ""
            print(f"  {case.stem} deck, {name}: {rate / 1e6:.2f} M particle-timesteps per CPU s{against}, "
                  f"{row['cpu_s']:.1f} s CPU", flush=True)
        else:
            print(f"  {case.stem} deck, {name}: failed ({row['error']})", flush=True)
    path = OUT / "results.csv"
    old = [r for r in csv.DictReader(open(path))] if path.exists() else []
    old = [r for r in old if "particle_steps_per_cpu_s" in r]
    fields = ["case", "duration_s", "variant", "n_procs", "particle_steps_per_cpu_s", "particle_steps", "cpu_s", "wall_s",
              "thermo_wall_s", "dump_mb", "exit_code", "error"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        w.writerows(old + rows)


if __name__ == "__main__":
    main()
