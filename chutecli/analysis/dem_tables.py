"""Read a DEM result directory (as ``chute dem run`` / ``chute dem analyse`` write it).

A result directory holds ``dem_velocity.csv`` (velocity by angle per zone),
``dem_trajectory.csv`` (the free stream's envelope), ``summary.json`` (steady window,
mass balance) and ``run.json`` (the run's manifest); optionally ``dumps/*.dump`` and
``particles/*.vtk``, from which the last frame's particle positions are read for the
report's sketch.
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


def _read_vtk_points(path: Path) -> np.ndarray:
    """The POINTS of a particle VTK file (as :func:`chutecli.analysis.dem_reduce.write_particles_vtk` writes it)."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise RunError(path, "not a particle VTK file: not UTF-8 text") from None
    for i, line in enumerate(lines):
        m = re.match(r"POINTS\s+(\d+)", line)
        if m:
            n = int(m.group(1))
            try:
                values = np.array(" ".join(lines[i + 1:i + 1 + n]).split(), dtype=float)
            except ValueError:
                raise RunError(path, "a point is not three numbers", line=i + 2) from None
            if values.size != 3 * n or not np.isfinite(values).all():
                raise RunError(path, f"POINTS {n}: expected {n} rows of three finite numbers", line=i + 1)
            return values.reshape(-1, 3)
    raise RunError(path, "not a particle VTK file: no POINTS")


def last_particles(directory: str | Path, manifest: Optional["RunManifest"] = None
                   ) -> Optional[tuple[np.ndarray, np.ndarray, str]]:
    """x, z of the particles in the run's last dump (else its last particles/*.vtk), and the source.

    ``None`` when the directory holds neither.  A VTK file is read only when the run's
    manifest (``manifest``, else the folder's ``run.json``) records it with its SHA-256,
    like every table (:func:`chutecli.dem.manifest.check_tables`); the dumps are the
    engine's own output, written in the run folder that is swapped in whole.

    Raises
    ------
    RunError
        The last VTK file is not this run's (another run's, changed since, not recorded)
        or not a particle VTK file.
    """
    from chutecli.dem.dumps import dump_files, read_dump
    from chutecli.dem.manifest import check_tables, read_manifest

    d = Path(directory)
    files = dump_files(d / "dumps") if (d / "dumps").is_dir() else []
    if files:
        frames = read_dump(files[-1])
        if frames:
            f = frames[-1]
            return f["x"], f["z"], f"{files[-1].name}, step {f.timestep}"
    vtks = sorted((d / "particles").glob("*.vtk"), key=lambda p: int((re.findall(r"\d+", p.stem) or ["-1"])[-1]))
    if vtks:
        note = check_tables(d, manifest if manifest is not None else read_manifest(d), (f"particles/{vtks[-1].name}",))
        if note:
            log.info(note)
        pts = _read_vtk_points(vtks[-1])
        return pts[:, 0], pts[:, 2], vtks[-1].name
    return None
