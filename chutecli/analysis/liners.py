"""Liner maps from a DEM run: per-facet pressure, shear and Finnie wear over the steady window.

What the engine gives (LIGGGHTS 3.8 ``fix mesh/surface/stress``, read in its source
``src/mesh_module_stress.cpp``): at every step, the force of the particles on each facet
(``stress``: that force over the facet's area, a vector [Pa]), its normal and tangential
parts over the area (``normal_stress_average``, ``shear_stress_average`` [Pa]; both the
*instantaneous* values of the dumped step, despite their names) and, with
``wear finnie``, the cumulative wear of each facet

    W = Σ_contacts Σ_steps 2 k f(γ) |v_rel| |F| Δt / A,

summed only while the particle approaches the facet, with γ the angle between the
relative velocity and the facet and f Finnie's angle function
(:func:`chutecli.physics.liner_loads.finnie_angle_function`).  The deck gives the engine
k = 1 for every pair (:data:`chutecli.dem.deck.ENGINE_FINNIE_K`), so W is an energy per
area [J/m²] per unit constant; a liner's wear depth is k [m³/J] times it.

What this module makes of it, over the steady window of the particle reduction:

* ``normal_pressure_pa``, ``shear_stress_pa``: the mean of the dumped instantaneous values
  over the liner dumps in the window (``dem.dump_interval_s`` / 2 apart), with the
  standard error of the normal pressure's mean (successive dumps taken as independent:
  contacts on a chute renew within milliseconds);
* ``wear_power_wm2``: the growth of W over the window divided by its length — the Finnie
  wear rate per unit constant [W/m²]; times k [m³/J] it is a wear depth rate [m/s];
* the force check: the per-facet forces summed over a mesh against the stress module's
  own total force on it (``f_<mesh>[1..3]``, recorded at every liner dump in
  ``dumps/liner_forces.txt``); they are the same sum taken two ways, so they must agree to
  the dump's printed precision.

Outputs (:func:`write_liner_outputs`): ``liners.csv`` (one row per facet: mesh, facet,
centre, θ, y, area, the values), ``liners.vtu`` (the facets with those values as cell
data, for ParaView, written with meshio) and ``liners.png`` (each value along θ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.dem.deck import LINER_DUMP_PREFIX, LINER_FORCE_FILE, LINER_MESHES
from chutecli.dem.manifest import RunManifest
from chutecli.errors import RunError
from chutecli.geometry.arcs import arc_theta

#: Columns of ``liners.csv``, in order.
LINER_COLUMNS = ("mesh", "facet", "x_m", "y_m", "z_m", "theta_deg", "area_m2", "normal_pressure_pa",
                 "normal_pressure_se_pa", "shear_stress_pa", "wear_power_wm2", "samples")
#: The files :func:`write_liner_outputs` writes into a run folder.
LINER_FILES = ("liners.csv", "liners.vtu", "liners.png")
#: Width of the arc over which the DEM's impact force is summed [deg] (1 deg bins).
IMPACT_WINDOW_DEG = 10
#: Fewest liner dumps in the steady window for a map.
MIN_LINER_SAMPLES = 3


@dataclass(frozen=True)
class LinerDump:
    """One ``dump mesh/vtk`` file of one liner mesh."""

    mesh: str
    step: int
    #: Facet corners, shape (n, 3, 3) [m].
    triangles: np.ndarray
    #: Facet areas [m²].
    area_m2: np.ndarray
    #: |F·n| / A and |F − (F·n) n| / A of the dumped step [Pa].
    normal_pa: np.ndarray
    shear_pa: np.ndarray
    #: F / A, the force of the particles on the facet over its area, shape (n, 3) [Pa].
    stress_pa: np.ndarray
    #: Cumulative Finnie wear per unit constant [J/m²].
    wear_jm2: np.ndarray

    @property
    def force_n(self) -> np.ndarray:
        """The per-facet forces summed over the mesh [N]."""
        return (self.stress_pa * self.area_m2[:, None]).sum(axis=0)


def read_liner_dump(path: str | Path, mesh: str) -> LinerDump:
    """Read one LIGGGHTS ``dump mesh/vtk`` file (legacy VTK 5.1 POLYDATA with cell fields).

    meshio 5 does not read legacy POLYDATA, so VTK itself reads it (through pyvista).

    Raises
    ------
    RunError
        The file is missing, unreadable or lacks a field the deck asks for.
    """
    import pyvista as pv

    path = Path(path)
    try:
        poly = pv.read(str(path))
    except Exception as exc:  # VTK's reader raises plain exceptions with its own text
        raise RunError(path, f"not a readable liner dump ({exc})") from None
    needed = ("normal_stress_average", "shear_stress_average", "stress", "wear", "area")
    missing = [n for n in needed if n not in poly.cell_data]
    if missing or poly.n_cells == 0:
        raise RunError(path, f"liner dump without {', '.join(missing) or 'facets'}: expected the fields "
                             "the deck's 'dump mesh/vtk ... stress stresscomponents wear area' writes")
    faces = np.asarray(poly.faces).reshape(-1, 4)
    if not np.all(faces[:, 0] == 3):
        raise RunError(path, "liner dump with non-triangular cells")
    triangles = np.asarray(poly.points, dtype=float)[faces[:, 1:]]
    return LinerDump(mesh=mesh, step=_step(path), triangles=triangles,
                     area_m2=np.asarray(poly.cell_data["area"], dtype=float),
                     normal_pa=np.asarray(poly.cell_data["normal_stress_average"], dtype=float),
                     shear_pa=np.asarray(poly.cell_data["shear_stress_average"], dtype=float),
                     stress_pa=np.asarray(poly.cell_data["stress"], dtype=float).reshape(-1, 3),
                     wear_jm2=np.asarray(poly.cell_data["wear"], dtype=float))


def _step(path: Path) -> int:
    return int(path.stem.rsplit("_", 1)[-1])


def liner_dump_files(directory: str | Path, mesh: str) -> list[Path]:
    """The liner dumps of ``mesh`` in a run folder, in step order."""
    prefix = Path(directory) / LINER_DUMP_PREFIX
    files = [p for p in prefix.parent.glob(f"{prefix.name}{mesh}_*.vtk") if p.stem.rsplit("_", 1)[-1].isdigit()
             and p.stem[len(prefix.name):].rsplit("_", 1)[0] == mesh]
    return sorted(files, key=_step)


def engine_forces(directory: str | Path, meshes: list[str]) -> pd.DataFrame:
    """The stress module's total force on each liner mesh at each liner dump (``dumps/liner_forces.txt``).

    Columns: ``step``, then ``<mesh>_fx_n``, ``<mesh>_fy_n``, ``<mesh>_fz_n`` per mesh in
    the deck's order [N].
    """
    path = Path(directory) / LINER_FORCE_FILE
    try:
        data = np.loadtxt(path, comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise RunError(path, f"unreadable liner force record ({exc})") from None
    names = ["step"] + [f"{m}_f{c}_n" for m in meshes for c in "xyz"]
    if data.shape[1] != len(names):
        raise RunError(path, f"expected {len(names)} columns (step and 3 per liner mesh), found {data.shape[1]}")
    frame = pd.DataFrame(data, columns=names)
    frame["step"] = frame["step"].astype(int)
    return frame


@dataclass
class LinerMaps:
    """Per-facet liner loads of one run over its steady window."""

    facets: pd.DataFrame
    triangles: np.ndarray
    steady_window_s: tuple[float, float]
    #: Per mesh: the largest |per-facet sum − engine total| over the window's dumps [N],
    #: the largest engine total [N], and the dumps compared.
    force_check: dict[str, dict] = field(default_factory=dict)
    #: Roberts' counterparts from the run's case (:meth:`chutecli.predict.transfer.TransferFlow.liner_loads`),
    #: and per zone the (θ, normal pressure) curve drawn beside the DEM; empty when the case cannot be read.
    analytic: dict = field(default_factory=dict)
    analytic_curves: dict = field(default_factory=dict)
    #: The impact-rate and residence maps' summary (chutecli.analysis.liner_contacts); None without a contact dump.
    contacts: Optional[dict] = None

    def add_contacts(self, contacts) -> None:
        """Join the per-facet impact rate, residence and contact speed of a
        :class:`chutecli.analysis.liner_contacts.ContactMaps` (nothing for None)."""
        if contacts is None:
            return
        joined = self.facets.merge(contacts.facets, on=["mesh", "facet"], how="left", validate="one_to_one")
        self.facets = joined
        self.contacts = contacts.summary()

    def peaks(self) -> dict[str, dict]:
        """Per mesh: the peak normal pressure and wear power, and where they are (θ, y)."""
        out = {}
        for mesh, rows in self.facets.groupby("mesh", sort=False):
            entry = {"samples": int(rows["samples"].iloc[0])}
            for column in ("normal_pressure_pa", "shear_stress_pa", "wear_power_wm2"):
                i = rows[column].idxmax()
                entry[column] = {"peak": float(rows.at[i, column]), "theta_deg": _num(rows.at[i, "theta_deg"]),
                                 "y_m": float(rows.at[i, "y_m"]), "x_m": float(rows.at[i, "x_m"]),
                                 "z_m": float(rows.at[i, "z_m"])}
            out[str(mesh)] = entry
        return out

    def impact_forces(self) -> dict[str, float]:
        """Per strip (hood, spoon): the normal force over its most loaded 10 deg [N], the DEM's
        counterpart of the analytic impact force (the stream's footprint, however it is spread)."""
        out = {}
        for mesh in ("hood", "spoon"):
            rows = self.facets[self.facets["mesh"] == mesh]
            if rows.empty:
                continue
            force = (rows["normal_pressure_pa"] * rows["area_m2"]).groupby(rows["theta_deg"].round(0)).sum()
            window = force.rolling(IMPACT_WINDOW_DEG, min_periods=1, center=True).sum()
            out[mesh] = {"force_n": float(window.max()), "theta_deg": float(window.idxmax())}
        return out

    def summary(self) -> dict:
        return {"steady_window_s": list(self.steady_window_s), "peaks": self.peaks(), "force_check": self.force_check,
                "impact_force_n": self.impact_forces(), "analytic": self.analytic, "contacts": self.contacts,
                "wear_units": "Finnie wear power per unit Finnie constant [W/m2]; times k [m3/J] a wear depth rate [m/s]"}


def _num(value) -> Optional[float]:
    v = float(value)
    return v if math.isfinite(v) else None


def liner_meshes_of(manifest: RunManifest) -> list[str]:
    """The liner meshes a run tracked (in the deck's order)."""
    return list(manifest.liner_meshes or [])


def reduce_liners(directory: str | Path, manifest: RunManifest, steady_from_s: float,
                  steady_to_s: float) -> Optional[LinerMaps]:
    """The liner maps of a run over ``[steady_from_s, steady_to_s]``; None for a run without liner dumps.

    Raises
    ------
    RunError
        A liner dump is damaged, or fewer than MIN_LINER_SAMPLES fall in the window.
    """
    directory = Path(directory)
    meshes = liner_meshes_of(manifest)
    if not meshes:
        return None
    dt = manifest.timestep_s
    forces = engine_forces(directory, meshes)
    frames, triangles, checks = [], [], {}
    for mesh in meshes:
        files = [p for p in liner_dump_files(directory, mesh) if steady_from_s - 0.5 * dt <= _step(p) * dt <= steady_to_s + 0.5 * dt]
        if len(files) < MIN_LINER_SAMPLES:
            raise RunError(directory / LINER_DUMP_PREFIX, f"{len(files)} liner dumps of {mesh} in the steady window "
                                                          f"{steady_from_s:g}-{steady_to_s:g} s: need {MIN_LINER_SAMPLES}")
        dumps = [read_liner_dump(p, mesh) for p in files]
        first, last = dumps[0], dumps[-1]
        span_s = (last.step - first.step) * dt
        normal = np.stack([d.normal_pa for d in dumps])
        n = len(dumps)
        centres = first.triangles.mean(axis=1)
        frames.append(pd.DataFrame({
            "mesh": mesh, "facet": np.arange(len(first.area_m2)),
            "x_m": centres[:, 0], "y_m": centres[:, 1], "z_m": centres[:, 2],
            "theta_deg": _facet_theta(manifest, mesh, centres),
            "area_m2": first.area_m2,
            "normal_pressure_pa": normal.mean(axis=0),
            "normal_pressure_se_pa": normal.std(axis=0, ddof=1) / math.sqrt(n),
            "shear_stress_pa": np.stack([d.shear_pa for d in dumps]).mean(axis=0),
            "wear_power_wm2": (last.wear_jm2 - first.wear_jm2) / span_s if span_s > 0 else np.nan,
            "samples": n,
        }))
        triangles.append(first.triangles)
        checks[mesh] = _force_check(dumps, forces, mesh)
    facets = pd.concat(frames, ignore_index=True)[list(LINER_COLUMNS)]
    return LinerMaps(facets, np.concatenate(triangles), (steady_from_s, steady_to_s), checks)


def _facet_theta(manifest: RunManifest, mesh: str, centres: np.ndarray) -> np.ndarray:
    """Roberts' θ of each facet centre seen from its arc's centre [deg]; NaN off the arcs."""
    kind = mesh.split("_")[0]
    arc = manifest.arcs.get(kind)
    if arc is None:
        return np.full(len(centres), np.nan)
    return arc_theta(kind, arc.centre_m, centres[:, 0], centres[:, 2])


def _force_check(dumps: list[LinerDump], forces: pd.DataFrame, mesh: str) -> dict:
    by_step = forces.set_index("step")
    cols = [f"{mesh}_f{c}_n" for c in "xyz"]
    worst, largest, compared = 0.0, 0.0, 0
    for d in dumps:
        if d.step not in by_step.index:
            continue
        engine = by_step.loc[d.step, cols].to_numpy(dtype=float)
        worst = max(worst, float(np.abs(d.force_n - engine).max()))
        largest = max(largest, float(np.abs(engine).max()))
        compared += 1
    return {"max_difference_n": worst, "max_engine_force_n": largest, "dumps_compared": compared}


def write_liner_outputs(maps: LinerMaps, directory: str | Path) -> list[Path]:
    """``liners.csv``, ``liners.vtu`` (ParaView) and ``liners.png`` in the run folder."""
    from chutecli.io import atomic_write, write_csv
    from chutecli.report.plots import plot_liner_maps

    directory = Path(directory)
    files = [write_csv(directory / "liners.csv", maps.facets)]
    files.append(atomic_write(directory / "liners.vtu", lambda p: _write_vtu(maps, p)))
    curves = {"normal_pressure_pa": maps.analytic_curves} if maps.analytic_curves else None
    files.append(atomic_write(directory / "liners.png", lambda p: plot_liner_maps(maps.facets, p, analytic=curves)))
    return files


def add_analytic(maps: LinerMaps, case_source: Optional[str]) -> LinerMaps:
    """Attach Roberts' liner loads of the run's case to ``maps`` (nothing when the case cannot be read)."""
    from chutecli.errors import ChuteError
    from chutecli.predict.transfer import predict_flow
    from chutecli.spec.loader import load_case

    if not case_source or not Path(case_source).is_file():
        return maps
    try:
        flow = predict_flow(load_case(case_source))
    except (ChuteError, ValueError):
        return maps  # a case the analytic model refuses: the DEM maps stand alone
    maps.analytic = flow.liner_loads()
    rho_b = flow.case.material.bulk_density_kgm3
    maps.analytic_curves = {z.zone: z.curve(z.normal_pressure_pa(rho_b)) for z in flow.zones}
    return maps


def _write_vtu(maps: LinerMaps, path: Path) -> None:
    import meshio

    points, inverse = np.unique(maps.triangles.reshape(-1, 3), axis=0, return_inverse=True)
    f = maps.facets
    mesh_ids = {name: i for i, name in enumerate(dict.fromkeys(f["mesh"]))}
    values = [c for c in f.columns if c not in ("mesh", "facet", "x_m", "y_m", "z_m", "samples")]
    cell_data = {c: [f[c].to_numpy(dtype=float)] for c in values}
    cell_data["surface_id"] = [f["mesh"].map(mesh_ids).to_numpy(dtype=np.int32)]
    meshio.write(str(path), meshio.Mesh(points, [("triangle", inverse.reshape(-1, 3))], cell_data=cell_data),
                 file_format="vtu")
