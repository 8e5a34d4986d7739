"""Old (main) reduce_run against the streaming one on a real run: tables, envelope, time, peak memory."""
import sys, time, tracemalloc, importlib.util
import numpy as np, pandas as pd
sys.path.insert(0, "/work/wt/h11")
run = sys.argv[1]
from chutecli.analysis import dem_reduce as new
spec = importlib.util.spec_from_file_location("old_reduce", "/tmp/h11/old_reduce.py")
old = importlib.util.module_from_spec(spec); sys.modules["old_reduce"] = old; spec.loader.exec_module(old)
res = {}
for name, fn in (("old", lambda: old.reduce_run(run)), ("new", lambda: new.reduce_run(run)),
                 ("new_kept", lambda: new.reduce_run(run, keep_samples=True))):
    tracemalloc.start(); c0 = time.process_time()
    r = fn()
    cpu = time.process_time() - c0; peak = tracemalloc.get_traced_memory()[1] / 1e6; tracemalloc.stop()
    res[name] = r
    print(f"{name:9s} CPU {cpu:6.2f} s  peak {peak:7.1f} MB  window {r.steady_from_s:.3f}-{r.steady_to_s:.3f}  frames {r.n_frames_used}")
o, n = res["old"], res["new"]
for zone in o.tables:
    a, b = o.tables[zone].to_frame(), n.tables[zone].to_frame()
    print(zone, "rows", len(a), len(b), "max |dv_avg|", float(np.nanmax(np.abs(a.v_avg_mps - b.v_avg_mps))),
          "max |dstd|", float(np.nanmax(np.abs(a.v_std_mps - b.v_std_mps))), "n equal", bool((a.n == b.n).all()))
if o.envelope is not None:
    print("envelope bins", o.envelope.x_m.size, n.envelope.x_m.size, "max |dx|", float(np.max(np.abs(o.envelope.x_m - n.envelope.x_m))),
          "max |dz| lower/upper [mm]", 1e3 * float(np.max(np.abs(o.envelope.z_lower_m - n.envelope.z_lower_m))),
          1e3 * float(np.max(np.abs(o.envelope.z_upper_m - n.envelope.z_upper_m))))
print("launch", o.launch, n.launch)
print("mass", o.mass_balance == n.mass_balance, "warnings", o.warnings == n.warnings, o.warnings)
