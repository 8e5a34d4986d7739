"""Read a DEM result directory (as ``chute dem run`` / ``chute dem analyse`` write it).

A result directory holds ``dem_velocity.csv`` (velocity by angle per zone),
``dem_trajectory.csv`` (the free stream's envelope), ``summary.json`` (steady window,
mass balance) and ``run.json`` (the run's manifest); optionally ``dumps/*.dump`` and
the steady frames ``particles.pvd`` / ``particles/*.vtu``, from which the last frame's
particles are read for the report's drawings.
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import numpy as np
import pandas as pd

from chutecli.errors import CaseError, RunError
from chutecli.tables import Envelope, VelocityTable

if TYPE_CHECKING:
    from chutecli.dem.manifest import RunManifest

log = logging.getLogger("chutecli")

REQUIRED = ("dem_velocity.csv", "dem_trajectory.csv", "summary.json", "run.json")


@dataclass
class DemTables:
    directory: Path
    tables: dict[str, VelocityTable]
    envelope: Optional[Envelope]
    summary: dict
    manifest: Optional["RunManifest"] = None

    @property
    def label(self) -> str:
        return f"DEM ({self.directory.name})"


def _read_csv(path: Path, columns: tuple[str, ...]) -> pd.DataFrame:
    try:
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise CaseError(path, "", f"not a CSV table ({exc.__class__.__name__})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise CaseError(path, "header", f"expected the columns {','.join(columns)}, missing {','.join(missing)}")
    return frame


def read_dem_results(directory: str | Path) -> DemTables:
    """The tables of a DEM result directory, checked to be the tables of its manifest's run.

    Raises
    ------
    CaseError
        The folder is missing or lacks one of the tables (exit status 2: a wrong --dem).
    RunError
        Its manifest is damaged, its run failed, or a table is not its run's own
        (another run's, or changed since; see :func:`chutecli.dem.manifest.check_tables`).
    """
    from chutecli.dem.manifest import read_manifest, check_tables
    from chutecli.report.outputs import DEM_TABLES

    d = Path(directory)
    if not d.is_dir():
        raise CaseError(d, "", "DEM result directory not found")
    missing = [n for n in REQUIRED if not (d / n).is_file()]
    if missing:
        raise CaseError(d, "", f"not a DEM result: missing {', '.join(missing)} (run 'chute dem run' or 'chute dem analyse')")
    manifest = read_manifest(d, kind="transfer")
    if manifest.status == "failed":
        raise RunError(d / "run.json", f"the run failed ({manifest.failure}): it has no results")
    note = check_tables(d, manifest, DEM_TABLES)
    if note:
        log.info(note)
    vel = _read_csv(d / "dem_velocity.csv", ("zone", "theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "v_std_mps", "n"))
    tables = {}
    for zone, g in vel.groupby("zone", sort=False):
        tables[str(zone)] = VelocityTable(
            str(zone), g.theta_deg.to_numpy(float), g.v_avg_mps.to_numpy(float), g.v_min_mps.to_numpy(float),
            g.v_max_mps.to_numpy(float), g.v_std_mps.to_numpy(float), g.n.to_numpy(float), source=str(d),
        )
    env_frame = _read_csv(d / "dem_trajectory.csv", ("x_m", "z_lower_m", "z_upper_m"))
    envelope = None
    if len(env_frame):
        env_frame = env_frame.sort_values("x_m")
        envelope = Envelope(env_frame.x_m.to_numpy(float), env_frame.z_lower_m.to_numpy(float),
                            env_frame.z_upper_m.to_numpy(float), source=str(d))
    try:
        summary = json.loads((d / "summary.json").read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunError(d / "summary.json", f"not JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise RunError(d / "summary.json", f"expected a JSON object, got {type(summary).__name__}")
    return DemTables(d, tables, envelope, summary, manifest)


@dataclass(frozen=True)
class ParticleFrame:
    """One frame of a run's particles: positions and velocities ``(n, 3)`` [m], [m/s], and where it came from."""

    points_m: np.ndarray
    velocity_mps: np.ndarray
    source: str

    @property
    def speed_mps(self) -> np.ndarray:
        return np.linalg.norm(self.velocity_mps, axis=1)


def _particle_series(d: Path, manifest: Optional["RunManifest"]) -> list[Path]:
    """The run's particle VTU files in time order: as particles.pvd names them (the .pvd itself
    checked against the manifest), else by the step in their names."""
    from chutecli.paraview import PARTICLES_DIR, PARTICLES_SERIES, read_pvd

    if (d / PARTICLES_SERIES).is_file():
        _check_recorded(d, PARTICLES_SERIES, manifest)
        try:
            entries = read_pvd(d / PARTICLES_SERIES)
        except ValueError as exc:
            raise RunError(d / PARTICLES_SERIES, str(exc).split(": ", 1)[-1]) from None
        return [Path(e["path"]) for e in sorted(entries, key=lambda e: float(e.get("timestep", 0.0)))]
    return sorted((d / PARTICLES_DIR).glob("*.vtu"), key=lambda p: int((re.findall(r"\d+", p.stem) or ["-1"])[-1]))


def _check_recorded(d: Path, name: str, manifest: Optional["RunManifest"]) -> None:
    from chutecli.dem.manifest import check_tables, read_manifest

    note = check_tables(d, manifest if manifest is not None else read_manifest(d), (name,))
    if note:
        log.info(note)


def last_frame(directory: str | Path, manifest: Optional["RunManifest"] = None) -> Optional[ParticleFrame]:
    """The particles of the run's last dump (else of its last steady frame, particles/*.vtu).

    ``None`` when the directory holds neither.  A particle file (and the particles.pvd naming
    it) is read only when the run's manifest (``manifest``, else the folder's ``run.json``)
    records it with its SHA-256, like every table (:func:`chutecli.dem.manifest.check_tables`);
    the dumps are the engine's own output, written in the run folder that is swapped in whole.

    Raises
    ------
    RunError
        The last particle file is not this run's (another run's, changed since, not
        recorded) or not a particle VTU file.
    """
    from chutecli.dem.dumps import dump_files, read_dump
    from chutecli.paraview import read_particles

    d = Path(directory)
    files = dump_files(d / "dumps") if (d / "dumps").is_dir() else []
    if files:
        frames = read_dump(files[-1])
        if frames:
            f = frames[-1]
            pts = np.column_stack([f["x"], f["y"], f["z"]])
            vel = np.column_stack([f["vx"], f["vy"], f["vz"]])
            return ParticleFrame(pts, vel, f"{files[-1].name}, step {f.timestep}")
    series = _particle_series(d, manifest)
    if series:
        last = series[-1]
        _check_recorded(d, last.relative_to(d).as_posix(), manifest)
        pts, data = read_particles(last)
        vel = data.get("velocity", np.zeros_like(pts))
        return ParticleFrame(pts, np.asarray(vel, dtype=float).reshape(-1, 3), last.name)
    return None


def last_particles(directory: str | Path, manifest: Optional["RunManifest"] = None
                   ) -> Optional[tuple[np.ndarray, np.ndarray, str]]:
    """x, z of the particles of :func:`last_frame`, and its source; ``None`` without a frame."""
    frame = last_frame(directory, manifest)
    if frame is None:
        return None
    return frame.points_m[:, 0], frame.points_m[:, 2], frame.source
