"""Where chute's extra engine CPU comes from: the smoke deck run N times in each way of starting the engine,
interleaved (order rotated per repeat), the engine's own user+sys CPU from getrusage(RUSAGE_CHILDREN).

    python benchmarks/session_2026_12_16/wrapper_modes.py DECK_DIR N [MODE ...]

Modes: hand (stdout to a file, as `liggghts -in in.transfer > screen.log`), stdbuf_pipe (what chute did: stdbuf -o0 -e0,
stdout to a pipe read line by line), pipe (the pipe without stdbuf), stdbuf_file (stdbuf -o0 -e0, stdout to a file),
chute (the whole `chute dem run` in this tree, CPU of chute and engine together).
"""
import os, resource, shutil, subprocess, sys, time
from pathlib import Path

import numpy as np

deck, n = Path(sys.argv[1]), int(sys.argv[2])
modes = sys.argv[3:] or ["hand", "stdbuf_pipe", "pipe"]
ENGINE = shutil.which("liggghts")
STDBUF = [shutil.which("stdbuf"), "-o0", "-e0"]
ROOT = Path(__file__).resolve().parents[2]


def children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def children_switches():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_nvcsw, r.ru_nivcsw


def run(mode, where):
    if where.exists():
        shutil.rmtree(where)
    if mode == "chute":
        argv = ["nice", "-n", "5", str(ROOT / ".venv/bin/chute"), "-q", "dem", "run", str(ROOT / "cases/smoke_hood.yaml"),
                "--out", str(where), "--no-analyse"]
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        return
    shutil.copytree(deck, where)
    argv = ["nice", "-n", "5"] + (STDBUF if mode.startswith("stdbuf") else []) + [ENGINE, "-in", "in.transfer"]
    with open(where / "screen.log", "w") as screen:
        if mode.endswith("pipe"):
            proc = subprocess.Popen(argv, cwd=where, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                    bufsize=1, start_new_session=True)
            for line in proc.stdout:
                screen.write(line)
            proc.wait()
        else:
            subprocess.run(argv, cwd=where, stdout=screen, stderr=subprocess.STDOUT, check=True)


res = {m: [] for m in modes}
print("load at start:", os.getloadavg())
for i in range(n):
    order = modes[i % len(modes):] + modes[:i % len(modes)]
    for m in order:
        c0, s0, w0, x0 = children_cpu(), resource.getrusage(resource.RUSAGE_SELF), time.perf_counter(), children_switches()
        run(m, Path("/tmp/h11b/runs") / f"{m}{i}")
        s1, x1 = resource.getrusage(resource.RUSAGE_SELF), children_switches()
        res[m].append((children_cpu() - c0, (s1.ru_utime + s1.ru_stime) - (s0.ru_utime + s0.ru_stime), time.perf_counter() - w0))
        print(f"{i} {m:12s} engine CPU {res[m][-1][0]:6.2f} s  driver CPU {res[m][-1][1]:5.2f} s  wall {res[m][-1][2]:6.1f} s  "
              f"switches vol {x1[0] - x0[0]} invol {x1[1] - x0[1]}  load {os.getloadavg()[0]:.1f}", flush=True)
print("load at end:", os.getloadavg())
base = np.array([r[0] for r in res[modes[0]]])
for m in modes:
    a = np.array([r[0] for r in res[m]])
    ratio = a / base
    print(f"{m:12s} CPU median {np.median(a):6.2f} s (range {a.min():.2f}-{a.max():.2f}); ratio to {modes[0]} per repeat: "
          f"median {np.median(ratio):.3f} (range {ratio.min():.3f}-{ratio.max():.3f})")
