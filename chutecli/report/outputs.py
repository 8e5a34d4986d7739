"""Write the analytic commands' outputs: CSV tables, summary.json and plots.

Writers receive finished results: by the time anything is written, every input has
been validated and every model has run, so a failure leaves no partial output.
Each file is written to a temporary name and moved into place.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from chutecli.io import atomic_write, write_csv, write_json  # noqa: F401 (the writers of every output)

#: The tables a DEM reduction writes, which readers check against the run's manifest.
DEM_TABLES = ("dem_velocity.csv", "dem_trajectory.csv", "summary.json")


def write_trajectory_outputs(study, out: Path) -> list[Path]:
    """``trajectory.csv``, ``trajectory.png`` and ``summary.json`` of a trajectory study."""
    from chutecli.report.plots import plot_trajectories

    out.mkdir(parents=True, exist_ok=True)
    files = [
        write_csv(out / "trajectory.csv", study.table()),
        write_json(out / "summary.json", study.summary()),
        atomic_write(out / "trajectory.png", lambda p: plot_trajectories(study, p)),
    ]
    return files


def write_flow_outputs(result, recordings, out: Path) -> list[Path]:
    """``flow.csv``, ``flow.png`` and ``summary.json`` of a Roberts chute-flow run."""
    from chutecli.analysis.compare import exit_errors
    from chutecli.report.plots import plot_flow

    out.mkdir(parents=True, exist_ok=True)
    extra = {}
    for rec in recordings:
        if hasattr(rec.data, "theta_deg"):
            extra.setdefault(rec.zone, []).extend(np.asarray(rec.data.theta_deg).tolist())
    summary = result.summary()
    summary["recordings"] = exit_errors(result, recordings)
    files = [
        write_csv(out / "flow.csv", result.table(extra)),
        write_json(out / "summary.json", summary),
        atomic_write(out / "flow.png", lambda p: plot_flow(result, recordings, p)),
    ]
    return files


def _liner_outputs(result) -> list[Path]:
    """liners.csv, liners.vtu and liners.png of a run whose deck tracked the liners (none for older runs)."""
    from chutecli.analysis.liners import add_analytic, reduce_liners, write_liner_outputs

    from chutecli.analysis.liner_contacts import reduce_contacts

    maps = reduce_liners(result.directory, result.manifest, result.steady_from_s, result.steady_to_s)
    if maps is None:
        return []
    maps.add_contacts(reduce_contacts(result.directory, result.manifest, maps.facets, result.steady_from_s,
                                      result.steady_to_s))
    result.liners = add_analytic(maps, result.manifest.case_source)
    return write_liner_outputs(maps, result.directory)


def _belt_outputs(result, steady_files: list[Path]) -> list[Path]:
    """belt_load.csv of a run with a receiving belt (chutecli.analysis.belt_load); none without one."""
    from chutecli.analysis.belt_load import BeltFrame, belt_load
    from chutecli.dem.dumps import dump_columns, iter_frames

    d, m = result.directory, result.manifest
    stl = d / "meshes" / "receiving_belt.stl"
    if m.receiving_belt_speed_mps is None or not stl.is_file() or not steady_files:
        return []
    columns = dump_columns(d / "dumps") if any(p.suffix == ".bin" for p in steady_files) else None
    frames = (f for p in steady_files for f in iter_frames(p, columns if p.suffix == ".bin" else None))
    fed = (m.mass_flow_kgs or 0.0) * (result.steady_to_s - result.steady_from_s)
    skirts = d / "meshes" / "skirts.stl"
    belt = BeltFrame.from_stl(stl, m.receiving_belt_speed_mps, skirts if skirts.is_file() else None)
    result.belt = belt_load(frames, belt, max(m.particle_diameters_m), fed_kg=fed or None)
    return [write_csv(d / "belt_load.csv", result.belt.profile)]


def write_dem_outputs(result) -> list[Path]:
    """dem_velocity.csv, dem_trajectory.csv, summary.json, the liner maps and belt load, and the
    steady frames for ParaView: particles/particles_<step>.vtu (a point cloud each, with speed,
    zone and layer) gathered by particles.pvd as a time series."""
    from chutecli.analysis.dem_reduce import particle_zones
    from chutecli.dem.dumps import dump_files, dump_step, iter_frames
    from chutecli.dem.manifest import read_manifest, record_tables, with_run_id
    from chutecli.io import output_folder
    from chutecli.paraview import PARTICLES_DIR, PARTICLES_SERIES, write_particles, write_pvd

    d = result.directory
    result.manifest = with_run_id(read_manifest(d))  # a legacy run gets its id before summary.json names it
    files = [write_csv(d / "dem_velocity.csv", result.velocity_frame())]
    env = result.envelope.to_frame() if result.envelope is not None else pd.DataFrame(columns=["x_m", "z_lower_m", "z_upper_m"])
    files.append(write_csv(d / "dem_trajectory.csv", env))
    dt = result.manifest.timestep_s
    # Pick the steady frames by file name, so only the ten written are parsed again.
    steady = [p for p in dump_files(d / "dumps") if dump_step(p) * dt >= result.steady_from_s]
    load_files = _liner_outputs(result) + _belt_outputs(result, steady)
    files.append(write_json(d / "summary.json", result.summary()))
    # A fresh particles/ swapped in whole: no frame of an earlier analysis (another steady
    # window, another run) stays beside these, and a failure leaves the old folder as it was.
    series = []
    with output_folder(d / PARTICLES_DIR, overwrite=True, keep_on_engine_failure=False) as particles:
        for path in steady[:: max(1, len(steady) // 10)]:
            for frame in iter_frames(path):
                zone, layer = particle_zones(frame, result.manifest)
                name = f"particles_{frame.timestep}.vtu"
                write_particles(particles / name, frame, zone=zone, layer=layer)
                series.append({"timestep": frame.timestep * dt, "file": f"{PARTICLES_DIR}/{name}"})
    files += [d / str(e["file"]) for e in series]
    files.append(write_pvd(d / PARTICLES_SERIES, series))
    files += load_files
    # Last: the manifest names these tables and particle files as this run's (readers
    # check it), and a legacy manifest gets its run id now.
    result.manifest = record_tables(d, result.manifest, files)
    return files
