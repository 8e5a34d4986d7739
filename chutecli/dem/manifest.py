"""The run manifest (``run.json``): what a DEM run was, how it went, which tables it made.

One typed model, written by the run templates and the engine wrapper and read by every
command that reads a run folder (``dem analyse``, ``compare --dem``, ``diagnose --dem``,
``synth --dem-from``, the bench measurement).  Each run gets a ``run_id`` when its inputs
are written; the tables a reduction writes are recorded in the manifest under that id
with their SHA-256, so a reader can tell tables of *this* run from tables some earlier
run or a hand left behind (:func:`check_tables`).

Manifests written before the run id existed (``schema`` 1, no ``run_id``: the shipped
results in ``cases/dem/results``) still read; their tables cannot be checked, which
:func:`check_tables` says in its return value.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import uuid
from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from chutecli import __version__
from chutecli.errors import RunError

MANIFEST = "run.json"
#: 1: no run id (before the manifest was typed); 2: run id and table record.
SCHEMA = 2


def new_run_id() -> str:
    """A fresh run id: 32 hex digits (uuid4), unique for every run."""
    return uuid.uuid4().hex


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class ArcRecord(BaseModel):
    """An arc of the transfer, as the reduction needs it (pulley frame, degrees)."""

    model_config = ConfigDict(extra="forbid")
    centre_m: tuple[float, float]
    radius_m: float = Field(gt=0, allow_inf_nan=False)
    theta_start_deg: float = Field(allow_inf_nan=False)
    theta_end_deg: float = Field(allow_inf_nan=False)
    width_m: float = Field(gt=0, allow_inf_nan=False)


class TableRecord(BaseModel):
    """Files a reduction of the run wrote: path in the run folder (``dem_velocity.csv``,
    ``particles/particles_21540.vtu``) -> SHA-256, and the run they belong to."""

    run_id: str
    files: dict[str, str]


class RunManifest(BaseModel):
    """``run.json`` of a transfer or bench run.

    Keys a kind does not use are None.  Unknown keys are kept (a newer chute may add
    some), never interpreted.
    """

    model_config = ConfigDict(extra="allow", populate_by_name=True)

    schema_: int = Field(1, alias="schema")
    run_id: Optional[str] = None
    kind: Literal["transfer", "bench"] = "transfer"
    chute_version: str = ""
    python: str = ""
    case_name: str = ""
    case_source: Optional[str] = None
    deck: str
    n_procs: int = Field(1, ge=1)
    timestep_s: float = Field(gt=0, allow_inf_nan=False)
    rayleigh_time_s: Optional[float] = None
    timestep_fraction: Optional[float] = None
    n_steps: int = Field(ge=0)
    dump_every: int = Field(ge=1)
    duration_s: float = Field(gt=0, allow_inf_nan=False)
    #: Diameters of the simulated spheres [m] (parcels when coarse-grained).
    particle_diameters_m: list[float] = Field(min_length=1)
    #: Diameters of the particles the parcels stand for [m]; None for runs before coarse-graining.
    physical_particle_diameters_m: Optional[list[float]] = None
    coarse_graining: float = Field(1.0, ge=1, allow_inf_nan=False)
    box_lo: tuple[float, float, float]
    box_hi: tuple[float, float, float]
    # transfer runs
    processors: Optional[list[int]] = None
    mass_flow_kgs: Optional[float] = None
    arcs: dict[Literal["hood", "spoon"], ArcRecord] = Field(default_factory=dict)
    receiving_surface_z_m: Optional[float] = None
    #: The receiving belt: its speed [m/s], width [m] and incline [deg] (None before belt loads were reduced).
    receiving_belt_speed_mps: Optional[float] = None
    receiving_belt_width_m: Optional[float] = None
    receiving_inclination_deg: Optional[float] = None
    #: Liner meshes whose stress and Finnie wear the engine tracked and dumped (``dumps/liners_<mesh>_<step>.vtk``).
    liner_meshes: list[str] = Field(default_factory=list)
    #: Every mesh of the deck's ``fix walls``, in its order: the mesh index of the contact dump
    #: (``dumps/liner_contacts.txt``); empty for runs without one.
    wall_meshes: list[str] = Field(default_factory=list)
    #: Steps between the contact dump's samples.
    impact_every: Optional[int] = None
    #: False when the case's ``dem.liner_maps`` left the liner stress, wear and contact dumps out
    #: of the deck (the analysis then says "liner maps not computed"); True for every other run.
    liner_maps: bool = True
    belt_radius_m: Optional[float] = Field(None, gt=0, allow_inf_nan=False)
    inclination_deg: Optional[float] = Field(None, allow_inf_nan=False)
    # bench runs
    test: Optional[Literal["slump", "hopper"]] = None
    motion_start_s: Optional[float] = None
    motion_end_s: Optional[float] = None
    fill_mass_target_kg: Optional[float] = None
    vessel_volume_m3: Optional[float] = None
    surface_z_m: float = 0.0
    centre_xy_m: tuple[float, float] = (0.0, 0.0)
    outlet_z_m: Optional[float] = None
    outlet_radius_m: Optional[float] = None
    top_radius_m: Optional[float] = None
    surface_size_m: Optional[float] = None
    parameters: dict = Field(default_factory=dict)
    # the engine's outcome (absent until the run ends)
    status: Literal["written", "running", "ok", "failed"] = "written"
    argv: list[str] = Field(default_factory=list)
    engine: Optional[str] = None
    exit_code: Optional[int] = None
    wall_time_s: Optional[float] = None
    inserted_count: int = 0
    inserted_kg: float = 0.0
    delivered_kg: Optional[float] = None
    delivered_count: Optional[int] = None
    final_atoms: int = 0
    sim_time_s: float = 0.0
    engine_warnings: list[str] = Field(default_factory=list)
    failure: Optional[str] = None
    # the tables a reduction of this run wrote
    tables: Optional[TableRecord] = None

    @field_validator("particle_diameters_m", "physical_particle_diameters_m")
    @classmethod
    def _positive_diameters(cls, value: Optional[list[float]]) -> Optional[list[float]]:
        if value is not None and not all(math.isfinite(d) and d > 0 for d in value):
            raise ValueError(f"expected particle diameters > 0, got {value}")
        return value

    def to_json(self) -> dict:
        return self.model_dump(mode="json", by_alias=True)


def write_manifest(directory: Path, manifest: RunManifest) -> Path:
    """Write ``run.json`` (atomically, honouring the umask), stamped with the versions."""
    from chutecli.io import write_json

    stamped = manifest.model_copy(update={"chute_version": __version__, "python": sys.version.split()[0]})
    return write_json(Path(directory) / MANIFEST, stamped.to_json(), stamp=False)


def read_manifest(directory: str | Path, kind: Optional[str] = None) -> RunManifest:
    """The manifest of a run folder.

    Raises
    ------
    RunError
        No folder, no ``run.json``, not JSON (with its line), not a mapping, a key
        missing or of the wrong type (with its key path), or a run of another kind.
    """
    from chutecli.spec.loader import _describe, _model_loc, key_path

    directory = Path(directory)
    path = directory / MANIFEST
    if not directory.is_dir():
        raise RunError(directory, "run folder not found")
    if not path.is_file():
        raise RunError(directory, f"not a chute DEM run (no {MANIFEST})")
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise RunError(path, "not a run manifest: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise RunError(path, f"not a run manifest: not valid JSON ({exc.msg})", exc.lineno) from None
    except OSError as exc:
        raise RunError(path, f"cannot read the run manifest ({exc.strerror or exc})") from None
    if not isinstance(data, dict):
        raise RunError(path, f"not a run manifest: expected a JSON object, got {type(data).__name__}")
    try:
        manifest = RunManifest.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise RunError(path, f"{key_path(_model_loc(first))}: {_describe(first)}") from None
    if kind is not None and manifest.kind != kind:
        raise RunError(path, f"not a chute {kind} run (run.json says kind {manifest.kind!r})")
    if manifest.kind == "transfer" and (manifest.belt_radius_m is None or manifest.inclination_deg is None):
        missing = "belt_radius_m" if manifest.belt_radius_m is None else "inclination_deg"
        raise RunError(path, f"{missing}: missing required key (a transfer run)")
    return manifest


def with_run_id(manifest: RunManifest) -> RunManifest:
    """The manifest with a run id (a legacy one, made before run ids, gets a new id)."""
    if manifest.run_id is not None:
        return manifest
    return manifest.model_copy(update={"run_id": new_run_id(), "schema_": SCHEMA})


def record_tables(directory: Path, manifest: RunManifest, files: list[Path]) -> RunManifest:
    """Record ``files`` (written in ``directory``, keyed by their path in it) as this run's in its manifest."""
    manifest = with_run_id(manifest)
    directory = Path(directory)
    record = TableRecord(run_id=manifest.run_id,
                         files={Path(p).relative_to(directory).as_posix(): file_sha256(p) for p in files})
    manifest = manifest.model_copy(update={"tables": record})
    write_manifest(directory, manifest)
    return manifest


def check_tables(directory: str | Path, manifest: RunManifest, names: tuple[str, ...]) -> Optional[str]:
    """Check that the tables ``names`` in ``directory`` are the ones this manifest's run made.

    Returns None when they are, or a note when the manifest predates run ids (nothing to
    check against).

    Raises
    ------
    RunError
        A table was not made by this run: the manifest records no reduction, another
        run's id, or a different file (changed or replaced since).
    """
    directory = Path(directory)
    if manifest.run_id is None:
        return f"{directory / MANIFEST} predates run ids: its tables cannot be checked against the run"
    record = manifest.tables
    if record is None:
        raise RunError(directory / MANIFEST, f"run {manifest.run_id} records no tables: its tables are not its own "
                                             f"(run 'chute dem analyse {directory}')")
    if record.run_id != manifest.run_id:
        raise RunError(directory / MANIFEST, f"the tables belong to run {record.run_id}, not to this run "
                                             f"{manifest.run_id} (run 'chute dem analyse {directory}')")
    for name in names:
        expected = record.files.get(name)
        if expected is None:
            raise RunError(directory / name, f"not a table of run {manifest.run_id} (run.json does not list it)")
        if file_sha256(directory / name) != expected:
            raise RunError(directory / name, f"changed since run {manifest.run_id} wrote it (its SHA-256 differs "
                                             f"from run.json's); run 'chute dem analyse {directory}' again")
    return None
