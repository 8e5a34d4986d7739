"""Engine CPU with and without the liner maps (dem.liner_maps), interleaved pairs on one process.

    python benchmarks/session_2026_12_24/liner_maps_pairs.py CASE.yaml N OUT_DIR

For each pair: `chute dem run CASE --no-analyse --np 1` as shipped and with dem.liner_maps: false, the order
swapped every pair, each through benchmarks/chute_own_cpu.py (the engine's CPU is chute's children's, user +
system).  Particle-timesteps are summed from the thermo lines of screen.log (steps x mean particle count between
consecutive lines) and divided by that CPU.  Prints one JSON line per run and the medians.
"""
import json, os, re, subprocess, sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[2]
case, n, out = Path(sys.argv[1]).resolve(), int(sys.argv[2]), Path(sys.argv[3])
out.mkdir(parents=True, exist_ok=True)
LAUNCH = [sys.executable, str(ROOT / "benchmarks" / "chute_own_cpu.py")]
THERMO = re.compile(r"^\s*(\d+)\s+([-+0-9.eE]+)\s+(\d+)\s+(?:[-+0-9.eE]+\s+){5}([-+0-9.eE]+)\s*$")

data = yaml.safe_load(case.read_text())
data["dem"]["liner_maps"] = False
off = out / f"{case.stem}_liner_maps_off.yaml"
off.write_text(yaml.safe_dump(data, sort_keys=False))
cases = {"on": case, "off": off}


def particle_steps(screen: Path) -> float:
    t = np.array([[float(g) for g in m.groups()] for m in map(THERMO.match, screen.read_text().splitlines()) if m])
    return float(np.sum(np.diff(t[:, 0]) * 0.5 * (t[1:, 2] + t[:-1, 2])))


rows = []
for i in range(n):
    for who in (("on", "off") if i % 2 == 0 else ("off", "on")):
        where, rec = out / f"{who}{i}", out / f"{who}{i}.json"
        subprocess.run(LAUNCH + [str(rec), "-q", "dem", "run", str(cases[who]), "--out", str(where), "--no-analyse",
                                 "--np", "1", "--overwrite"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        cpu = json.loads(rec.read_text())
        ps = particle_steps(where / "screen.log")
        m = json.loads((where / "run.json").read_text())
        r = {"who": who, "i": i, "engine_cpu_s": cpu["children_s"], "chute_own_s": cpu["self_s"], "particle_steps": ps,
             "M_per_cpu_s": ps / cpu["children_s"] / 1e6, "final_atoms": m["final_atoms"], "wall_s": m["wall_time_s"],
             "load": os.getloadavg()[0]}
        rows.append(r)
        print(json.dumps(r), flush=True)
(out / "rows.json").write_text(json.dumps(rows, indent=1))
for who in ("on", "off"):
    sel = [r for r in rows if r["who"] == who]
    print(who, "engine CPU", [round(r["engine_cpu_s"], 1) for r in sel], "M particle-timesteps per CPU s",
          [round(r["M_per_cpu_s"], 2) for r in sel])
ratios = [next(r for r in rows if r["who"] == "off" and r["i"] == i)["engine_cpu_s"] /
          next(r for r in rows if r["who"] == "on" and r["i"] == i)["engine_cpu_s"] for i in range(n)]
print("engine CPU off/on per pair:", [round(x, 3) for x in ratios], "median %.3f" % np.median(ratios))
