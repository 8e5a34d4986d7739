"""Run the ``chute`` command line in this process and record, at its exit, chute's own CPU time apart
from its children's (the engine, under ``stdbuf`` or ``mpirun``).

    python benchmarks/chute_own_cpu.py RESULT.json [chute arguments ...]

``RESULT.json`` gets ``self_s`` (``getrusage(RUSAGE_SELF)``, user + system: Python's start-up, the
imports, the case, the deck and meshes, reading the engine's output, the manifest) and
``children_s`` (``RUSAGE_CHILDREN``: every process chute waited for).  It is what
``benchmarks/dem_bench.py``'s wrapper figure splits the ratio with (issue 11).  The interpreter's own
start-up before this file runs is counted in ``self_s`` too, as it is in ``python -m chutecli``.
"""

from __future__ import annotations

import atexit
import json
import resource
import runpy
import sys


def _record(path: str) -> None:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(path, "w") as fh:
        json.dump({"self_s": me.ru_utime + me.ru_stime, "children_s": kids.ru_utime + kids.ru_stime}, fh)


if __name__ == "__main__":
    result = sys.argv[1]
    atexit.register(_record, result)
    sys.argv = ["chute", *sys.argv[2:]]
    runpy.run_module("chutecli", run_name="__main__", alter_sys=True)
