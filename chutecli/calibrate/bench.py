"""The paper's bench tests as LIGGGHTS models: geometry, deck, run.

Two tests of Hastie, Grima & Wypych (2008), section 2.1, each built from the case's
material and its ``calibration`` section:

``slump``
    An acrylic tube (``tube_inner_diameter_m``, ``tube_length_m``) standing on a piece
    of belt is filled by pouring (a loose packing, at the rig's loose-poured bulk
    density: the target mass is ``material.bulk_density_kgm3`` × the tube's volume),
    struck off level with its rim, then lifted at ``lift_speed_mps``; the material
    slumps into a heap.  The paper's DEM removed the tube's 23 ring cells one after the
    other: with the material below the tube's top, removing the lowest remaining cell is
    the same as lifting the whole tube by L/23, so a steady lift is the limit of the
    paper's steps (one cell every L/23 / ``lift_speed_mps`` seconds).
``hopper``
    A conical acrylic hopper (outlet ``outlet_height_m`` above the belt) is filled the
    same way with its outlet closed by a slide gate, struck off at its rim, and the gate
    is pulled sideways at ``gate_speed_mps``; the hopper empties into a heap.

The bench frame has its origin on the belt surface on the tube's (hopper's) axis, z up.
Meshes are written as ASCII STL; the deck extends ``templates/base.lmp.j2`` through
``templates/bench.lmp.j2`` (materials and contact shared by both tests).  Everything
the measurement needs (the start of the lift, the outlet, the radii) goes to the run
manifest, so a run directory can be measured again on its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, Optional

import numpy as np

from chutecli import __version__
from chutecli.constants import G
from chutecli.dem.deck import (
    BIN_DIAMETERS,
    SKIN_RADII,
    _diameters,
    _next_prime_seed,
    _processors,
    environment,
    material_context,
)
from chutecli.dem.engine import EngineProfile, Progress, run_and_record, run_folder
from chutecli.dem.manifest import SCHEMA, RunManifest, new_run_id, write_manifest
from chutecli.dem.run import write_run_inputs
from chutecli.dem.timestep import MAX_RAYLEIGH_FRACTION, plan_timestep
from chutecli.errors import CaseError
from chutecli.geometry.bench import (
    frustum,
    frustum_volume_m3,
    hopper_height_m,
    rectangle_plate,
    round_facets,
    square_plate,
)
from chutecli.geometry.mesh import TriMesh
from chutecli.spec.model import Case

TestName = Literal["slump", "hopper"]
TESTS: tuple[str, ...] = ("slump", "hopper")
#: The bench deck's file name in a run directory.
BENCH_DECK = "in.bench"

#: Clearance between the fill region and the walls [m], so that no sphere is born
#: touching a mesh (insertion checks overlaps between particles only).
FILL_CLEARANCE_M = 5e-4
#: Solid volume fraction of the fill region: random sequential insertion reaches about
#: 0.27 of a narrow cylinder (10 mm spheres in 53 mm, measured); 0.22 inserts at once.
FILL_FRACTION = 0.22
#: Margin of the simulation box round the geometry [m].
BOX_MARGIN_M = 0.02
#: The box reaches this far below the belt [m]: particles rolling off its edge leave it.
BOX_BELOW_M = 0.02
#: Thermo lines per simulated second.
THERMO_PER_S = 100
#: The slide gate overlaps the outlet by this much on every side [m].
GATE_OVERLAP_M = 0.01


# --------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class BenchGeometry:
    """The meshes of one bench test and the numbers its deck and measurement need."""

    test: str
    meshes: dict[str, TriMesh]
    liners: dict[str, str]  # mesh name -> liner name
    comments: dict[str, str]  # mesh name -> which case keys made it
    fill_mass_kg: float  # target: loose-poured bulk density × the vessel's volume
    vessel_volume_m3: float
    fill_radius_m: float
    fill_z_m: tuple[float, float]
    strike_z_m: float  # particles above this are struck off after the fill
    spill_below_z_m: Optional[float]  # hopper: particles below the outlet after the fill are spill
    spill_outside_r_m: Optional[float]  # slump: particles outside the tube are spill
    moving_mesh: str
    motion_velocity_mps: tuple[float, float, float]
    motion_travel_m: float
    outlet_z_m: Optional[float]
    outlet_radius_m: Optional[float]
    top_radius_m: Optional[float]
    surface_size_m: float


def _check_liner(case: Case, key: str, name: str) -> None:
    if name not in case.liners:
        known = ", ".join(sorted(case.liners)) or "none defined"
        raise CaseError(case.source or "<case>", key, f"unknown liner {name!r} (liners: {known})")


def _fill_column(volume_solid_m3: float, radius_m: float, z0_m: float, min_top_m: float) -> tuple[float, float]:
    """A cylinder of ``radius_m`` from ``z0_m`` tall enough to take the solid volume at
    :data:`FILL_FRACTION` (and at least up to ``min_top_m``)."""
    height = volume_solid_m3 / (FILL_FRACTION * math.pi * radius_m**2)
    return z0_m, max(min_top_m, z0_m + height)


def slump_geometry(case: Case) -> BenchGeometry:
    """Belt piece and tube of the slump test (see the module docstring)."""
    s = case.calibration.slump
    src = "calibration.slump"
    _check_liner(case, f"{src}.tube_liner", s.tube_liner)
    _check_liner(case, f"{src}.surface_liner", s.surface_liner)
    d = float(_diameters(case).max())
    r_tube = s.tube_inner_diameter_m / 2
    if s.tube_inner_diameter_m < 4 * d:
        raise CaseError(case.source or "<case>", f"{src}.tube_inner_diameter_m",
                        f"expected at least 4 particle diameters ({4 * d:g} m), got {s.tube_inner_diameter_m:g}")
    if s.surface_size_m < 2 * s.tube_inner_diameter_m:
        raise CaseError(case.source or "<case>", f"{src}.surface_size_m",
                        f"expected at least twice the tube's diameter, got {s.surface_size_m:g}")
    n = round_facets(r_tube, d, case.dem.chord_tolerance)
    # The polygon's vertices are on the circle: its flats are inside by the sagitta.
    tube = frustum("tube", r_tube, r_tube, 0.0, s.tube_length_m, n)
    surface = square_plate("surface", s.surface_size_m)
    volume = math.pi * r_tube**2 * s.tube_length_m
    mass = case.material.bulk_density_kgm3 * volume
    r_fill = r_tube * math.cos(math.pi / n) - FILL_CLEARANCE_M
    z0, z1 = _fill_column(mass / case.material.particle_density_kgm3, r_fill, 0.0, s.tube_length_m)
    lift = s.lift_height_m if s.lift_height_m is not None else s.tube_length_m
    return BenchGeometry(
        test="slump",
        meshes={"surface": surface, "tube": tube},
        liners={"surface": s.surface_liner, "tube": s.tube_liner},
        comments={
            "surface": f"{src}.surface_liner = {s.surface_liner}, {s.surface_size_m:g} m square ({src}.surface_size_m)",
            "tube": f"{src}.tube_inner_diameter_m = {s.tube_inner_diameter_m:g}, {src}.tube_length_m = {s.tube_length_m:g}, "
                    f"liner {s.tube_liner}, {n} facets round",
        },
        fill_mass_kg=mass,
        vessel_volume_m3=volume,
        fill_radius_m=r_fill,
        fill_z_m=(z0, z1),
        strike_z_m=s.tube_length_m,
        spill_below_z_m=None,
        spill_outside_r_m=r_tube,
        moving_mesh="tube",
        motion_velocity_mps=(0.0, 0.0, s.lift_speed_mps),
        motion_travel_m=lift,
        outlet_z_m=None,
        outlet_radius_m=None,
        top_radius_m=r_tube,
        surface_size_m=s.surface_size_m,
    )


def hopper_geometry(case: Case) -> BenchGeometry:
    """Belt piece, conical hopper and slide gate of the hopper test."""
    h = case.calibration.hopper
    src = "calibration.hopper"
    _check_liner(case, f"{src}.hopper_liner", h.hopper_liner)
    _check_liner(case, f"{src}.surface_liner", h.surface_liner)
    d = float(_diameters(case).max())
    if h.outlet_diameter_m < 4 * d:
        raise CaseError(case.source or "<case>", f"{src}.outlet_diameter_m",
                        f"expected at least 4 particle diameters ({4 * d:g} m) for the hopper to flow, got {h.outlet_diameter_m:g}")
    if h.outlet_height_m < 2 * d:
        raise CaseError(case.source or "<case>", f"{src}.outlet_height_m",
                        f"expected at least 2 particle diameters ({2 * d:g} m), got {h.outlet_height_m:g}")
    r_o, r_t = h.outlet_diameter_m / 2, h.top_diameter_m / 2
    if h.surface_size_m < 2 * h.top_diameter_m:
        raise CaseError(case.source or "<case>", f"{src}.surface_size_m",
                        f"expected at least twice the hopper's top diameter, got {h.surface_size_m:g}")
    height = hopper_height_m(h.outlet_diameter_m, h.top_diameter_m, h.half_angle_deg)
    z_o, z_t = h.outlet_height_m, h.outlet_height_m + height
    n = round_facets(r_t, d, case.dem.chord_tolerance)
    cone = frustum("hopper", r_o, r_t, z_o, z_t, n)
    g = r_o + GATE_OVERLAP_M
    gate = rectangle_plate("gate", -g, g, -g, g, z_o)
    surface = square_plate("surface", h.surface_size_m)
    volume = frustum_volume_m3(r_o, r_t, height)
    mass = case.material.bulk_density_kgm3 * volume
    # Poured in from a column above the rim; what lands outside is removed after the fill.
    r_fill = r_t * math.cos(math.pi / n) - FILL_CLEARANCE_M
    z0, z1 = _fill_column(mass / case.material.particle_density_kgm3, r_fill, z_t + FILL_CLEARANCE_M, z_t + 2 * d)
    return BenchGeometry(
        test="hopper",
        meshes={"surface": surface, "hopper": cone, "gate": gate},
        liners={"surface": h.surface_liner, "hopper": h.hopper_liner, "gate": h.hopper_liner},
        comments={
            "surface": f"{src}.surface_liner = {h.surface_liner}, {h.surface_size_m:g} m square ({src}.surface_size_m)",
            "hopper": f"{src}.outlet_diameter_m = {h.outlet_diameter_m:g}, top_diameter_m = {h.top_diameter_m:g}, "
                      f"half_angle_deg = {h.half_angle_deg:g}, outlet_height_m = {h.outlet_height_m:g}, liner {h.hopper_liner}",
            "gate": f"slide gate under the outlet, pulled at {src}.gate_speed_mps = {h.gate_speed_mps:g}",
        },
        fill_mass_kg=mass,
        vessel_volume_m3=volume,
        fill_radius_m=r_fill,
        fill_z_m=(z0, z1),
        strike_z_m=z_t,
        spill_below_z_m=z_o,
        spill_outside_r_m=None,
        moving_mesh="gate",
        motion_velocity_mps=(h.gate_speed_mps, 0.0, 0.0),
        motion_travel_m=2 * g + GATE_OVERLAP_M,
        outlet_z_m=z_o,
        outlet_radius_m=r_o,
        top_radius_m=r_t,
        surface_size_m=h.surface_size_m,
    )


def bench_geometry(case: Case, test: str) -> BenchGeometry:
    if test == "slump":
        return slump_geometry(case)
    if test == "hopper":
        return hopper_geometry(case)
    raise ValueError(f"unknown bench test {test!r} (expected one of {', '.join(TESTS)})")


def _bounds(geom: BenchGeometry) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    lo = np.min([m.bounds[0] for m in geom.meshes.values()], axis=0)
    hi = np.max([m.bounds[1] for m in geom.meshes.values()], axis=0)
    moving = geom.meshes[geom.moving_mesh].bounds
    # the moving mesh's final place must be inside the fixed box (LIGGGHTS: an error)
    v = np.asarray(geom.motion_velocity_mps)
    shift = geom.motion_travel_m * v / np.linalg.norm(v)
    hi = np.maximum(hi, np.asarray(moving[1]) + shift)
    hi[2] = max(hi[2], geom.fill_z_m[1])
    lo = lo - BOX_MARGIN_M
    hi = hi + BOX_MARGIN_M
    lo[2] = -BOX_BELOW_M
    return tuple(float(a) for a in lo), tuple(float(a) for a in hi)  # type: ignore[return-value]


# --------------------------------------------------------------------------- deck
def bench_context(case: Case, test: str, *, n_procs: int = 1) -> dict[str, Any]:
    """Every value of a bench deck, with the case key behind it."""
    geom = bench_geometry(case, test)
    settings = getattr(case.calibration, test)
    src = case.source or "<case>"
    liners = []
    for name in geom.meshes:
        if geom.liners[name] not in liners:
            liners.append(geom.liners[name])
    mat = material_context(case, liners)
    diameters = mat["diameters_m"]
    r_min, r_max = float(diameters.min()) / 2, float(diameters.max()) / 2
    skin = SKIN_RADII * r_max
    lo, hi = _bounds(geom)
    v_max = math.sqrt(2 * G * (geom.fill_z_m[1] - 0.0)) + float(np.linalg.norm(geom.motion_velocity_mps))
    m = case.material
    plan = plan_timestep(r_min, m.particle_density_kgm3, m.youngs_modulus_pa, m.poisson_ratio,
                         case.dem.timestep_fraction, v_max, skin)
    if not plan.stable:
        raise CaseError(src, "dem.timestep_fraction", "unstable time step: " + "; ".join(plan.problems))
    dt = plan.timestep_s
    fill_steps = max(1, int(round(settings.fill_time_s / dt)))
    speed = float(np.linalg.norm(geom.motion_velocity_mps))
    motion_steps = max(1, int(round(geom.motion_travel_m / speed / dt)))
    run_steps = max(1, int(round(settings.duration_s / dt)))
    meshes = [
        {"id": name, "file": f"meshes/{name}.stl", "type": mat["liner_type"][geom.liners[name]], "comment": geom.comments[name]}
        for name in geom.meshes
    ]
    seed = _next_prime_seed(mat["next_seed"])
    ctx: dict[str, Any] = {
        "version": __version__,
        "case_name": case.name,
        "case_file": Path(src).name,
        "test": test,
        "processors": _processors(n_procs, lo, hi, 2 * r_max),
        "box_lo": lo,
        "box_hi": hi,
        "skin_m": skin,
        "bin_size_m": BIN_DIAMETERS * 2 * r_max,
        "timestep_s": dt,
        "timestep_fraction": case.dem.timestep_fraction,
        "rayleigh_time_s": plan.rayleigh_time_s,
        "max_rayleigh_fraction": MAX_RAYLEIGH_FRACTION,
        "g": G,
        "meshes": meshes,
        "fill_seed": seed,
        "fill_mass_kg": geom.fill_mass_kg,
        "bulk_density_kgm3": m.bulk_density_kgm3,
        "vessel_volume_m3": geom.vessel_volume_m3,
        "fill_radius_m": geom.fill_radius_m,
        "fill_z_lo_m": geom.fill_z_m[0],
        "fill_z_hi_m": geom.fill_z_m[1],
        "strike_z_m": geom.strike_z_m,
        "spill_below_z_m": geom.spill_below_z_m,
        "spill_outside_r_m": geom.spill_outside_r_m,
        "moving_mesh": geom.moving_mesh,
        "motion_velocity": geom.motion_velocity_mps,
        "motion_travel_m": geom.motion_travel_m,
        "outlet_z_m": geom.outlet_z_m,
        "top_radius_m": geom.top_radius_m,
        "fill_time_s": fill_steps * dt,
        "fill_time_setting_s": settings.fill_time_s,
        "duration_s": settings.duration_s,
        "dump_interval_s": settings.dump_interval_s,
        "fill_steps": fill_steps,
        "motion_end_step": fill_steps + motion_steps,
        "motion_stops": motion_steps < run_steps,
        "end_step": fill_steps + run_steps,
        "dump_every": max(1, int(round(settings.dump_interval_s / dt))),
        "thermo_every": max(1, int(round(1.0 / THERMO_PER_S / dt))),
        "dump_pattern": "dumps/particles_*.dump",
        **{k: v for k, v in mat.items() if k not in ("liner_type", "next_seed", "diameters_m")},
        "_geometry": geom,
        "_plan": plan,
        "_diameters": diameters,
    }
    return ctx


def render_bench_deck(case: Case, test: str, *, n_procs: int = 1) -> tuple[str, dict[str, TriMesh], dict[str, Any]]:
    """The deck text of a bench test, its meshes and the context used."""
    ctx = bench_context(case, test, n_procs=n_procs)
    text = environment().get_template(f"{test}.lmp.j2").render(**{k: v for k, v in ctx.items() if not k.startswith("_")})
    return text, ctx["_geometry"].meshes, ctx


# --------------------------------------------------------------------------- run
@dataclass(frozen=True)
class BenchTemplate:
    """Writes a bench run's inputs; knows nothing of how the engine is started."""

    case: Case
    test: str
    n_procs: int = 1

    def write_inputs(self, directory: Path) -> RunManifest:
        text, meshes, ctx = render_bench_deck(self.case, self.test, n_procs=self.n_procs)
        write_run_inputs(directory, self.case, BENCH_DECK, text, meshes)
        geom: BenchGeometry = ctx["_geometry"]
        manifest = RunManifest.model_validate({
            "schema": SCHEMA,
            "run_id": new_run_id(),
            "kind": "bench",
            "test": self.test,
            "case_name": self.case.name,
            "case_source": self.case.source,
            "deck": BENCH_DECK,
            "n_procs": self.n_procs,
            "timestep_s": ctx["timestep_s"],
            "rayleigh_time_s": ctx["rayleigh_time_s"],
            "timestep_fraction": ctx["timestep_fraction"],
            "n_steps": ctx["end_step"],
            "dump_every": ctx["dump_every"],
            "duration_s": ctx["end_step"] * ctx["timestep_s"],
            "motion_start_s": ctx["fill_time_s"],
            "motion_end_s": ctx["motion_end_step"] * ctx["timestep_s"],
            "fill_mass_target_kg": geom.fill_mass_kg,
            "vessel_volume_m3": geom.vessel_volume_m3,
            "particle_diameters_m": sorted(float(v) for v in ctx["_diameters"]),
            "surface_z_m": 0.0,
            "centre_xy_m": [0.0, 0.0],
            "outlet_z_m": geom.outlet_z_m,
            "outlet_radius_m": geom.outlet_radius_m,
            "top_radius_m": geom.top_radius_m,
            "surface_size_m": geom.surface_size_m,
            "parameters": {
                "material.restraint": self.case.material.restraint,
                "material.rolling_friction": self.case.material.rolling_friction,
                "dem.seed": self.case.dem.seed,
                "material.particle_friction": self.case.material.particle_friction,
                "material.restitution": self.case.material.restitution,
                "wall_friction": {n: self.case.liner(n).wall_friction for n in sorted(set(geom.liners.values()))},
            },
            "box_lo": list(ctx["box_lo"]),
            "box_hi": list(ctx["box_hi"]),
        })
        write_manifest(directory, manifest)
        return manifest


def run_bench(case: Case, test: str, out: Path, profile: EngineProfile, *, overwrite: bool = False,
              on_progress: Optional[Callable[[Progress], None]] = None) -> RunManifest:
    """Write a bench test's inputs beside ``out``, run the engine, swap the run in on success;
    fail in one line keeping the logs (:func:`chutecli.dem.engine.run_folder`)."""
    render_bench_deck(case, test, n_procs=profile.n_procs)  # a bad case fails before the folder is touched
    with run_folder(out, overwrite=overwrite) as directory:
        manifest = BenchTemplate(case, test, profile.n_procs).write_inputs(directory)
        manifest = run_and_record(profile, directory, manifest, "bench run", on_progress)
    return manifest
