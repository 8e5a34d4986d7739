"""Indicative: k = 1.5 against k = 1 on the 5 mm, 2 t/h transfer, both runs interrupted (t = 1.2 s and 1.3 s of 2 s);
reduced over the frames both reached from 0.8 s, in scratch copies whose manifests are marked ok (the runs were stopped, not failed)."""
import json, shutil, sys
from pathlib import Path
import numpy as np
sys.path.insert(0, "/work/wt/h11")
from chutecli.analysis.dem_reduce import reduce_run
out = {}
for name, src in (("k1", "/tmp/h11/t5_base"), ("k1.5", "/work/wt/h11/out/cg/bench_transfer_5mm_2tph_cg1p5")):
    dst = Path(f"/tmp/h11/partial_{name}")
    shutil.rmtree(dst, ignore_errors=True); dst.mkdir()
    m = json.loads((Path(src) / "run.json").read_text()); m["status"] = "ok"; m["failure"] = None
    (dst / "run.json").write_text(json.dumps(m))
    (dst / "dumps").mkdir()
    for f in sorted((Path(src) / "dumps").glob("particles_*.bin")):
        if int(f.stem.split("_")[1]) * m["timestep_s"] <= 1.2 + 1e-9:
            shutil.copy(f, dst / "dumps" / f.name)
    shutil.copy(Path(src) / "dumps" / "columns.txt", dst / "dumps")
    out[name] = reduce_run(dst, steady_from_s=0.8)
    print(name, "frames", out[name].n_frames_used, "window", out[name].steady_from_s, out[name].steady_to_s)
a, b = out["k1"], out["k1.5"]
for zone in a.tables:
    ta, tb = a.tables[zone].to_frame().set_index("theta_deg"), b.tables[zone].to_frame().set_index("theta_deg")
    j = ta.join(tb, rsuffix="_cg", how="inner")
    j = j[(j.n >= 100) & (j.n_cg >= 100)]
    dev = 100 * (j.v_avg_mps_cg - j.v_avg_mps) / j.v_avg_mps
    print(zone, "bins judged", len(j), "worst dev %", round(float(dev.abs().max()), 2) if len(j) else None,
          "exit (last bin)", j.index[-1] if len(j) else None, round(float(dev.iloc[-1]), 2) if len(j) else None)
    print(j[["v_avg_mps", "v_avg_mps_cg", "n", "n_cg"]].assign(dev_pct=dev.round(2)).to_string())
ea, eb = a.envelope, b.envelope
if ea is not None and eb is not None:
    lo, hi = max(ea.x_m.min(), eb.x_m.min()), min(ea.x_m.max(), eb.x_m.max())
    xs = ea.x_m[(ea.x_m >= lo) & (ea.x_m <= hi)]
    dl = np.interp(xs, eb.x_m, eb.z_lower_m) - np.interp(xs, ea.x_m, ea.z_lower_m)
    du = np.interp(xs, eb.x_m, eb.z_upper_m) - np.interp(xs, ea.x_m, ea.z_upper_m)
    print("envelope x", lo, hi, "max |dev| lower/upper mm", round(1e3 * np.abs(dl).max(), 1), round(1e3 * np.abs(du).max(), 1))
print("launch", a.launch, b.launch)
