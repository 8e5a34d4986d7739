import sys, time, importlib.util, numpy as np
from pathlib import Path
sys.path.insert(0, "/work/wt/h11")
spec = importlib.util.spec_from_file_location("old_dumps", sys.argv[3] if len(sys.argv) > 3 else "/tmp/h11/old_dumps.py"); old = importlib.util.module_from_spec(spec); sys.modules["old_dumps"] = old; spec.loader.exec_module(old)
from chutecli.dem import dumps as new
d = Path(sys.argv[1]); pairs = int(sys.argv[2]) if len(sys.argv) > 2 else 30
files = [f for f in new.dump_files(d) if f.suffix == ".bin"]
gb = sum(f.stat().st_size for f in files) / 1e9
def run(mod, touch):
    t0 = time.process_time(); w0 = time.perf_counter()
    for fr in mod.read_series(d):
        if touch:
            for c in fr.columns.values(): c.sum()
    return time.process_time() - t0, time.perf_counter() - w0
def raw(touch):
    t0 = time.process_time(); w0 = time.perf_counter()
    for f in files:
        a = np.fromfile(f, np.uint8)
        if touch: a.sum()
    return time.process_time() - t0, time.perf_counter() - w0
for touch in (False,):
    res = {"old": [], "new": [], "fromfile": []}
    for i in range(pairs):
        order = ["old", "new", "fromfile"] if i % 2 == 0 else ["fromfile", "new", "old"]
        for k in order:
            res[k].append(raw(touch) if k == "fromfile" else run(old if k == "old" else new, touch))
    r = {k: np.array(v) for k, v in res.items()}
    ratio = r["old"][:, 0] / r["new"][:, 0]
    print(f"{'with' if touch else 'without'} touching every column: {len(files)} files, {gb*1e3:.1f} MB, {pairs} interleaved repeats")
    for k, a in r.items():
        print(f"  {k:9s} CPU {np.median(gb / a[:, 0]):5.2f} GB/s (IQR {np.percentile(gb / a[:, 0], 25):.2f}-{np.percentile(gb / a[:, 0], 75):.2f}); wall {np.median(gb / a[:, 1]):5.2f} GB/s")
    print(f"  old/new CPU time ratio median {np.median(ratio):.2f} (IQR {np.percentile(ratio, 25):.2f}-{np.percentile(ratio, 75):.2f})")
