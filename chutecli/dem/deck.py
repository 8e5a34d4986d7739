"""Render the LIGGGHTS deck of a case from the Jinja templates.

The Jinja environment is set up as signac-flow does: ``trim_blocks``,
``lstrip_blocks`` and ``StrictUndefined`` (an undefined variable is an error, not a
blank), a base deck with blocks (``templates/base.lmp.j2``) and a child per kind of
run (``templates/transfer.lmp.j2``), and a few small filters tested on their own.

:func:`deck_context` is where every number of the deck is decided, with the case key
that set it; the templates only lay them out.

How ``material.restraint`` enters (the paper's "% restrain": the share of particles
that must slide rather than roll): the stream is inserted as two populations of the
same size distribution.  A share ``restraint`` of it (the *restrained* type) carries
a rolling-friction coefficient equal to the sliding friction of each contact, so a
restrained sphere's rolling resistance torque (μ_r R F_n) matches the largest torque
friction can apply (μ R F_n): it slides where it could otherwise roll.  The rest
(the *free* type) has μ_r = 0 and rolls freely.  This is a reconstruction of the
meaning of Chute Maven's parameter from its definition in the paper; LIGGGHTS'
``epsd2`` model (elastic-plastic spring-dashpot, no viscous damping) applies μ_r.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from chutecli import __version__
from chutecli.constants import G
from chutecli.dem.coarse_graining import cohesion_energy_density, parcel_diameters, rolling_friction
from chutecli.dem.timestep import MAX_RAYLEIGH_FRACTION, plan_timestep
from chutecli.errors import CaseError
from chutecli.geometry.mesh import TriMesh
from chutecli.geometry.transfer import domain_bounds, mesh_provenance, transfer_meshes
from chutecli.predict.trajectory import burden, free_stream_reach_m, material_terminal_velocity
from chutecli.spec.model import Case

#: Neighbour skin as a share of the largest particle radius.
SKIN_RADII = 0.8
#: Neighbour bin size in largest particle diameters (LIGGGHTS' default of half the
#: cut-off made a transfer run several times slower; see methods.md).
BIN_DIAMETERS = 2.0
#: Margin of the simulation box around the geometry [m].
BOX_MARGIN_M = 0.05
#: Where the insertion face sits: this far downstream of the feed belt's start [m].
INSERT_OFFSET_M = 0.1
#: Per-particle columns of the transfer dumps: what the reduction (id, x, y, z, vx, vz,
#: mass) and the particles' VTK export (vy, radius) read.
DUMP_COLUMNS = ("id", "x", "y", "z", "vx", "vy", "vz", "radius", "mass")
#: ``dem.insertion: drop``: the insertion face's lowest point above the belt [m] (the
#: stream falls ~0.1 m onto the belt, landing at ~1.4 m/s across it).
DROP_HEIGHT_M = 0.1
#: Thermo lines per simulated second (the progress bar reads them).
THERMO_PER_S = 100
#: Chute surfaces whose stress and Finnie wear LIGGGHTS tracks (``fix mesh/surface/stress``)
#: and dumps (``dump mesh/vtk``): the liners, not the belts.
LINER_MESHES = ("hood", "hood_sides", "spoon", "spoon_sides")
#: Liner dumps per particle dump: the per-facet stress LIGGGHTS dumps is the
#: instantaneous one of that step, so the time average needs more samples than the
#: particle tables; a liner dump is a few hundred facets, cheap beside a particle dump.
LINER_DUMPS_PER_DUMP = 2
#: The Finnie constant given to the engine (every type pair): the wear it integrates is
#: then per unit constant, and :mod:`chutecli.analysis.liners` scales it by a stated
#: liner wear constant afterwards (wear is linear in k), so no wear constant reaches the deck.
ENGINE_FINNIE_K = 1.0
#: Liner dumps are ``<prefix><mesh>_<step>.vtk`` in the run folder; forces on each liner
#: mesh per liner dump are in :data:`LINER_FORCE_FILE`.
LINER_DUMP_PREFIX = "dumps/liners_"
LINER_FORCE_FILE = "dumps/liner_forces.txt"
#: Particle-wall contacts (``compute wall/gran/local``: mesh index, facet and particle ids, the
#: particle's velocity, the contact force) for the impact-rate and residence maps
#: (chutecli.analysis.liner_contacts), sampled :data:`CONTACT_SAMPLES_PER_IMPACT` times within
#: the shortest expected impact (the Hertz time at the fastest speed) over the last
#: :data:`IMPACT_WINDOW_S` of the run (every few steps, the dump is large).  LIGGGHTS allows one
#: mesh wall fix, so the dump holds the belts' contacts too; the reduction keeps the liners'.
LINER_CONTACT_FILE = "dumps/liner_contacts.txt"
CONTACT_SAMPLES_PER_IMPACT = 2
#: Simulated time of the contact dump at the end of the run [s], at most a quarter of the run.
IMPACT_WINDOW_S = 0.2


def impact_window_s(duration_s: float) -> float:
    """Simulated time [s] the contact dump covers at the end of a run of ``duration_s``."""
    return min(IMPACT_WINDOW_S, 0.25 * duration_s)


#: Columns of the contact dump, in the order the deck asks for them.
CONTACT_COLUMNS = ("mesh", "facet", "particle", "vx", "vy", "vz", "fx", "fy", "fz")

# --------------------------------------------------------------------------- filters
# One rule for everything written into a deck.  A value reaches the text either
# through one of the filters below, which return :class:`DeckText` (a number as
# LIGGGHTS reads it, a contact table, comment text with everything LIGGGHTS would
# act on removed), or as plain text, which :func:`deck_value` (the environment's
# ``finalize``) lets through only when it is words of identifier characters: no line
# break, ``&`` (line continuation), ``$`` (variable expansion), ``#``, quote or ``;``
# can start, continue or change a command.  The loader refuses such names in a case
# first (liner names are identifiers); this is the second line, at render time.

#: Plain text allowed in a deck: names, numbers, paths and keywords separated by spaces.
DECK_WORDS = re.compile(r"[A-Za-z0-9_.+\-/* ]*")
#: Removed from comment text: line breaks and what LIGGGHTS expands or joins even in a comment.
_COMMENT_UNSAFE = re.compile(r"[$&\"'\\]")


class DeckText(str):
    """Text made deck-safe by one of the deck's filters."""


def fmt(value: Any) -> DeckText:
    """A number as LIGGGHTS reads it: 9 significant digits, no trailing noise."""
    if isinstance(value, (bool, np.bool_)):
        raise TypeError("booleans have no LIGGGHTS number form")
    if isinstance(value, (int, np.integer)):
        return DeckText(int(value))
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"cannot write {v!r} into a deck")
    return DeckText(f"{v:.9g}")


def lmp_matrix(matrix) -> DeckText:
    """A square per-type-pair table as continued deck lines, one row per line."""
    rows = [" ".join(fmt(v) for v in row) for row in np.asarray(matrix, dtype=float)]
    return DeckText(" &\n".join("    " + r for r in rows))


def lmp_comment(text: Any) -> DeckText:
    """Text safe inside a deck comment: one line, no ``$``, ``&``, quotes or backslashes."""
    printable = "".join(ch if ch.isprintable() else " " for ch in str(text))
    return DeckText(" ".join(_COMMENT_UNSAFE.sub("", printable).split()))


def deck_value(value: Any) -> str:
    """The environment's ``finalize``: what a ``{{ ... }}`` may put into a deck.

    Raises
    ------
    ValueError
        For plain text that is not deck words (see :data:`DECK_WORDS`): a name that
        got past the loader must not reach the engine.
    """
    if isinstance(value, DeckText):
        return value
    if type(value) is jinja2.Undefined:  # noqa: E721 - an ``x if cond`` without else; StrictUndefined still raises
        return ""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        return fmt(value)
    text = str(value)
    if not DECK_WORDS.fullmatch(text):
        raise ValueError(f"refusing to write {text!r} into a LIGGGHTS deck: expected names, numbers and paths "
                         "(letters, digits, _ . + - / * and spaces)")
    return text


@functools.lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    loader = jinja2.FileSystemLoader(str(resources.files("chutecli.templates")))
    env = jinja2.Environment(
        loader=loader,
        trim_blocks=True,
        lstrip_blocks=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        autoescape=False,  # a LIGGGHTS deck, not HTML: deck_value is its escaping
        finalize=deck_value,
    )
    env.filters.update(fmt=fmt, lmp_matrix=lmp_matrix, lmp_comment=lmp_comment)
    return env


# --------------------------------------------------------------------------- context
@dataclass(frozen=True)
class MeshEntry:
    id: str
    file: str
    type: int
    motion: str
    comment: str
    #: Tracked by ``fix mesh/surface/stress`` with Finnie wear, dumped by ``dump mesh/vtk``.
    stressed: bool = False


def _processors(n: int, lo, hi, d_max: float) -> tuple[int, int, int]:
    """Domain split: across the belt width first (it cut runtime 1.84x on 2 cores,
    along the flow only 1.3-1.6x), along x once slabs would be under 10 diameters."""
    width = hi[1] - lo[1]
    ny = max(1, min(n, int(width // (10 * d_max))))
    while n % ny:
        ny -= 1
    return (n // ny, ny, 1)


def _rect(name: str, corner, u, v) -> TriMesh:
    """A rectangle corner, corner+u, corner+u+v, corner+v as two triangles."""
    c = np.asarray(corner, float)
    u, v = np.asarray(u, float), np.asarray(v, float)
    return TriMesh(name, np.array([[c, c + u, c + u + v], [c, c + u + v, c + v]]))


def auxiliary_meshes(case: Case, meshes: dict[str, TriMesh]) -> dict[str, TriMesh]:
    """The insertion face on the feed belt and the sink past the receiving belt."""
    fc = case.feed_conveyor
    beta = math.radians(fc.inclination_deg)
    travel = np.array([math.cos(beta), 0.0, math.sin(beta)])
    normal = np.array([-math.sin(beta), 0.0, math.cos(beta)])
    tangent = fc.belt_radius_m * normal
    b = burden(case)
    d = simulated_diameters(case).max()
    start = tangent - (case.dem.feed_length_m - INSERT_OFFSET_M) * travel
    half = 0.5 * min(b.width_m + 2 * d, fc.belt_width_m - d)
    h0, h1 = 0.5 * d, max(1.5 * b.height_m, 3 * d)
    if case.dem.insertion == "drop":
        h0, h1 = h0 + DROP_HEIGHT_M, h1 + DROP_HEIGHT_M
    face = _rect("insert_face", start + h0 * normal - half * np.array([0, 1, 0]), [0, 2 * half, 0], (h1 - h0) * normal)
    lo, hi = domain_bounds(meshes, 0.0)
    x_sink = hi[0] - 0.02
    sink = _rect("sink", [x_sink, lo[1], lo[2] - 0.01], [0, hi[1] - lo[1], 0], [0, 0, hi[2] - lo[2] + 0.02])
    return {"insert_face": face, "sink": sink}


def simulated_diameters(case: Case) -> np.ndarray:
    """Diameters of the simulated spheres [m]: the particles' times ``dem.coarse_graining``."""
    return parcel_diameters(_diameters(case), case.dem.coarse_graining)


def _diameters(case: Case) -> np.ndarray:
    """Diameters of the particles the simulation stands for [m] (before coarse-graining)."""
    if case.dem.particle_diameter_m is not None:
        return np.array([case.dem.particle_diameter_m])
    m = case.material
    if m.size_distribution is None:
        return np.array([m.particle_diameter_m])
    return np.array([f.diameter_m for f in m.size_distribution])


def _size_fractions(case: Case) -> np.ndarray:
    m = case.material
    if case.dem.particle_diameter_m is not None or m.size_distribution is None:
        return np.array([1.0])
    f = np.array([s.mass_fraction for s in m.size_distribution])
    return f / f.sum()


def deck_context(case: Case, meshes: dict[str, TriMesh], *, n_procs: int = 1) -> dict[str, Any]:
    """Every value the deck needs, from the case (and its meshes)."""
    m, fc, dem = case.material, case.feed_conveyor, case.dem
    src = case.source or "<case>"
    liners_used = []
    for section in ("feed_conveyor", "hood", "spoon", "receiving_conveyor"):
        obj = getattr(case, section)
        if obj is not None and obj.liner not in liners_used:
            liners_used.append(obj.liner)
    skirts = case.receiving_conveyor.skirts if case.receiving_conveyor is not None else None
    if skirts is not None and skirts.liner not in liners_used:
        liners_used.append(skirts.liner)
    mat = material_context(case, liners_used)
    liner_type, diameters = mat["liner_type"], mat["diameters_m"]

    aux = auxiliary_meshes(case, meshes)
    lo, hi = domain_bounds({**meshes, **aux}, BOX_MARGIN_M)
    r_min, r_max = diameters.min() / 2, diameters.max() / 2
    skin = SKIN_RADII * r_max
    drop = hi[2] - lo[2]
    v_max = math.sqrt(fc.belt_speed_mps**2 + 2 * G * drop)
    plan = plan_timestep(r_min, m.particle_density_kgm3, m.youngs_modulus_pa, m.poisson_ratio,
                         dem.timestep_fraction, v_max, skin)
    if not plan.stable:
        raise CaseError(src, "dem.timestep_fraction", "unstable time step: " + "; ".join(plan.problems))
    dt = plan.timestep_s

    beta = math.radians(fc.inclination_deg)
    # Belt slip: the burden moves at slip x belt speed. The burden cannot tell a slipping
    # belt from a slower one, so the feed belt, the pulley and the insertion all move
    # at that speed (slowing the pulley alone does nothing at high speed: the stream
    # leaves at the tangent point before the pulley can hold it back).
    slip = dem.belt_slip_factor
    vb = slip * fc.belt_speed_mps
    slip_note = f" x dem.belt_slip_factor = {slip:g}" if slip != 1.0 else ""
    mesh_entries = []
    provenance = mesh_provenance(case, meshes)
    for name in meshes:
        if name == "feed_belt":
            motion = f"surface_vel {fmt(vb * math.cos(beta))} 0.0 {fmt(vb * math.sin(beta))}"
            comment = f"feed_conveyor.belt_speed_mps = {fc.belt_speed_mps:g}{slip_note} along the {fc.inclination_deg:g} deg incline"
            liner = fc.liner
        elif name == "pulley":
            omega = vb / fc.belt_radius_m
            motion = f"surface_ang_vel origin 0.0 0.0 0.0 axis 0.0 1.0 0.0 omega {fmt(omega)}"
            comment = f"head pulley turning at belt speed x dem.belt_slip_factor = {slip:g}"
            liner = fc.liner
        elif name == "receiving_belt":
            rc = case.receiving_conveyor
            inc = math.radians(rc.inclination_deg)
            motion = f"surface_vel {fmt(rc.belt_speed_mps * math.cos(inc))} 0.0 {fmt(rc.belt_speed_mps * math.sin(inc))}"
            comment = f"receiving_conveyor.belt_speed_mps = {rc.belt_speed_mps:g}"
            liner = rc.liner
        elif name == "skirts":
            sk = case.receiving_conveyor.skirts
            liner, motion = sk.liner, ""
            comment = (f"receiving_conveyor.skirts: boards {sk.spacing_m:g} m apart, {sk.height_m:g} m high, "
                       f"{sk.gap_m:g} m above the belt, liner {liner}")
        else:
            section = name.split("_")[0]
            liner = getattr(case, section).liner
            motion = ""
            comment = f"{section}, liner {liner} (wall friction {case.liner(liner).wall_friction:g})"
        mesh_entries.append(MeshEntry(name, f"meshes/{name}.stl", liner_type[liner], motion,
                                      f"{comment}; {provenance[name]}", stressed=dem.liner_maps and name in LINER_MESHES))

    n_steps = int(round(dem.duration_s / dt))
    dump_every = max(1, int(round(dem.dump_interval_s / dt)))
    thermo_every = max(1, int(round(1.0 / THERMO_PER_S / dt)))
    liner_dump_every = max(1, dump_every // LINER_DUMPS_PER_DUMP)
    impact_every = max(1, int(plan.steps_per_collision // CONTACT_SAMPLES_PER_IMPACT))
    contact_window_s = impact_window_s(dem.duration_s)
    impact_from_step = max(2, n_steps - int(round(contact_window_s / dt)))
    mass_flow = fc.mass_flow_kgs
    return {
        "version": __version__,
        "case_name": case.name,
        "case_file": Path(src).name,
        "processors": _processors(n_procs, lo, hi, 2 * r_max),
        "box_lo": lo,
        "box_hi": hi,
        **{k: mat[k] for k in ("n_types", "types", "contact_model", "friction", "restitution", "rolling_model", "rolling_friction",
                               "restraint", "rolling_friction_key", "free_type", "restrained_type", "cohesion", "cohesion_matrix",
                               "templates", "distribution_seed", "coarse_graining", "physical_diameters_m")},
        "skin_m": skin,
        "bin_size_m": BIN_DIAMETERS * 2 * r_max,
        "timestep_s": dt,
        "timestep_fraction": dem.timestep_fraction,
        "rayleigh_time_s": plan.rayleigh_time_s,
        "max_rayleigh_fraction": MAX_RAYLEIGH_FRACTION,
        "g": G,
        "meshes": mesh_entries,
        "wall_type_any": liner_type[fc.liner],
        "sink_file": "meshes/sink.stl",
        "insert_file": "meshes/insert_face.stl",
        "insert_seed": _next_prime_seed(mat["distribution_seed"]),
        "feed_rate_tph": fc.feed_rate_tph,
        "mass_flow_kgs": mass_flow,
        "insert_velocity": (vb * math.cos(beta), 0.0, vb * math.sin(beta)),
        "extrude_length_m": max(3 * 2 * r_max, 0.03),
        "air_drag": dem.air_drag,
        "terminal_velocity_mps": material_terminal_velocity(case),
        "thermo_every": thermo_every,
        "dump_every": dump_every,
        # binary (LIGGGHTS writes binary for a .bin name): no formatting in the engine,
        # np.frombuffer in the reader; only the columns the analysis and the VTK export read
        "dump_pattern": "dumps/particles_*.bin",
        "dump_columns": DUMP_COLUMNS,
        "liner_meshes": [e.id for e in mesh_entries if e.stressed],
        "wall_meshes": [e.id for e in mesh_entries if not e.stressed],
        "impact_every": impact_every,
        "impact_from_step": impact_from_step,
        "impact_window_s": contact_window_s,
        "contact_file": LINER_CONTACT_FILE,
        "liner_dump_every": liner_dump_every,
        "liner_dump_prefix": LINER_DUMP_PREFIX,
        "liner_force_file": LINER_FORCE_FILE,
        "finnie_matrix": np.full((mat["n_types"], mat["n_types"]), ENGINE_FINNIE_K),
        "n_steps": n_steps,
        "duration_s": dem.duration_s,
        "dump_interval_s": dem.dump_interval_s,
        "_aux_meshes": aux,
        "_plan": plan,
    }


def _next_prime_seed(n: int) -> int:
    """LIGGGHTS wants prime seeds above 10000: the next prime after n."""
    k = max(int(n) + 1, 10007)
    while any(k % p == 0 for p in range(2, int(k**0.5) + 1)):
        k += 1
    return k


def render_deck(case: Case, *, n_procs: int = 1) -> tuple[str, dict[str, TriMesh], dict[str, Any]]:
    """The deck text, all meshes (geometry, insertion face, sink) and the context used."""
    meshes = transfer_meshes(case, free_stream_reach_m=free_stream_reach_m(case))
    ctx = deck_context(case, meshes, n_procs=n_procs)
    text = environment().get_template("transfer.lmp.j2").render(**{k: v for k, v in ctx.items() if not k.startswith("_")})
    return text, {**meshes, **ctx["_aux_meshes"]}, ctx


def contact_model(rolling_model: str, cohesion: bool) -> str:
    """The granular model of LIGGGHTS' ``pair_style gran`` and ``fix wall/gran``, one setting for both.

    Hertz normal force with tangential history (Mindlin's spring, Coulomb-limited), SJKR
    cohesion when there is any, and the rolling-friction model of ``dem.rolling_model``.

    >>> contact_model("epsd2", False)
    'hertz tangential history rolling_friction epsd2'
    >>> contact_model("none", True)
    'hertz tangential history cohesion sjkr'
    """
    model = "hertz tangential history"
    if cohesion:
        model += " cohesion sjkr"
    if rolling_model != "none":
        model += f" rolling_friction {rolling_model}"
    return model


def material_context(case: Case, liners: list[str]) -> dict[str, Any]:
    """The material part of a deck for any geometry: atom types, contact tables, particles.

    The rules :func:`deck_context` uses for the transfer deck too: two particle populations from ``material.restraint`` (the
    free one, or a lone one, is atom type 1), then one atom type per liner in
    ``liners`` in that order; friction, restitution, rolling friction and cohesion per
    type pair; one particle template per population and size.  Used by the bench
    decks of :mod:`chutecli.calibrate`.

    Parameters
    ----------
    case : the case (material, liners, dem settings)
    liners : liner names (keys of ``case.liners``) that the geometry's meshes use

    Returns
    -------
    dict with ``types``, ``n_types``, ``liner_type`` (name -> atom type), ``friction``,
    ``restitution``, ``rolling_friction``, ``cohesion``, ``cohesion_matrix``,
    ``free_type``, ``restrained_type``, ``templates``, ``distribution_seed``,
    ``next_seed`` (for further prime seeds), ``diameters_m``.
    """
    m, dem = case.material, case.dem
    liner_type = {name: 3 + i for i, name in enumerate(liners)}
    n_types = 2 + len(liners)
    continuous = m.rolling_friction is not None  # one population, one mu_r on every contact
    restraint = 0.0 if continuous else m.restraint
    shares = {"free": 1 - restraint, "restrained": restraint}
    order = sorted(shares, key=lambda name: (shares[name] <= 0, name != "free"))
    ptype = {name: i + 1 for i, name in enumerate(order)}
    restrained_type = ptype["restrained"]
    def type_name(name: str) -> str:
        if continuous:
            return "particles" if name == "free" else "restrained particles (unused: material.rolling_friction)"
        return f"{name}{'-rolling' if name == 'free' else ''} particles"

    types = [
        {"id": ptype[name], "name": type_name(name),
         "youngs_modulus_pa": m.youngs_modulus_pa, "poisson_ratio": m.poisson_ratio}
        for name in order
    ] + [
        {"id": liner_type[n], "name": f"liner {n}", "youngs_modulus_pa": m.youngs_modulus_pa, "poisson_ratio": m.poisson_ratio}
        for n in liners
    ]
    friction = np.zeros((n_types, n_types))
    restitution = np.full((n_types, n_types), m.restitution)
    friction[:2, :2] = m.particle_friction
    for name, t in liner_type.items():
        liner = case.liner(name)
        friction[:2, t - 1] = friction[t - 1, :2] = liner.wall_friction
        if liner.restitution is not None:
            restitution[:2, t - 1] = restitution[t - 1, :2] = liner.restitution
    k = dem.coarse_graining
    if continuous:
        rolling = np.full((n_types, n_types), float(m.rolling_friction))
    else:
        rolling = np.zeros((n_types, n_types))
        rolling[restrained_type - 1, :] = friction[restrained_type - 1, :]
        rolling[:, restrained_type - 1] = friction[:, restrained_type - 1]
    rolling = np.vectorize(lambda mu_r: rolling_friction(mu_r, k))(rolling)
    cohesion = np.zeros((n_types, n_types))
    cohesion[:2, :] = cohesion[:, :2] = cohesion_energy_density(dem.cohesion_energy_density_jm3, k)

    diameters = simulated_diameters(case)
    fractions = _size_fractions(case)
    templates = []
    seed = dem.seed
    for name in order:
        share = shares[name]
        if share <= 0:
            continue
        for d, f in zip(diameters, fractions):
            seed = _next_prime_seed(seed)
            templates.append({
                "seed": seed, "type": ptype[name], "density_kgm3": m.particle_density_kgm3, "radius_m": d / 2,
                "fraction": share * f,
                "comment": f"{'particles' if continuous else name}, d = {1000 * d:g} mm "
                           f"({'material.rolling_friction' if continuous else 'material.restraint'}, "
                           f"{'dem.particle_diameter_m' if dem.particle_diameter_m else 'material'}"
                           f"{f' x dem.coarse_graining = {k:g}' if k != 1 else ''})",
            })
    distribution_seed = _next_prime_seed(seed)
    return {
        "types": types,
        "n_types": n_types,
        "contact_model": contact_model(dem.rolling_model, dem.cohesion_energy_density_jm3 > 0),
        "liner_type": liner_type,
        "friction": friction,
        "restitution": restitution,
        "rolling_model": dem.rolling_model,
        "rolling_friction": rolling,
        "restraint": m.restraint,
        "rolling_friction_key": m.rolling_friction,
        "free_type": ptype["free"],
        "restrained_type": restrained_type,
        "cohesion": dem.cohesion_energy_density_jm3 > 0,
        "cohesion_matrix": cohesion,
        "templates": templates,
        "distribution_seed": distribution_seed,
        "next_seed": distribution_seed,
        "diameters_m": diameters,
        "physical_diameters_m": _diameters(case),
        "coarse_graining": k,
    }
