"""chute's own CPU in `chute dem run --no-analyse` on the smoke case, before and after a change, against
`liggghts -in in.transfer` by hand on the same deck: N interleaved triplets (order rotated per triplet).

    python benchmarks/session_2026_12_24/own_cpu.py BASE_TREE N OUT_DIR

WHO="after hand" (environment) runs only those.  BASE_TREE is a copy of the code before (chutecli/ with its templates/ inside), run with PYTHONPATH=BASE_TREE
and this tree's interpreter; "after" is this tree.  Each chute run goes through benchmarks/chute_own_cpu.py:
its own CPU (RUSAGE_SELF) and the engine's (RUSAGE_CHILDREN), user + system.  The hand run's CPU is the
engine's getrusage(RUSAGE_CHILDREN) seen from here.  Prints one line per run and the medians.
"""
import json, os, resource, shutil, subprocess, sys, time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
base, n, out = Path(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
CASE = ROOT / "cases" / "smoke_hood.yaml"
LAUNCH = [sys.executable, str(ROOT / "benchmarks" / "chute_own_cpu.py")]
out.mkdir(parents=True, exist_ok=True)
deck = out / "deck"
if not deck.exists():
    subprocess.run([sys.executable, "-m", "chutecli", "-q", "dem", "render", str(CASE), "--out", str(deck)], check=True,
                   stdout=subprocess.DEVNULL)


def kids():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(who, i):
    where = out / f"{who}{i}"
    shutil.rmtree(where, ignore_errors=True)
    c0, w0 = kids(), time.perf_counter()
    if who == "hand":
        shutil.copytree(deck, where)
        with open(where / "screen.log", "w") as screen:
            subprocess.run([shutil.which("liggghts"), "-in", "in.transfer"], cwd=where, stdout=screen,
                           stderr=subprocess.STDOUT, check=True)
        own = 0.0
    else:
        env = dict(os.environ)
        if who == "before":
            env["PYTHONPATH"] = str(base)
        rec = out / f"{who}{i}.json"
        subprocess.run(LAUNCH + [str(rec), "-q", "dem", "run", str(CASE), "--out", str(where), "--no-analyse"], env=env,
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        own = json.loads(rec.read_text())["self_s"]
    total = kids() - c0
    return {"who": who, "i": i, "total_s": total, "own_s": own, "engine_s": total - own, "wall_s": time.perf_counter() - w0,
            "load": os.getloadavg()[0]}


rows = []
whos = os.environ.get("WHO", "before after hand").split()
for i in range(n):
    k = i % len(whos)
    for who in whos[k:] + whos[:k]:
        r = run(who, i)
        rows.append(r)
        print(json.dumps(r), flush=True)
(out / "rows.json").write_text(json.dumps(rows, indent=1))
for who in whos:
    sel = [r for r in rows if r["who"] == who]
    print(who, "own CPU median %.3f (%.3f-%.3f) s, total %.2f s" % (np.median([r["own_s"] for r in sel]), min(r["own_s"] for r in sel),
          max(r["own_s"] for r in sel), np.median([r["total_s"] for r in sel])))
for who in [w for w in ("before", "after") if w in whos]:
    ratios = [next(r for r in rows if r["who"] == who and r["i"] == i)["total_s"] / next(r for r in rows if r["who"] == "hand" and r["i"] == i)["total_s"] for i in range(n)]
    print(who, "CPU ratio to the same triplet's hand run: median %.3f (%.3f-%.3f), n = %d" % (np.median(ratios), min(ratios), max(ratios), n))
