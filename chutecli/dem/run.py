"""A DEM run of a case: write its inputs, run the engine, check it, keep the logs."""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from chutecli.dem.deck import render_deck
from chutecli.dem.dumps import COLUMNS_FILE
from chutecli.dem.engine import DECK_NAME, EngineProfile, Progress, run_and_record, run_folder
from chutecli.dem.manifest import SCHEMA, ArcRecord, RunManifest, new_run_id, write_manifest
from chutecli.io import output_folder, write_text
from chutecli.geometry.mesh import write_stl, write_surfaces
from chutecli.geometry.transfer import receiving_belt_width_m
from chutecli.spec.model import Case

log = logging.getLogger("chutecli")

#: The run's surfaces for ParaView (a collection of geometry/*.vtu).
GEOMETRY_FILE = "geometry.pvd"


def write_run_inputs(directory: Path, case: Case, deck_name: str, text: str, meshes: dict, *,
                     shown: Optional[list[str]] = None, dump_columns: Optional[tuple[str, ...]] = None) -> None:
    """What every run template writes: meshes/*.stl (binary, read by the engine), an empty
    dumps/, geometry.pvd with geometry/*.vtu of the ``shown`` meshes (default all; ParaView
    opens it as one dataset, a block per surface), the deck, a copy of the case file, and for binary
    dumps the column names they will need (``dumps/columns.txt``)."""
    (directory / "meshes").mkdir(parents=True, exist_ok=True)
    (directory / "dumps").mkdir(exist_ok=True)
    if dump_columns is not None:
        # binary dumps carry no column names: the reader takes them from here
        write_text(directory / "dumps" / COLUMNS_FILE, " ".join(dump_columns) + "\n")
    for name, mesh in meshes.items():
        write_stl(mesh, directory / "meshes" / f"{name}.stl")
    write_surfaces({k: meshes[k] for k in (shown if shown is not None else meshes)}, directory / GEOMETRY_FILE)
    write_text(directory / deck_name, text)
    if case.source and Path(case.source).is_file():
        shutil.copyfile(case.source, directory / "case.yaml")


@dataclass(frozen=True)
class TransferTemplate:
    """Writes a transfer run's inputs; knows nothing of how the engine is started."""

    case: Case
    n_procs: int = 1

    def write_inputs(self, directory: Path) -> RunManifest:
        text, meshes, ctx = render_deck(self.case, n_procs=self.n_procs)
        write_run_inputs(directory, self.case, DECK_NAME, text, meshes,
                         shown=[k for k in meshes if k not in ("insert_face", "sink")], dump_columns=ctx["dump_columns"])
        c = self.case
        arcs = {kind: ArcRecord(centre_m=tuple(arc.centre_m), radius_m=arc.radius_m, theta_start_deg=arc.theta_start_deg,
                                theta_end_deg=arc.theta_end_deg, width_m=arc.width_m)
                for kind in ("hood", "spoon") if (arc := getattr(c, kind)) is not None}
        manifest = RunManifest(
            schema_=SCHEMA,
            run_id=new_run_id(),
            kind="transfer",
            case_name=c.name,
            case_source=c.source,
            deck=DECK_NAME,
            n_procs=self.n_procs,
            processors=list(ctx["processors"]),
            timestep_s=ctx["timestep_s"],
            rayleigh_time_s=ctx["rayleigh_time_s"],
            timestep_fraction=ctx["timestep_fraction"],
            n_steps=ctx["n_steps"],
            dump_every=ctx["dump_every"],
            duration_s=ctx["duration_s"],
            mass_flow_kgs=ctx["mass_flow_kgs"],
            particle_diameters_m=sorted({2 * t["radius_m"] for t in ctx["templates"]}),
            # the particles the parcels stand for: the analysis sets its lengths in their size
            physical_particle_diameters_m=sorted(float(d) for d in ctx["physical_diameters_m"]),
            coarse_graining=ctx["coarse_graining"],
            arcs=arcs,
            receiving_surface_z_m=c.receiving_conveyor.surface_z_m if c.receiving_conveyor else None,
            receiving_belt_speed_mps=c.receiving_conveyor.belt_speed_mps if c.receiving_conveyor else None,
            receiving_belt_width_m=receiving_belt_width_m(c) if c.receiving_conveyor else None,
            receiving_inclination_deg=c.receiving_conveyor.inclination_deg if c.receiving_conveyor else None,
            liner_meshes=list(ctx["liner_meshes"]),
            wall_meshes=[m.id for m in ctx["meshes"]] if ctx["liner_meshes"] else [],
            impact_every=ctx["impact_every"] if ctx["liner_meshes"] else None,
            liner_maps=c.dem.liner_maps,
            belt_radius_m=c.feed_conveyor.belt_radius_m,
            inclination_deg=c.feed_conveyor.inclination_deg,
            box_lo=tuple(ctx["box_lo"]),
            box_hi=tuple(ctx["box_hi"]),
        )
        write_manifest(directory, manifest)
        return manifest


def render_inputs(case: Case, out: Path, *, n_procs: int = 1, overwrite: bool = False) -> RunManifest:
    """``chute dem render``: the deck, meshes and geometry.pvd, nothing run."""
    render_deck(case, n_procs=n_procs)  # validate (time step, geometry) before touching out
    with output_folder(out, overwrite=overwrite) as directory:
        manifest = TransferTemplate(case, n_procs).write_inputs(directory)
    return manifest


def run_dem(case: Case, out: Path, profile: EngineProfile, *, overwrite: bool = False,
            on_progress: Optional[Callable[[Progress], None]] = None,
            before_swap: Optional[Callable[[Path, RunManifest], None]] = None) -> RunManifest:
    """Write the inputs, run the engine, and fail in one line (keeping the logs) when it fails.

    The run is made beside ``out`` and takes its place only when it succeeds
    (:func:`chutecli.dem.engine.run_folder`); ``before_swap(folder, manifest)`` adds to the
    finished run (a reduction, a marker) before it is swapped in, so a failure there
    too leaves ``out`` as it was.
    """
    render_deck(case, n_procs=profile.n_procs)  # a bad case fails before the folder is touched
    with run_folder(out, overwrite=overwrite) as directory:
        manifest = TransferTemplate(case, profile.n_procs).write_inputs(directory)
        manifest = run_and_record(profile, directory, manifest, "DEM run", on_progress)
        if before_swap is not None:
            before_swap(directory, manifest)
    return manifest
