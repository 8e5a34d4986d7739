"""Rank DEM runs of spoon designs by their liner and belt loads (docs/liners.md, spoons A, B, C).

Reads ``RUNS/<run>/summary.json`` of each run folder given (``chute dem run`` or a sweep's
``runs/``) and prints one Markdown row per run: the spoon's peak Finnie wear power and where, the
same per unit mass flow (A runs at 2 t/h, B and C at 10 t/h), the spoon's peak normal pressure,
the receiving belt's centring offset with its standard error, the spill share and the settled
speed, then the rankings.  Nothing is run.

    python benchmarks/spoon_ranking.py out/spoons/runs/A out/spoons/runs/B out/spoons/runs/C
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def row(run: Path) -> dict:
    s = json.loads((run / "summary.json").read_text())
    spoon = s["liners"]["peaks"]["spoon"]
    wear, pressure = spoon["wear_power_wm2"], spoon["normal_pressure_pa"]
    belt = s["belt_load"]
    return {"run": run.name, "feed_kgs": s["feed_rate_kgs"], "window": s["steady_window_s"],
            "wear": wear["peak"], "wear_theta": wear["theta_deg"], "wear_y": wear["y_m"],
            "wear_per_kgs": wear["peak"] / s["feed_rate_kgs"],
            "pressure": pressure["peak"], "pressure_theta": pressure["theta_deg"],
            "offset": belt["centroid_offset_m"], "offset_se": belt["centroid_offset_se_m"],
            "spill": belt["spill_share"], "settled": belt["settled_speed_mps"], "belt": belt["belt_speed_mps"]}


def main(argv: list[str]) -> int:
    rows = [row(Path(a)) for a in argv]
    print("| run | feed [kg/s] | steady window [s] | spoon peak wear power [W/m² per unit k] (θ, y) | per kg/s | "
          "spoon peak pressure [Pa] (θ) | belt centroid offset [mm] | spill share | settled speed [m/s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        settled = "not settled" if r["settled"] is None else f"{r['settled']:.2f} (belt {r['belt']:g})"
        print(f"| {r['run']} | {r['feed_kgs']:.3f} | {r['window'][0]:.2f}–{r['window'][1]:.2f} | "
              f"{r['wear']:.0f} ({r['wear_theta']:.1f}°, {1000 * r['wear_y']:+.0f} mm) | {r['wear_per_kgs']:.0f} | "
              f"{r['pressure']:.0f} ({r['pressure_theta']:.1f}°) | {1000 * r['offset']:+.1f} ± {1000 * r['offset_se']:.1f} | "
              f"{100 * r['spill']:.1f} % | {settled} |")
    for key, label in (("wear", "peak wear"), ("wear_per_kgs", "peak wear per kg/s"),
                       ("pressure", "peak pressure")):
        print(f"{label}: " + " > ".join(r["run"] for r in sorted(rows, key=lambda r: -r[key])))
    print("centring (|offset|, smallest first): " + " < ".join(r["run"] for r in sorted(rows, key=lambda r: abs(r["offset"]))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
