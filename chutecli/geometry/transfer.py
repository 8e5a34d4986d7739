"""The transfer's surfaces as triangle meshes for the DEM model.

:func:`transfer_meshes` turns a validated :class:`~chutecli.spec.model.Case` into one
:class:`~chutecli.geometry.mesh.TriMesh` per surface, named by its LIGGGHTS mesh id:

``feed_belt``
    The carrying side of the feed belt, ``dem.feed_length_m`` long along the incline,
    ending on the line where the belt leaves its straight run and wraps the pulley (the
    tangent point (−R_b sin β, R_b cos β)).  Flat, or troughed: a centre roll of
    ``centre_roll_fraction`` · W and two wings at ``trough_angle_deg`` (the belt's width
    W is measured along its surface).  Normals towards the burden.
``pulley``
    The belt circle (radius R_b = D/2 + belt thickness) as a full facetted cylinder of
    the belt's width, one vertex on the tangent point; normals outward.
``hood`` / ``hood_sides``
    The hood arc θ_start → θ_end (point = c + R(cos θ, sin θ)) across its width in
    ``LINER_LANES`` lanes (two triangles per facet angle and lane), normals
    towards the centre (facing the stream on the concave side); two side walls at
    y = ±W/2, each the annular sector between R − h and R (h = ``dem.side_wall_height_m``),
    normals towards y = 0.  ``exit_straight_m`` adds the tangent straight to both.
``spoon`` / ``spoon_sides``
    Likewise for the spoon (point = c − R(cos θ, sin θ), flow towards increasing θ).  A
    ``converging`` section narrows the strip linearly in θ from ``from_theta_deg`` to the
    exit, and its side walls follow y = ±B(θ)/2; a vertex is placed at ``from_theta_deg``.
``receiving_belt``
    A flat strip at ``surface_z_m``, inclined by ``inclination_deg`` (rising along +x)
    about the y axis through the point below the spoon's exit (else the hood's exit),
    from 0.3 m upstream of that exit (else 0.2 m past the pulley centre) for
    ``receiving_length_m`` + 0.3 m along the belt, as wide as the widest of the belt and
    the chutes (or ``receiving_conveyor.belt_width_m``); normals up.
``skirts``
    With ``receiving_conveyor.skirts``: two vertical boards at y = ±spacing/2 along the
    belt, ``gap_m`` to ``gap_m + height_m`` above its surface (measured along its normal),
    over the skirts' x range clipped to the modelled belt; normals towards the centre line.

Arcs are facetted with vertices on the true circle and equal facet angles, as many as
:func:`~chutecli.geometry.mesh.facets_for_arc` asks for the chord tolerance
``dem.chord_tolerance`` × particle diameter (``dem.particle_diameter_m``, else the
material's mean diameter) and ``dem.max_facet_deg``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from chutecli.geometry.mesh import (
    TriMesh,
    extrude_xz,
    facets_for_arc,
    merge,
    orient_facets,
    ruled_strip,
    sector_wall,
)
from chutecli.physics.chute_flow import arc_point, converging_width, flow_direction
from chutecli.spec.model import Case, Hood, Spoon

__all__ = [
    "MESH_NAME",
    "LINER_LANES",
    "RECEIVING_UPSTREAM_M",
    "RECEIVING_PULLEY_OFFSET_M",
    "chord_tolerance_m",
    "mesh_provenance",
    "dem_particle_diameter_m",
    "arc_thetas",
    "transfer_meshes",
    "receiving_belt_width_m",
    "domain_bounds",
]

#: LIGGGHTS mesh ids are built from the names: lower-case letters and underscores.
MESH_NAME = re.compile(r"^[a-z_]+$")
#: Hood and spoon strips are split into this many lanes across their width, so that the
#: DEM liner maps (chutecli.analysis.liners) resolve where across the chute the load falls.
LINER_LANES = 6
#: The receiving belt starts this far upstream of the last chute's exit [m] ...
RECEIVING_UPSTREAM_M = 0.3
#: ... or, without hood and spoon, this far downstream of the pulley centre [m].
RECEIVING_PULLEY_OFFSET_M = 0.2


def dem_particle_diameter_m(case: Case) -> float:
    """Diameter of the simulated particles [m]: the DEM override, else the material's mean."""
    d = case.dem.particle_diameter_m
    return float(d if d is not None else case.material.mean_diameter_m)


def chord_tolerance_m(case: Case) -> float:
    """Largest gap allowed between a facetted arc and the true arc [m]."""
    return case.dem.chord_tolerance * dem_particle_diameter_m(case)


def arc_thetas(arc: Hood | Spoon, tolerance_m: float, max_facet_deg: float) -> NDArray[np.float64]:
    """Facet-edge angles θ [deg] of an arc in flow order, endpoints included.

    A converging spoon gets a vertex at ``from_theta_deg`` so that the taper's kink
    is on an edge; each part is divided evenly.
    """
    breaks = [arc.theta_start_deg]
    conv = getattr(arc, "converging", None)
    if conv is not None and conv.from_theta_deg != arc.theta_start_deg:
        breaks.append(conv.from_theta_deg)
    breaks.append(arc.theta_end_deg)
    parts = []
    for a, b in zip(breaks[:-1], breaks[1:]):
        n = facets_for_arc(arc.radius_m, b - a, tolerance_m, max_facet_deg)
        parts.append(np.linspace(a, b, n + 1) if not parts else np.linspace(a, b, n + 1)[1:])
    return np.concatenate(parts)


def _inward(centre_xz: tuple[float, float]):
    """Per-facet direction from the centroid to the arc's centre (in the x-z plane)."""
    cx, cz = centre_xz

    def wanted(centroids: NDArray[np.float64]) -> NDArray[np.float64]:
        w = np.zeros_like(centroids)
        w[:, 0] = cx - centroids[:, 0]
        w[:, 2] = cz - centroids[:, 2]
        return w

    return wanted


def _arc_meshes(kind: str, arc: Hood | Spoon, case: Case) -> tuple[TriMesh, TriMesh, NDArray[np.float64]]:
    """The strip and side walls of a hood or spoon, and its exit point (x, z)."""
    h = case.dem.side_wall_height_m
    if h >= arc.radius_m:
        raise ValueError(
            f"dem.side_wall_height_m ({h:g} m) must be below the {kind}'s radius ({arc.radius_m:g} m)"
        )
    theta = arc_thetas(arc, chord_tolerance_m(case), case.dem.max_facet_deg)
    outer = arc_point(kind, arc.centre_m, arc.radius_m, theta)
    inner = arc_point(kind, arc.centre_m, arc.radius_m - h, theta)
    conv = getattr(arc, "converging", None)
    if conv is not None:
        width = np.asarray(
            converging_width(theta, arc.width_m, conv.from_theta_deg, conv.exit_width_m, arc.theta_end_deg)
        )
    else:
        width = np.full(theta.shape, arc.width_m)
    if arc.exit_straight_m > 0:
        t = flow_direction(arc.theta_end_deg) * arc.exit_straight_m
        outer = np.vstack([outer, outer[-1] + t])
        inner = np.vstack([inner, inner[-1] + t])
        width = np.append(width, width[-1])
    half = width / 2
    strip = orient_facets(extrude_xz(kind, outer, half, lanes=LINER_LANES), _inward(arc.centre_m))
    walls = []
    for side in (1.0, -1.0):
        wall = sector_wall(f"{kind}_sides", outer, inner, side * half)
        walls.append(orient_facets(wall, (0.0, -side, 0.0)))
    return strip, merge(f"{kind}_sides", walls), outer[-1]


def _feed_belt(case: Case) -> TriMesh:
    fc = case.feed_conveyor
    beta = math.radians(fc.inclination_deg)
    rb = fc.belt_radius_m
    along = np.array([math.cos(beta), 0.0, math.sin(beta)])
    up = np.array([-math.sin(beta), 0.0, math.cos(beta)])
    across = np.array([0.0, 1.0, 0.0])
    tangent = rb * up  # (−R_b sin β, 0, R_b cos β)
    w = fc.belt_width_m
    lam = math.radians(fc.trough_angle_deg)
    if fc.trough_angle_deg > 0 and fc.centre_roll_fraction < 1:
        y1 = fc.centre_roll_fraction * w / 2
        wing = (1 - fc.centre_roll_fraction) * w / 2
        y2, z2 = y1 + wing * math.cos(lam), wing * math.sin(lam)
        section = [(-y2, z2), (-y1, 0.0), (y1, 0.0), (y2, z2)]
    else:
        section = [(-w / 2, 0.0), (w / 2, 0.0)]
    sec = np.array([y * across + z * up for y, z in section])
    end = tangent + sec
    start = end - case.dem.feed_length_m * along
    return orient_facets(ruled_strip("feed_belt", start, end), up)


def _pulley(case: Case) -> TriMesh:
    fc = case.feed_conveyor
    rb = fc.belt_radius_m
    n = facets_for_arc(rb, 360.0, chord_tolerance_m(case), case.dem.max_facet_deg)
    phi0 = math.radians(90.0 + fc.inclination_deg)  # the tangent point is a vertex
    phi = phi0 + 2 * math.pi * np.arange(n) / n
    ring = np.column_stack([rb * np.cos(phi), rb * np.sin(phi)])
    ring = np.vstack([ring, ring[:1]])  # close on the very same vertex
    mesh = extrude_xz("pulley", ring, fc.belt_width_m / 2)

    def outward(c: NDArray[np.float64]) -> NDArray[np.float64]:
        return c * np.array([1.0, 0.0, 1.0])

    return orient_facets(mesh, outward)


@dataclass(frozen=True)
class BeltLine:
    """The receiving belt's centre line in the x-z plane: s along it from ``pivot`` (the point
    below the last chute's exit) in the direction of travel ``along``; the model's belt runs
    from ``s_start_m`` to ``s_end_m``."""

    pivot: NDArray[np.float64]
    along: NDArray[np.float64]
    s_start_m: float
    s_end_m: float

    def point(self, s_m: float) -> NDArray[np.float64]:
        return self.pivot + s_m * self.along

    def s_at_x(self, x_m: float) -> float:
        return (x_m - float(self.pivot[0])) / float(self.along[0])


def _belt_line(case: Case, exits: dict[str, NDArray[np.float64]], upstream_x_m: float,
               free_stream_reach_m: float | None) -> BeltLine:
    """The receiving belt runs under the whole transfer, from ``upstream_x_m`` to
    ``receiving_length_m`` past where the stream leaves the last surface, so that
    material spilt past the spoon lands on it as it would on the rig."""
    rc = case.receiving_conveyor
    assert rc is not None
    if "spoon" in exits:
        x_pivot = float(exits["spoon"][0])
    elif "hood" in exits:
        x_pivot = float(exits["hood"][0])
    else:
        # No chute: the belt must reach past where the free stream lands.
        if free_stream_reach_m is None:
            raise ValueError("a transfer without hood or spoon needs free_stream_reach_m to size its receiving belt")
        x_pivot = max(RECEIVING_PULLEY_OFFSET_M, free_stream_reach_m)
    x_start = min(x_pivot, upstream_x_m)
    alpha = math.radians(rc.inclination_deg)
    d = np.array([math.cos(alpha), math.sin(alpha)])
    return BeltLine(np.array([x_pivot, rc.surface_z_m]), d, (x_start - x_pivot) / math.cos(alpha),
                    case.dem.receiving_length_m)


def _receiving_belt(case: Case, line: BeltLine) -> TriMesh:
    mesh = extrude_xz("receiving_belt", np.array([line.point(line.s_start_m), line.point(line.s_end_m)]),
                      receiving_belt_width_m(case) / 2)
    return orient_facets(mesh, (0.0, 0.0, 1.0))


def _skirts(case: Case, line: BeltLine) -> TriMesh | None:
    """Two vertical boards at y = ±spacing/2, from ``gap_m`` to ``gap_m + height_m`` above the belt,
    along it over the skirts' x range clipped to the modelled belt; normals towards the centre line.
    None when the skirts lie wholly off the modelled belt."""
    rc = case.receiving_conveyor
    extent = case.skirts_x_m()
    if rc is None or rc.skirts is None or extent is None:
        return None
    sk = rc.skirts
    s0 = max(line.s_at_x(extent[0]), line.s_start_m)
    s1 = min(line.s_at_x(extent[1]), line.s_end_m)
    if not s1 > s0:
        return None
    normal = np.array([-line.along[1], line.along[0]])
    lo, hi = sk.gap_m * normal, (sk.gap_m + sk.height_m) * normal
    a, b = line.point(s0), line.point(s1)
    # a board is the quadrilateral (a+lo, b+lo, b+hi, a+hi) in x-z, standing at y = ±spacing/2
    outline = np.array([a + lo, b + lo, b + hi, a + hi])
    boards = []
    for side in (1.0, -1.0):
        pts = np.column_stack([outline[:, 0], np.full(4, side * sk.spacing_m / 2), outline[:, 1]])
        board = TriMesh("skirts", np.array([[pts[0], pts[1], pts[2]], [pts[0], pts[2], pts[3]]]))
        boards.append(orient_facets(board, (0.0, -side, 0.0)))
    return merge("skirts", boards)


def receiving_belt_width_m(case: Case) -> float:
    """Width of the receiving belt's surface in the model [m]: ``receiving_conveyor.belt_width_m``,
    else the widest of the feed belt and the chutes."""
    width = case.receiving_belt_width_m
    assert width is not None, "a case without a receiving conveyor has no receiving belt"
    return float(width)


def transfer_meshes(case: Case, *, free_stream_reach_m: float | None = None) -> dict[str, TriMesh]:
    """Every surface of the transfer's DEM model, keyed by mesh name (see the module doc).

    ``free_stream_reach_m`` is where the free stream lands on the receiving belt [m]
    (:func:`chutecli.predict.trajectory.free_stream_reach_m`); only a transfer without hood
    and spoon needs it, to make its receiving belt long enough.  It is passed in, not computed,
    so that geometry stays below the prediction layer.

    Raises
    ------
    ValueError
        If a side wall is at least as high as its arc's radius, or ``free_stream_reach_m`` is
        missing where it is needed.
    """
    meshes: dict[str, TriMesh] = {"feed_belt": _feed_belt(case), "pulley": _pulley(case)}
    exits: dict[str, NDArray[np.float64]] = {}
    for kind in ("hood", "spoon"):
        arc = getattr(case, kind)
        if arc is None:
            continue
        strip, sides, exit_xz = _arc_meshes(kind, arc, case)
        meshes[kind] = strip
        meshes[f"{kind}_sides"] = sides
        exits[kind] = exit_xz
    if case.receiving_conveyor is not None:
        chute_x = [m.bounds[0][0] for k, m in meshes.items() if k not in ("feed_belt", "pulley")]
        upstream = min(chute_x) - RECEIVING_UPSTREAM_M if chute_x else RECEIVING_PULLEY_OFFSET_M
        line = _belt_line(case, exits, upstream, free_stream_reach_m)
        meshes["receiving_belt"] = _receiving_belt(case, line)
        skirts = _skirts(case, line)
        if skirts is not None:
            meshes["skirts"] = skirts
    for name, mesh in meshes.items():
        assert MESH_NAME.match(name) and mesh.name == name, name
    return meshes


def mesh_provenance(case: Case, meshes: dict[str, TriMesh]) -> dict[str, str]:
    """Per mesh, one line saying which case keys made it: facet count, and for the arcs and
    the pulley the facet angle and the chord error (sagitta) against the limits that set them."""
    tol = chord_tolerance_m(case)
    limits = (f"limits dem.chord_tolerance x d = {1000 * tol:.3g} mm, dem.max_facet_deg = {case.dem.max_facet_deg:g}")
    out = {name: f"{len(mesh)} facets" for name, mesh in meshes.items()}
    arcs: dict[str, tuple[str, float, NDArray[np.float64]]] = {}
    fc = case.feed_conveyor
    n_pulley = facets_for_arc(fc.belt_radius_m, 360.0, tol, case.dem.max_facet_deg)
    arcs["pulley"] = ("feed_conveyor.belt_radius_m", fc.belt_radius_m, np.linspace(0.0, 360.0, n_pulley + 1))
    for kind in ("hood", "spoon"):
        arc = getattr(case, kind)
        if arc is not None:
            arcs[kind] = (f"{kind}.radius_m", arc.radius_m, arc_thetas(arc, tol, case.dem.max_facet_deg))
    for name, (key, radius, theta) in arcs.items():
        steps = np.abs(np.diff(theta))
        sagitta = radius * (1 - np.cos(np.radians(steps.max()) / 2))
        line = (f"{key} = {radius:g} m in {steps.size} facet angles of up to {steps.max():.3g} deg, "
                f"chord error {1000 * sagitta:.3g} mm ({limits})")
        for mesh_name in (name, f"{name}_sides"):
            if mesh_name in out:
                out[mesh_name] += f"; {line}"
    return out


def domain_bounds(
    meshes: dict[str, TriMesh] | list[TriMesh], margin_m: float
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Box holding every mesh with ``margin_m`` to spare on each side: ((xlo, ylo, zlo), (xhi, yhi, zhi))."""
    if margin_m < 0 or not math.isfinite(margin_m):
        raise ValueError(f"margin_m must be >= 0, got {margin_m!r}")
    ms = list(meshes.values()) if isinstance(meshes, dict) else list(meshes)
    if not ms:
        raise ValueError("no meshes")
    lo = np.min([m.bounds[0] for m in ms], axis=0) - margin_m
    hi = np.max([m.bounds[1] for m in ms], axis=0) + margin_m
    return tuple(float(v) for v in lo), tuple(float(v) for v in hi)  # type: ignore[return-value]
