"""chute's own CPU in `chute dem run --no-analyse` with the engine replaced by a replay of a recorded smoke
screen log (`--liggghts REPLAY`, a shell script that cats the log): the wrapper's side only, no DEM.
N interleaved repeats of: the code before (BASE_TREE on PYTHONPATH), this tree, and this tree with its
bytecode compiled (python -m compileall chutecli, as a pip install does; this environment sets
PYTHONDONTWRITEBYTECODE=1, so an editable tree otherwise compiles its modules on every command).

    python benchmarks/session_2026_12_24/own_cpu_replay.py BASE_TREE REPLAY N OUT_DIR
"""
import compileall, json, os, shutil, subprocess, sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
base, replay, n, out = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), Path(sys.argv[4])
out.mkdir(parents=True, exist_ok=True)
LAUNCH = [sys.executable, str(ROOT / "benchmarks" / "chute_own_cpu.py")]


def pyc(tree: Path, on: bool):
    for d in tree.rglob("__pycache__"):
        shutil.rmtree(d)
    if on:
        compileall.compile_dir(str(tree), quiet=1)


def run(who, i):
    env = dict(os.environ)
    if who.startswith("before"):
        env["PYTHONPATH"] = str(base)
    where, rec = out / f"{who}{i}", out / f"{who}{i}.json"
    shutil.rmtree(where, ignore_errors=True)
    subprocess.run(LAUNCH + [str(rec), "-q", "dem", "run", str(ROOT / "cases" / "smoke_hood.yaml"), "--out", str(where),
                             "--no-analyse", "--liggghts", replay], env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return json.loads(rec.read_text())["self_s"]


res = {w: [] for w in ("before", "after", "before_pyc", "after_pyc")}
for i in range(n):
    for w in ("before", "after"):
        pyc(base / "chutecli", False), pyc(ROOT / "chutecli", False)
        res[w].append(run(w, i))
        pyc(base / "chutecli", True), pyc(ROOT / "chutecli", True)
        res[w + "_pyc"].append(run(w + "_pyc", i))
pyc(base / "chutecli", False), pyc(ROOT / "chutecli", False)
(out / "own_cpu.json").write_text(json.dumps(res, indent=1))
for w, v in res.items():
    print(f"{w:11s} own CPU median {np.median(v):.3f} s (range {min(v):.3f}-{max(v):.3f}, n = {len(v)})")
print("load average", os.getloadavg())
