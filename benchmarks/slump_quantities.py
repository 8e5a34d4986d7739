"""Which measured quantity of a slump tells high rolling frictions apart?  (issue 14)

Reads recorded slump runs (every folder under RUNS holding a bench ``run.json``, e.g.
the recovery study's ``--cache`` folder: 3 seeds at each of mu_r = 0 ... 0.5) and, for
candidate quantities of the final heap and of its history, prints the mean at each
rolling friction, the pooled run-to-run standard deviation and the change between two
values over that deviation (``--between 0.25,0.5``): the resolving power the run noise
alone allows, before any measurement uncertainty.  Nothing is run.

    .venv/bin/python benchmarks/slump_quantities.py out/recovery/cache [--between 0.25,0.5]

The candidates: what ``chute calibrate`` measures (heap diameter, height, angle of
repose, spread radius); the heap's centre-of-mass height and the share of the fill in
the heap (not seen by a camera: a scale and a reconstruction would be needed); the
angle fitted on other bands of the flank; the profile's width at half and a third of its
height; the times at which the fill's RMS radius reaches 50 / 90 % of its final value
(the spreading front) and at which the kinetic energy falls below 10 % of its peak.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from chutecli.calibrate.measure import (  # noqa: E402
    IN_FLIGHT_MPS,
    angle_of_repose,
    heap_state,
    measure_run,
    side_profile,
)
from chutecli.dem.dumps import dump_files, iter_frames  # noqa: E402


def _reach_time(t: np.ndarray, series: np.ndarray, share: float) -> float:
    """First time the series has covered ``share`` of its way from its first to its last value."""
    target = series[0] + share * (series[-1] - series[0])
    idx = np.flatnonzero((series - target) * np.sign(series[-1] - series[0]) >= 0)
    return float(t[idx[0]]) if idx.size else math.nan


def candidates(run: Path) -> dict[str, float]:
    """The candidate quantities of one slump run (module docstring)."""
    manifest = json.loads((run / "run.json").read_text())
    dt, start, d = manifest["timestep_s"], manifest["motion_start_s"], max(manifest["particle_diameters_m"])
    measured = measure_run(run)
    out = dict(measured.quantities)
    times, rms, energy, last = [], [], [], None
    for path in dump_files(run / "dumps"):
        for frame in iter_frames(path):
            t = frame.timestep * dt
            if t < start - 0.5 * dt:
                continue
            m = frame["mass"]
            v2 = frame["vx"] ** 2 + frame["vy"] ** 2 + frame["vz"] ** 2
            times.append(t - start)
            rms.append(float(np.sqrt(np.sum(m * (frame["x"] ** 2 + frame["y"] ** 2)) / np.sum(m))))
            energy.append(0.5 * float(np.sum(m * v2)))
            last = frame
    t, rms, energy = np.array(times), np.array(rms), np.array(energy)
    out["t_rms_radius_50_s"] = _reach_time(t, rms, 0.5)
    out["t_rms_radius_90_s"] = _reach_time(t, rms, 0.9)
    peak = int(np.argmax(energy))
    below = np.flatnonzero(energy[peak:] < 0.1 * energy[peak])
    out["t_energy_10pct_s"] = float(t[peak + below[0]]) if below.size else math.nan
    x, y, z, r, m = last["x"], last["y"], last["z"], last["radius"], last["mass"]
    speed = np.sqrt(last["vx"] ** 2 + last["vy"] ** 2 + last["vz"] ** 2)
    state = heap_state(x, y, z, r, m, time_s=0.0, bin_m=d, speed_mps=speed)
    heap = (speed <= IN_FLIGHT_MPS) & (np.hypot(x, y) <= state.diameter_m / 2)
    out["centre_of_mass_height_m"] = float(np.sum(m * z) / np.sum(m))
    out["heap_mass_share"] = float(np.sum(m[heap]) / np.sum(m))
    profile = side_profile(x[heap], z[heap], r[heap], column_m=0.5 * d)
    px, pz = np.abs(profile["x_m"].to_numpy()), profile["z_m"].to_numpy()
    for low, high in ((0.0, 0.5), (0.5, 1.0), (0.3, 0.7)):
        out[f"angle_{low:g}_{high:g}_deg"] = angle_of_repose(profile["x_m"].to_numpy(), pz, low=low, high=high)[0] \
            if pz.size else math.nan
    for share in (0.5, 1 / 3):
        wide = pz >= share * pz.max() if pz.size else np.zeros(0, dtype=bool)
        out[f"width_at_{share:.2f}_height_m"] = float(px[wide].max()) if wide.any() else math.nan
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="folder of slump run folders (e.g. the recovery study's cache)")
    ap.add_argument("--between", default="0.25,0.5", help="the two rolling frictions compared")
    args = ap.parse_args(argv)
    a, b = (float(v) for v in args.between.split(","))
    rows = []
    for path in sorted(args.runs.glob("*/run.json")):
        manifest = json.loads(path.read_text())
        if manifest.get("test") != "slump":
            continue
        mu_r = manifest["parameters"].get("material.rolling_friction")
        if mu_r is None:
            continue
        rows.append({"mu_r": mu_r, "seed": manifest["parameters"].get("dem.seed"), **candidates(path.parent)})
    table = pd.DataFrame(rows)
    groups = table.drop(columns="seed").groupby("mu_r")
    means, sds = groups.mean(), groups.std()
    print(f"{len(table)} slump runs in {args.runs}: mu_r {', '.join(f'{v:g}' for v in means.index)}; "
          f"runs per value {', '.join(str(n) for n in groups.size())}")
    print(f"{'quantity':28s} " + " ".join(f"{v:>9g}" for v in means.index) + f" {'run sd':>9s} {'power':>7s}")
    for name in means.columns:
        pooled = float(np.sqrt(np.nanmean(sds[name].to_numpy() ** 2)))
        change = means.loc[b, name] - means.loc[a, name] if a in means.index and b in means.index else math.nan
        power = change / pooled if pooled > 0 else math.nan
        print(f"{name:28s} " + " ".join(f"{v:9.4g}" for v in means[name]) + f" {pooled:9.3g} {power:7.2f}")
    print(f"power: (mean at {b:g} - mean at {a:g}) / pooled run-to-run sd; the measurement's own uncertainty comes on top")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
