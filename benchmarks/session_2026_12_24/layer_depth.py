"""Issue 11, item 4's hypothesis: the coarse-grained impact bins differ from full size because a parcel in the
liner layer stands for the material of a slab k particle diameters deep, while the full-size layer is one
diameter deep (centres within d of the liner); where the speed changes steeply away from the liner (the bin
where the stream strikes it) the parcel's layer then averages faster or slower material.

    python benchmarks/session_2026_12_24/layer_depth.py K1_RUN REF_K_DIR K [REF_K_DIR K ...]

K1_RUN is a full-size run with its dumps; each REF_K_DIR holds the recorded tables of a run at factor K.  For each K
the full-size run is reduced twice: with its own layer (centres within d) and with a layer of centres within K d
(the slab a parcel's layer stands for), and both are compared with the K run bin by bin (every bin with >= 100
samples in both).  If the hypothesis holds, the K d layer brings the impact bins toward the K run.
"""
import sys, tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from chutecli.analysis.dem_reduce import reduce_run

run = Path(sys.argv[1])
pairs = [(Path(sys.argv[i]), float(sys.argv[i + 1])) for i in range(2, len(sys.argv), 2)]
d = float(__import__("json").loads((run / "run.json").read_text())["particle_diameters_m"][0])
tables = {}
for k in sorted({1.0} | {k for _, k in pairs}):
    tables[k] = reduce_run(run, layer_depth_m=k * d).velocity_frame()
for ref_dir, k in pairs:
    ref = pd.read_csv(ref_dir / "dem_velocity.csv")
    rows = []
    for depth_k in (1.0, k):
        m = tables[depth_k].merge(ref, on=["zone", "theta_deg"], suffixes=("_k1", "_cg"))
        m = m[(m.n_k1 >= 100) & (m.n_cg >= 100)]
        m["dev_pct"] = 100 * (m.v_avg_mps_cg - m.v_avg_mps_k1) / m.v_avg_mps_k1
        m["layer"] = f"{depth_k:g} d"
        rows.append(m[["zone", "theta_deg", "layer", "v_avg_mps_k1", "n_k1", "v_avg_mps_cg", "n_cg", "dev_pct"]])
    both = pd.concat(rows)
    print(f"\nk = {k:g} run {ref_dir.name} against the full-size run reduced with a layer of 1 d and of {k:g} d:")
    wide = both.pivot_table(index=["zone", "theta_deg"], columns="layer", values="dev_pct", sort=False)
    print(wide.round(2).to_string())
    for layer, g in both.groupby("layer"):
        print(f"  layer {layer}: worst |dev| {g.dev_pct.abs().max():.2f} % ({g.loc[g.dev_pct.abs().idxmax(), 'zone']} "
              f"{g.loc[g.dev_pct.abs().idxmax(), 'theta_deg']:g} deg), rms {np.sqrt(np.mean(g.dev_pct ** 2)):.2f} %, "
              f"{len(g)} bins")
