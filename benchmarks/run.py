"""Benchmarks (``make bench``): figures to record in the README, not timed tests.

Prints, on this machine:
* every trajectory method's time for 1000 operating points (belt speeds 1-7 m/s and
  feed rates 2-35 t/h on the paper's rig), best of 5 runs;
* the time of a Roberts hood-to-spoon analysis of the paper's hood case, best of 5;
* the DEM figures of benchmarks/dem_bench.py;
* the time of chute diagnose's analytic screening and of a full diagnosis with its DEM
  confirmation (benchmarks/diagnose_bench.py);
* the wall time of one default calibration of the rolling friction (3 seeds per value,
  2 refinements, the confirming run; ``--jobs 2``), slump and hopper, on the recovery
  study's cases (benchmarks/calibration_recovery.py).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from chutecli.physics.burden import burden_profile  # noqa: E402
from chutecli.physics.trajectory_methods import TRAJECTORY_METHODS, OperatingPoint, compute_trajectories  # noqa: E402
from chutecli.predict.transfer import predict_flow  # noqa: E402
from chutecli.spec.loader import load_case  # noqa: E402

N_POINTS = 1000
REPEATS = 5


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def best_of(func, repeats: int = REPEATS) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return min(times)


def operating_points(n: int) -> OperatingPoint:
    rng = np.random.default_rng(1)
    speed = rng.uniform(1.0, 7.0, n)
    tph = rng.uniform(2.0, 35.0, n)
    area = tph / 3.6 / (514.5 * speed)
    profiles = [burden_profile(a, 0.3, 0.0, 20.0) for a in area]
    return OperatingPoint(
        belt_speed_mps=speed,
        pulley_radius_m=np.where(np.arange(n) % 2 == 0, 0.15, 0.2),  # 0.4 m pulleys so that Dunlop applies too
        belt_thickness_m=0.006,
        inclination_deg=5.0,
        burden_height_m=np.array([p.height_m for p in profiles]),
        centroid_height_m=np.array([p.centroid_height_m for p in profiles]),
        belt_width_m=0.3,
        belt_friction=0.48,
        bulk_density_kgm3=514.5,
        terminal_velocity_mps=6.675,
    )


def main() -> None:
    print(f"machine: {machine()}")
    print(f"\ntrajectory methods, {N_POINTS} operating points each (best of {REPEATS}):")
    op = operating_points(N_POINTS)
    dunlop_op = OperatingPoint(**{**op.__dict__, "pulley_radius_m": 0.2})
    for name in TRAJECTORY_METHODS:
        point = dunlop_op if name == "dunlop" else op
        t = best_of(lambda: compute_trajectories(name, point, -1.3))
        print(f"  {name:16s} {1000 * t:8.1f} ms")
    case = load_case(ROOT / "cases" / "uow_hood_2mps_5tph.yaml")
    t = best_of(lambda: predict_flow(case))
    print(f"\nRoberts hood-to-spoon analysis (paper's hood case, measured hood entry): {1000 * t:.1f} ms")
    case = load_case(ROOT / "cases" / "uow_spoon_3mps_B.yaml")
    t = best_of(lambda: predict_flow(case))
    print(f"Roberts hood-to-spoon analysis (computed entries, spoon position B):      {1000 * t:.1f} ms")

    print("\nchute design (one run each; CPU time is the figure on a shared machine):")
    from chutecli.design.search import design_transfer

    for brief in ("uow_rig.yaml", "iron_ore_1200mm.yaml"):
        case = load_case(ROOT / "cases" / "design" / brief)
        cpu, wall = time.process_time(), time.perf_counter()
        result = design_transfer(case)
        print(f"  {brief:22s} {time.process_time() - cpu:6.1f} s CPU, {time.perf_counter() - wall:6.1f} s wall, "
              f"{result.evaluations} designs, every rule kept: {result.chosen.feasible}")

    print("\nDEM (real LIGGGHTS runs of the smoke case; a few minutes):")
    from benchmarks.dem_bench import main as dem_main

    dem_main()

    print("\nchute diagnose (screening on Table 2; a full diagnosis with DEM confirmation on the smoke case):")
    from benchmarks.diagnose_bench import main as diagnose_main

    diagnose_main([])

    print("\nchute calibrate, one default calibration of material.rolling_friction (--jobs 2; several minutes):")
    from benchmarks.calibration_recovery import one_calibration

    for test in ("slump", "hopper"):
        t = one_calibration(test, jobs=2)
        print(f"  {test:6s} {t['wall_s']:8.1f} s wall on {os.cpu_count()} cores, {t['runs']} runs, "
              f"{t['engine_cpu_s']:.0f} s CPU in LIGGGHTS + {t['chute_cpu_s']:.0f} s in chute, "
              f"load {t['load_before']:.1f} -> {t['load_after']:.1f} (cases/calibration/recovery_{test}.yaml)")


if __name__ == "__main__":
    main()
