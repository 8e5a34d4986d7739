"""Tests of chutecli.geometry.transfer: the DEM meshes of the shipped cases.

Tolerance policy (stated again where used):

* Closed forms of the *facetted* surface (a chord polygon's perimeter 2nR sin(Δ/2),
  a polygonal annulus n/2 sin(Δ)(R² − r²)) must hold to 1e-9 relative: they differ
  from the mesh only by rounding.
* Against the *true* curved surface the facetted area falls short by a factor
  sin(x)/x (x = Δ/2 for a strip, Δ for a sector).  Since sin x / x ≥ cos x, the strip's
  relative shortfall is at most 1 − cos(Δ/2) = s/R (s the sagitta), and the sector's at
  most 1 − cos Δ ≤ 4 s/R; s itself must be within the chord tolerance.
* Positions built from the case's numbers are checked to 1e-12 m (a few ulp of O(1) m).
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import quad

from chutecli.errors import CaseError
from chutecli.geometry.mesh import read_stl, read_surfaces, surface_grid, write_stl, write_surfaces
from chutecli.geometry.transfer import (
    LINER_LANES,
    MESH_NAME,
    chord_tolerance_m,
    domain_bounds,
    transfer_meshes,
)
from chutecli.physics.chute_flow import arc_point, converging_width, flow_direction
from chutecli.predict.trajectory import free_stream_reach_m
from chutecli.spec.loader import case_from_mapping, load_case


CASES = Path(__file__).resolve().parents[2] / "cases"
HOOD = CASES / "uow_hood_2mps_5tph.yaml"
SPOON = CASES / "uow_spoon_1mps.yaml"
TRAJECTORY = CASES / "uow_trajectory_5mps.yaml"
POS = 1e-12  # [m] positions from closed forms
REL = 1e-9  # facetted closed forms


def case_dict(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def edited(path: Path, **changes) -> "Case":  # noqa: F821
    """The case at ``path`` with dotted keys set (value None deletes)."""
    data = copy.deepcopy(case_dict(path))
    for dotted, value in changes.items():
        *parents, last = dotted.split("__")
        node = data
        for p in parents:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    return case_from_mapping(data)


@pytest.fixture(scope="module")
def hood_case():
    return load_case(HOOD)


@pytest.fixture(scope="module")
def hood_meshes(hood_case):
    return transfer_meshes(hood_case)


@pytest.fixture(scope="module")
def all_cases(hood_case):
    """Shipped cases plus variants: troughed belt, exit straights, inclined belts."""
    return {
        "hood": hood_case,
        "spoon": load_case(SPOON),
        "trajectory": load_case(TRAJECTORY),
        "troughed": edited(HOOD, feed_conveyor__trough_angle_deg=35),
        "straights": edited(HOOD, hood__exit_straight_m=0.1, spoon__exit_straight_m=0.2,
                            receiving_conveyor__inclination_deg=10),
        "coarse": edited(HOOD, dem__particle_diameter_m=0.02, dem__max_facet_deg=10, dem__chord_tolerance=0.1),
    }


@pytest.fixture(scope="module")
def all_meshes(all_cases):
    return {k: transfer_meshes(c) for k, c in all_cases.items()}


def xz(points):
    return np.asarray(points)[..., [0, 2]]


def strip_edges(mesh):
    """Per facet the two distinct (x, z) corners of an extruded strip's facet."""
    p = xz(mesh.triangles)
    out = []
    for tri in p:
        uniq = np.unique(np.round(tri, 12), axis=0)
        assert len(uniq) == 2, "an extruded facet has exactly two (x, z) corners"
        out.append(uniq)
    return np.array(out)


# ----------------------------------------------------------------------------
# which meshes
# ----------------------------------------------------------------------------

def test_mesh_sets_and_names(all_meshes):
    assert list(all_meshes["hood"]) == [
        "feed_belt", "pulley", "hood", "hood_sides", "spoon", "spoon_sides", "receiving_belt",
    ]
    assert list(all_meshes["spoon"]) == ["feed_belt", "pulley", "spoon", "spoon_sides", "receiving_belt"]
    assert list(all_meshes["trajectory"]) == ["feed_belt", "pulley"]
    for meshes in all_meshes.values():
        for name, m in meshes.items():
            assert MESH_NAME.match(name) and m.name == name


def test_no_duplicate_or_degenerate_facets(all_meshes):
    for case, meshes in all_meshes.items():
        for name, m in meshes.items():
            assert len(m) > 0
            assert m.duplicate_facets() == 0, (case, name)
            assert m.degenerate_facets() == 0, (case, name)


def test_paper_hood_facet_counts(hood_case, hood_meshes):
    # chord tolerance 0.05 × 4.65 mm = 0.2325 mm; with it the 1 deg cap rules every arc
    assert chord_tolerance_m(hood_case) == pytest.approx(0.05 * 0.00465, rel=1e-15)
    counts = {k: len(m) for k, m in hood_meshes.items()}
    assert counts == {
        "feed_belt": 2,
        "pulley": 2 * 360,
        "hood": 2 * 70 * LINER_LANES,
        "hood_sides": 4 * 70,
        "spoon": 2 * 65 * LINER_LANES,          # 40 facets to the converging start, 25 after
        "spoon_sides": 4 * 65,
        "receiving_belt": 2,
    }


# ----------------------------------------------------------------------------
# areas against closed forms
# ----------------------------------------------------------------------------

def _arc_area_check(area, radius, span_deg, n, width, tol):
    """Facetted strip: exact chord form (1e-9); true arc: within the sagitta bound."""
    d = math.radians(span_deg) / n
    assert area == pytest.approx(n * 2 * radius * math.sin(d / 2) * width, rel=REL)
    true = radius * math.radians(span_deg) * width
    s = radius * (1 - math.cos(d / 2))
    assert s <= tol
    assert 0 < (true - area) / true <= s / radius


@pytest.mark.parametrize("which", ["hood", "coarse"])
def test_hood_strip_area(all_cases, all_meshes, which):
    case, m = all_cases[which], all_meshes[which]["hood"]
    h = case.hood
    span = h.theta_start_deg - h.theta_end_deg
    _arc_area_check(m.area, h.radius_m, span, len(m) // (2 * LINER_LANES), h.width_m, chord_tolerance_m(case))


@pytest.mark.parametrize("which", ["hood", "coarse"])
def test_hood_side_wall_area(all_cases, all_meshes, which):
    case, m = all_cases[which], all_meshes[which]["hood_sides"]
    h, hw = case.hood, case.dem.side_wall_height_m
    R, r = h.radius_m, h.radius_m - hw
    n = len(m) // 4
    span = math.radians(h.theta_start_deg - h.theta_end_deg)
    d = span / n
    assert m.area == pytest.approx(2 * n / 2 * math.sin(d) * (R**2 - r**2), rel=REL)
    true = 2 * span / 2 * (R**2 - r**2)
    s = R * (1 - math.cos(d / 2))
    assert 0 < (true - m.area) / true <= 4 * s / R


@pytest.mark.parametrize("which", ["hood", "coarse", "trajectory"])
def test_pulley_area(all_cases, all_meshes, which):
    case, m = all_cases[which], all_meshes[which]["pulley"]
    fc = case.feed_conveyor
    _arc_area_check(m.area, fc.belt_radius_m, 360.0, len(m) // 2, fc.belt_width_m, chord_tolerance_m(case))


@pytest.mark.parametrize("which", ["hood", "spoon", "coarse"])
def test_converging_spoon_strip_area(all_cases, all_meshes, which):
    # facetted: Σ chord_k (B_k + B_k+1)/2 exactly (1e-9); true ∫ B(θ) R dθ by quad
    # (1e-12 relative): the taper's kink is a vertex, so each facet's shortfall is the
    # strip's sin(x)/x and the sagitta bound applies
    case, m = all_cases[which], all_meshes[which]["spoon"]
    sp = case.spoon
    cv = sp.converging

    def width(th):
        return converging_width(th, sp.width_m, cv.from_theta_deg, cv.exit_width_m, sp.theta_end_deg)

    edges = strip_edges(m)
    # one lane's facets: the strip is LINER_LANES lanes side by side, each along the whole arc
    chords = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)[: len(m) // LINER_LANES][::2]
    th = np.sort(np.unique(np.round(np.degrees(np.arctan2(
        -(xz(m.vertices)[:, 1] - sp.centre_m[1]), -(xz(m.vertices)[:, 0] - sp.centre_m[0]))), 9)))
    assert th[0] == pytest.approx(sp.theta_start_deg, abs=1e-9)
    assert th[-1] == pytest.approx(sp.theta_end_deg, abs=1e-9)
    assert np.any(np.abs(th - cv.from_theta_deg) < 1e-9)  # vertex on the kink
    b = width(th)
    assert m.area == pytest.approx(np.sum(chords * (b[:-1] + b[1:]) / 2), rel=REL)
    true, _ = quad(lambda t: width(math.degrees(t)) * sp.radius_m,
                   math.radians(sp.theta_start_deg), math.radians(sp.theta_end_deg),
                   points=[math.radians(cv.from_theta_deg)], epsabs=0, epsrel=1e-12)
    d = np.radians(np.diff(th)).max()
    s = sp.radius_m * (1 - math.cos(d / 2))
    assert s <= chord_tolerance_m(case)
    assert 0 < (true - m.area) / true <= s / sp.radius_m


def test_converging_spoon_side_walls_follow_the_width(all_cases, all_meshes):
    # every wall vertex at y = ±B(θ)/2 (1e-12 m); the walls' projection on the x-z plane
    # is the polygonal annulus of each part, exactly (1e-9)
    case, m = all_cases["hood"], all_meshes["hood"]["spoon_sides"]
    sp, hw = case.spoon, case.dem.side_wall_height_m
    cv = sp.converging
    v = m.vertices
    th = np.degrees(np.arctan2(-(v[:, 2] - sp.centre_m[1]), -(v[:, 0] - sp.centre_m[0])))
    b = converging_width(th, sp.width_m, cv.from_theta_deg, cv.exit_width_m, sp.theta_end_deg)
    assert np.max(np.abs(np.abs(v[:, 1]) - b / 2)) <= POS
    R, r = sp.radius_m, sp.radius_m - hw
    n1 = round((cv.from_theta_deg - sp.theta_start_deg) / 1.0)
    n2 = round((sp.theta_end_deg - cv.from_theta_deg) / 1.0)
    d = math.radians(1.0)
    projected = np.sum(m.areas * np.abs(m.normals[:, 1]))
    assert projected == pytest.approx(2 * (n1 + n2) / 2 * math.sin(d) * (R**2 - r**2), rel=REL)
    assert len(m) == 4 * (n1 + n2)


def test_exit_straights_add_their_rectangles(all_cases, all_meshes):
    # straight L after the arc: strip + L·W (L·B_exit for the converging spoon), walls + 2·L·h
    base, st = all_meshes["hood"], all_meshes["straights"]
    case = all_cases["straights"]
    hw = case.dem.side_wall_height_m
    L_h, L_s = case.hood.exit_straight_m, case.spoon.exit_straight_m
    assert st["hood"].area - base["hood"].area == pytest.approx(L_h * case.hood.width_m, rel=REL)
    assert st["hood_sides"].area - base["hood_sides"].area == pytest.approx(2 * L_h * hw, rel=REL)
    assert st["spoon"].area - base["spoon"].area == pytest.approx(L_s * case.spoon.converging.exit_width_m, rel=REL)
    assert st["spoon_sides"].area - base["spoon_sides"].area == pytest.approx(2 * L_s * hw, rel=REL)
    # the straight ends where the tangent says
    end = arc_point("hood", case.hood.centre_m, case.hood.radius_m, case.hood.theta_end_deg) \
        + L_h * flow_direction(case.hood.theta_end_deg)
    assert np.min(np.linalg.norm(xz(st["hood"].vertices) - end, axis=1)) <= POS


# ----------------------------------------------------------------------------
# positions and bounds
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["hood", "spoon"])
def test_arc_bounds_against_the_case(hood_case, hood_meshes, kind):
    arc = getattr(hood_case, kind)
    strip, sides = hood_meshes[kind], hood_meshes[f"{kind}_sides"]
    v = xz(strip.vertices)
    for th in (arc.theta_start_deg, arc.theta_end_deg):
        p = arc_point(kind, arc.centre_m, arc.radius_m, th)
        assert np.min(np.linalg.norm(v - p, axis=1)) <= POS  # end points are vertices
    # chords lie inside the true arc's box (sampled densely: its extremes to ~1e-9 m)
    dense = arc_point(kind, arc.centre_m, arc.radius_m, np.linspace(arc.theta_start_deg, arc.theta_end_deg, 20001))
    (x0, y0, z0), (x1, y1, z1) = strip.bounds
    assert dense[:, 0].min() - 1e-9 <= x0 and x1 <= dense[:, 0].max() + POS
    assert dense[:, 1].min() - 1e-9 <= z0 and z1 <= dense[:, 1].max() + POS
    half = arc.width_m / 2
    assert (y0, y1) == (-half, half)
    assert sides.bounds[0][1] >= -half and sides.bounds[1][1] <= half


def test_arc_vertices_on_the_circle_and_chords_within_tolerance(all_cases, all_meshes):
    # every vertex on its circle (1e-12 m); the gap of each chord's midpoint below the
    # circle (its sagitta) within the chord tolerance; facet angle within max_facet_deg
    for which in ("hood", "spoon", "coarse", "troughed"):
        case, meshes = all_cases[which], all_meshes[which]
        tol, cap = chord_tolerance_m(case), case.dem.max_facet_deg
        fc = case.feed_conveyor
        arcs = [("pulley", (0.0, 0.0), fc.belt_radius_m)]
        arcs += [(k, getattr(case, k).centre_m, getattr(case, k).radius_m)
                 for k in ("hood", "spoon") if getattr(case, k) is not None]
        for name, c, R in arcs:
            e = strip_edges(meshes[name]) - np.asarray(c)
            assert np.max(np.abs(np.linalg.norm(e, axis=2) - R)) <= POS, (which, name)
            mid = np.linalg.norm(e.mean(axis=1), axis=1)
            assert np.max(R - mid) <= tol * (1 + 1e-9), (which, name)
            cross = e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]
            ang = np.degrees(np.arctan2(np.abs(cross), np.sum(e[:, 0] * e[:, 1], axis=1)))
            assert ang.max() <= cap * (1 + 1e-9), (which, name)
        for k in ("hood", "spoon"):
            arc = getattr(case, k)
            if arc is None:
                continue
            r = np.linalg.norm(xz(meshes[f"{k}_sides"].vertices) - np.asarray(arc.centre_m), axis=1)
            on = np.minimum(np.abs(r - arc.radius_m), np.abs(r - (arc.radius_m - case.dem.side_wall_height_m)))
            assert on.max() <= POS


def test_coarse_case_is_sagitta_limited(all_cases, all_meshes):
    # 0.1 × 20 mm = 2 mm tolerance with a 10 deg cap (limit 8.9 deg): the sagitta rules the hood
    case = all_cases["coarse"]
    R, span = case.hood.radius_m, 70.0
    n = len(all_meshes["coarse"]["hood"]) // (2 * LINER_LANES)
    limit = math.degrees(2 * math.acos(1 - chord_tolerance_m(case) / R))
    assert limit < 10 and n == math.ceil(span / limit)


def test_feed_belt_position(all_cases, all_meshes):
    # ends on the tangent line (−R_b sin β, R_b cos β), L along the incline (1e-12 m)
    for which in ("hood", "troughed"):
        case = all_cases[which]
        fc = case.feed_conveyor
        m = all_meshes[which]["feed_belt"]
        beta = math.radians(fc.inclination_deg)
        along = np.array([math.cos(beta), 0, math.sin(beta)])
        up = np.array([-math.sin(beta), 0, math.cos(beta)])
        rel = m.vertices - fc.belt_radius_m * up
        s = rel @ along
        assert s.max() == pytest.approx(0.0, abs=POS)
        assert s.min() == pytest.approx(-case.dem.feed_length_m, abs=POS)
        on_line = rel[np.abs(s) < 1e-9]
        centre = on_line[np.abs(on_line @ up) < 1e-12]
        assert len(centre) >= 2  # the carrying surface touches the tangent line
        assert np.allclose(centre[:, [0, 2]], 0, atol=POS)
    # a pulley vertex sits on the tangent point
    fc = all_cases["hood"].feed_conveyor
    beta = math.radians(fc.inclination_deg)
    t = fc.belt_radius_m * np.array([-math.sin(beta), math.cos(beta)])
    assert np.min(np.linalg.norm(xz(all_meshes["hood"]["pulley"].vertices) - t, axis=1)) <= POS


def test_troughed_belt_cross_section(all_cases, all_meshes):
    # centre roll and wings: wing normals at the trough angle to the centre's (1e-9 deg),
    # surface width = belt width, area = L·W (1e-9 relative)
    case = all_cases["troughed"]
    fc = case.feed_conveyor
    m = all_meshes["troughed"]["feed_belt"]
    assert len(m) == 6
    n = m.normals
    beta = math.radians(fc.inclination_deg)
    up = np.array([-math.sin(beta), 0, math.cos(beta)])
    angles = np.degrees(np.arccos(np.clip(n @ up, -1, 1)))
    assert sorted(np.round(angles, 9)) == sorted([fc.trough_angle_deg] * 4 + [0.0] * 2)
    flat, wing = angles < 1, angles > 1
    assert np.all(np.abs(n[flat, 1]) <= 1e-12)  # the centre roll is flat across
    # each wing rises outwards, so its normal leans towards the belt's centre line
    assert np.all(n[wing, 1] * np.sign(m.centroids[wing, 1]) < 0)
    assert m.area == pytest.approx(case.dem.feed_length_m * fc.belt_width_m, rel=REL)
    half = fc.centre_roll_fraction * fc.belt_width_m / 2 + (1 - fc.centre_roll_fraction) * fc.belt_width_m / 2 * math.cos(math.radians(fc.trough_angle_deg))
    assert m.bounds[1][1] == pytest.approx(half, abs=POS)
    assert m.bounds[0][1] == pytest.approx(-half, abs=POS)


def test_receiving_belt_position(all_cases, all_meshes):
    # flat at surface_z, under the whole transfer (from 0.3 m before the chutes' most
    # upstream point) to receiving_length past the spoon exit (1e-12 m)
    case = all_cases["hood"]
    m = all_meshes["hood"]["receiving_belt"]
    sp = case.spoon
    x_exit = arc_point("spoon", sp.centre_m, sp.radius_m, sp.theta_end_deg)[0]
    x_chutes = min(all_meshes["hood"][k].bounds[0][0] for k in ("hood", "hood_sides", "spoon", "spoon_sides"))
    v = m.vertices
    assert np.allclose(v[:, 2], case.receiving_conveyor.surface_z_m, atol=POS)
    assert v[:, 0].min() == pytest.approx(x_chutes - 0.3, abs=POS)
    assert v[:, 0].max() == pytest.approx(x_exit + case.dem.receiving_length_m, abs=POS)
    assert m.bounds[1][1] == pytest.approx(max(case.feed_conveyor.belt_width_m, sp.width_m, case.hood.width_m) / 2)


def test_inclined_receiving_belt_pivots_below_the_spoon_exit(all_cases, all_meshes):
    # z = z_s + (x − x_exit) tan α for every vertex, length along the incline (1e-12 m)
    case = all_cases["straights"]
    rc, sp = case.receiving_conveyor, case.spoon
    exit_xz = arc_point("spoon", sp.centre_m, sp.radius_m, sp.theta_end_deg) \
        + sp.exit_straight_m * flow_direction(sp.theta_end_deg)
    m = all_meshes["straights"]["receiving_belt"]
    v = m.vertices
    a = math.radians(rc.inclination_deg)
    assert np.allclose(v[:, 2], rc.surface_z_m + (v[:, 0] - exit_xz[0]) * math.tan(a), atol=POS)
    x_chutes = min(all_meshes["straights"][k].bounds[0][0] for k in ("hood", "hood_sides", "spoon", "spoon_sides"))
    assert v[:, 0].min() == pytest.approx(x_chutes - 0.3, abs=POS)
    length = (v[:, 0].max() - exit_xz[0]) / math.cos(a)
    assert length == pytest.approx(case.dem.receiving_length_m, abs=POS)
    assert np.allclose(m.normals[:, 2], math.cos(a), atol=1e-12)


def test_receiving_belt_start_without_spoon_or_hood():
    # spoon-less: from 0.3 m before the hood; neither: from 0.2 m past the pulley centre to the landing
    no_spoon = edited(HOOD, spoon=None)
    m = transfer_meshes(no_spoon)
    assert "spoon" not in m and "spoon_sides" not in m
    x_hood = min(m["hood"].bounds[0][0], m["hood_sides"].bounds[0][0])
    assert m["receiving_belt"].bounds[0][0] == pytest.approx(x_hood - 0.3, abs=POS)
    bare = edited(TRAJECTORY, receiving_conveyor={"belt_speed_mps": 5, "surface_z_m": -1.3, "liner": "belt"})
    with pytest.raises(ValueError, match="free_stream_reach_m"):
        transfer_meshes(bare)  # geometry does not predict where the stream lands: the caller says
    rb = transfer_meshes(bare, free_stream_reach_m=free_stream_reach_m(bare))["receiving_belt"]
    assert rb.bounds[0][0] == pytest.approx(0.2, abs=POS)
    # with no chute the belt reaches receiving_length past where the free stream lands
    from chutecli.predict.trajectory import study_trajectories

    study = study_trajectories(bare, methods=["cema_6"])
    landing = max(float(np.max(x)) for x, z in study.methods["cema_6"].paths.values())
    assert rb.bounds[1][0] == pytest.approx(landing + bare.dem.receiving_length_m, abs=1e-6)


def test_domain_bounds_hold_every_mesh(hood_meshes):
    lo, hi = domain_bounds(hood_meshes, 0.05)
    for m in hood_meshes.values():
        (a, b) = m.bounds
        assert all(lo[i] + 0.05 <= a[i] + POS and b[i] <= hi[i] - 0.05 + POS for i in range(3))
    assert lo[2] == pytest.approx(-1.3 - 0.05)  # the receiving belt is the lowest surface
    with pytest.raises(ValueError):
        domain_bounds(hood_meshes, -1)


def test_side_wall_taller_than_radius_is_refused():
    # The loader refuses it with the key (the spoon's radius is 0.5 m) ...
    with pytest.raises(CaseError, match="below the spoon's radius") as info:
        edited(HOOD, dem__side_wall_height_m=0.55)
    assert info.value.key == "dem.side_wall_height_m"
    # ... and the mesh builder still refuses a case built past the loader.
    case = edited(HOOD)
    tall = case.model_copy(update={"dem": case.dem.model_copy(update={"side_wall_height_m": 0.55})})
    with pytest.raises(ValueError, match="side_wall_height_m"):
        transfer_meshes(tall)


# ----------------------------------------------------------------------------
# normals
# ----------------------------------------------------------------------------

def test_normals_face_the_stream(all_cases, all_meshes):
    # strict sign tests: no tolerance needed, each dot product is O(1) or exactly O(R)
    for which, meshes in all_meshes.items():
        case = all_cases[which]
        for k in ("hood", "spoon"):
            arc = getattr(case, k)
            if arc is None:
                continue
            m = meshes[k]
            c = np.array([arc.centre_m[0], 0.0, arc.centre_m[1]])
            to_centre = c - m.centroids
            to_centre[:, 1] = 0
            assert np.all(np.einsum("ij,ij->i", m.normals, to_centre) > 0), (which, k)
            w = meshes[f"{k}_sides"]
            assert np.all(w.normals[:, 1] * np.sign(w.centroids[:, 1]) < 0), (which, k)
            assert np.all(np.abs(w.normals[:, 1]) > 0.9)
        for k in ("feed_belt", "receiving_belt"):
            if k in meshes:
                assert np.all(meshes[k].normals[:, 2] > 0), (which, k)
        p = meshes["pulley"]
        radial = p.centroids * np.array([1.0, 0.0, 1.0])
        assert np.all(np.einsum("ij,ij->i", p.normals, radial) > 0), which
        assert np.allclose(np.abs(p.normals[:, 1]), 0, atol=1e-12)


# ----------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("binary, rel", [(False, 0.5e-8), (True, 2.0**-24)], ids=["ascii", "binary"])
def test_stl_round_trip_of_every_mesh(tmp_path, hood_meshes, binary, rel):
    # ASCII (the engine's files): each corner within half a unit of its 9th significant digit
    # (0.5e-8 relative); binary: float32, within 2^-24 relative (6e-8 m at 1 m); no facet lost,
    # duplicated or degenerated by the rounding, normals kept
    for name, m in hood_meshes.items():
        back = read_stl(write_stl(m, tmp_path / f"{name}.stl", binary=binary))
        assert back.name == name and len(back) == len(m)
        assert np.all(np.abs(back.triangles - m.triangles) <= rel * np.abs(m.triangles)), name
        assert back.duplicate_facets() == 0 and back.degenerate_facets() == 0
        assert np.all(np.einsum("ij,ij->i", back.normals, m.normals) > 0.999999)


def test_paraview_collection_of_the_whole_transfer(tmp_path, hood_meshes):
    # VTU keeps float64: the corners come back exactly; pyvista opens the .pvd as one
    # multi-block dataset with a block per surface, in the collection's order
    import pyvista as pv

    pvd = write_surfaces(hood_meshes, tmp_path / "geometry.pvd")
    back = read_surfaces(pvd)
    assert list(back) == list(hood_meshes)
    for name, m in hood_meshes.items():
        assert np.array_equal(back[name].triangles, m.triangles), name
    blocks = pv.read(pvd)
    assert isinstance(blocks, pv.MultiBlock) and blocks.n_blocks == len(hood_meshes)
    assert [blocks[i].n_cells for i in range(blocks.n_blocks)] == [len(m) for m in hood_meshes.values()]


# ----------------------------------------------------------------------------
# the same facts through pyvista (VTK's own geometry filters)
# ----------------------------------------------------------------------------

def polydata(mesh):
    """A TriMesh as pyvista sees it once written: through meshio, shared corners merged."""
    import pyvista as pv

    return pv.from_meshio(surface_grid(mesh)).extract_surface(algorithm="dataset_surface")


def test_pyvista_area_normals_and_bounds_match(hood_meshes):
    # VTK's cell areas and facet normals against TriMesh's (1e-12: the same few float
    # operations in another order); bounds exactly
    for name, m in hood_meshes.items():
        pd_ = polydata(m)
        sizes = pd_.compute_cell_sizes(length=False, volume=False)
        assert sizes.cell_data["Area"].sum() == pytest.approx(m.area, rel=1e-12), name
        normals = pd_.compute_normals(cell_normals=True, point_normals=False, consistent_normals=False,
                                      auto_orient_normals=False, split_vertices=False).cell_data["Normals"]
        assert np.max(np.abs(normals - m.normals)) <= 1e-6, name  # VTK's normals are float32
        (x0, y0, z0), (x1, y1, z1) = m.bounds
        assert np.allclose(pd_.bounds, (x0, x1, y0, y1, z0, z1), rtol=0, atol=0), name


def test_pyvista_topology_open_cylinder_and_strips(hood_case, hood_meshes):
    # the pulley is a closed ring of facets, open at its two ends: manifold, no gap along
    # the circumference, and exactly two boundary circles of n edges each; the hood strip
    # is one sheet of LINER_LANES lanes whose boundary is its two arcs (n chords each) and two
    # straight ends (one edge per lane)
    for name, n_around in (("pulley", len(hood_meshes["pulley"]) // 2),
                           ("hood", len(hood_meshes["hood"]) // (2 * LINER_LANES))):
        pd_ = polydata(hood_meshes[name])
        edges = pd_.extract_feature_edges(boundary_edges=True, non_manifold_edges=False, feature_edges=False,
                                          manifold_edges=False)
        assert pd_.extract_feature_edges(boundary_edges=False, non_manifold_edges=True, feature_edges=False,
                                         manifold_edges=False).n_cells == 0, name
        ends = 0 if name == "pulley" else 2 * LINER_LANES
        assert edges.n_cells == 2 * n_around + ends, name
        if name == "pulley":
            assert pd_.n_points == 2 * n_around, name
        else:
            assert pd_.n_points == (LINER_LANES + 1) * (n_around + 1), name
        assert not pd_.is_manifold  # open, as a strip is: pyvista's closedness test sees the boundary


@pytest.mark.parametrize("kind", ["hood", "spoon"])
def test_pyvista_distance_of_facets_from_the_true_arc(all_cases, all_meshes, kind):
    # A flat facet departs furthest from its circle on the chord's midline: VTK's linear
    # subdivision puts a point there, so the largest radial gap over the subdivided
    # surface is the facetted closed form R (1 - cos(Δ/2)) and within the case's chord
    # tolerance, and no point lies outside the circle.  VTK's subdivision writes float32
    # points: the bound is 2^-22 of the largest coordinate (2.4e-7 m at 1 m), far below the
    # sagittas tested (about 2e-5 m and up).
    case = next(c for c in all_cases.values() if getattr(c, kind) is not None)
    which = next(k for k, c in all_cases.items() if c is case)
    arc = getattr(case, kind)
    m = all_meshes[which][kind]
    pts = np.asarray(polydata(m).subdivide(1, subfilter="linear").points, dtype=float)
    gap = arc.radius_m - np.linalg.norm(xz(pts) - np.asarray(arc.centre_m), axis=1)
    straight = len(m) // (2 * LINER_LANES)  # facet angles: each chord is one facet pair in each lane
    span = abs(arc.theta_end_deg - arc.theta_start_deg)
    delta = math.radians(span) / straight
    f32 = 2.0**-22 * float(np.abs(pts).max())
    sagitta = arc.radius_m * (1 - math.cos(delta / 2))
    assert sagitta > 50 * f32
    assert gap.min() >= -f32
    assert gap.max() == pytest.approx(sagitta, abs=f32)
    assert gap.max() <= chord_tolerance_m(case) + f32


def test_mesh_provenance_names_the_keys_counts_and_chord_errors(all_cases, all_meshes):
    # every mesh's line gives its facet count; an arc's its case key, facet angles and
    # chord error, the error the mesh has (largest chord midpoint gap, to 3 figures)
    import re

    from chutecli.geometry.transfer import mesh_provenance

    case, meshes = all_cases["hood"], all_meshes["hood"]
    prov = mesh_provenance(case, meshes)
    assert set(prov) == set(meshes)
    for name, m in meshes.items():
        assert prov[name].startswith(f"{len(m)} facets"), name
    h = case.hood
    line = prov["hood"]
    assert f"hood.radius_m = {h.radius_m:g} m in {len(meshes['hood']) // (2 * LINER_LANES)} facet angles" in line
    e = strip_edges(meshes["hood"]) - np.asarray(h.centre_m)
    gap_mm = 1000 * np.max(h.radius_m - np.linalg.norm(e.mean(axis=1), axis=1))
    stated = float(re.search(r"chord error ([0-9.e-]+) mm", line).group(1))
    assert stated == pytest.approx(gap_mm, rel=5e-3)  # printed to 3 significant figures
    assert "feed_conveyor.belt_radius_m" in prov["pulley"]


# ----------------------------------------------------------------------------
# skirt boards (receiving_conveyor.skirts)
# ----------------------------------------------------------------------------

SKIRTS = {"spacing_m": 0.2, "height_m": 0.12, "gap_m": 0.004, "length_m": 0.5, "liner": "polystone"}


@pytest.mark.parametrize("incline", [0.0, 10.0])
def test_skirt_boards_stand_on_the_belt_where_the_case_puts_them(incline):
    # Through pyvista (VTK's own filters): two vertical boards, each a rectangle of
    # length_m x height_m (area to 1e-9 relative: a rectangle's two triangles), at
    # y = ±spacing/2 exactly, normals towards the centre line (VTK's float32 normals, 1e-6),
    # their lower edge gap_m above the belt along its normal and their x range from
    # 0.3 m before the spoon's exit (the default start) over length_m along the belt (1e-12 m).
    import pyvista as pv

    case = edited(HOOD, receiving_conveyor__skirts=SKIRTS, receiving_conveyor__inclination_deg=incline)
    meshes = transfer_meshes(case)
    boards = meshes["skirts"]
    pd_ = polydata(boards)
    sizes = pd_.compute_cell_sizes(length=False, volume=False)
    assert sizes.cell_data["Area"].sum() == pytest.approx(2 * SKIRTS["length_m"] * SKIRTS["height_m"], rel=REL)
    normals = pd_.compute_normals(cell_normals=True, point_normals=False, consistent_normals=False,
                                  auto_orient_normals=False, split_vertices=False).cell_data["Normals"]
    centres = pd_.cell_centers().points
    assert np.allclose(np.abs(centres[:, 1]), SKIRTS["spacing_m"] / 2, atol=POS)
    assert np.allclose(normals[:, 1], -np.sign(centres[:, 1]), atol=1e-6)
    assert np.allclose(normals[:, [0, 2]], 0.0, atol=1e-6)
    # against the belt: along its normal, from gap to gap + height above it
    a = math.radians(incline)
    along, up = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    sp = case.spoon
    exit_x = arc_point("spoon", sp.centre_m, sp.radius_m, sp.theta_end_deg)[0]
    pivot = np.array([exit_x, case.receiving_conveyor.surface_z_m])
    rel = xz(boards.vertices) - pivot
    height = rel @ up
    assert height.min() == pytest.approx(SKIRTS["gap_m"], abs=POS)
    assert height.max() == pytest.approx(SKIRTS["gap_m"] + SKIRTS["height_m"], abs=POS)
    s = rel @ along
    assert s.min() == pytest.approx(-0.3 / math.cos(a), abs=POS)
    assert s.max() - s.min() == pytest.approx(SKIRTS["length_m"], abs=POS)
    assert isinstance(pv.wrap(pd_), pv.PolyData)
    # inside the belt's width, and the deck takes them as a wall of the skirts' liner
    assert boards.bounds[1][1] < meshes["receiving_belt"].bounds[1][1]


def test_skirt_boards_are_clipped_to_the_modelled_belt_and_dropped_off_it():
    # a from_x_m before the belt's start or a length past its end is cut at the belt's ends;
    # skirts wholly past the belt are no mesh at all
    long = edited(HOOD, receiving_conveyor__skirts={**SKIRTS, "from_x_m": -5.0, "length_m": 20.0})
    m = transfer_meshes(long)
    belt = m["receiving_belt"].bounds
    assert m["skirts"].bounds[0][0] == pytest.approx(belt[0][0], abs=POS)
    assert m["skirts"].bounds[1][0] == pytest.approx(belt[1][0], abs=POS)
    beyond = edited(HOOD, receiving_conveyor__skirts={**SKIRTS, "from_x_m": 40.0})
    assert "skirts" not in transfer_meshes(beyond)


def test_skirts_are_validated_with_their_key_paths():
    # the one loader: unknown liner, a spacing that does not fit on the belt, a negative height
    with pytest.raises(CaseError, match=r"receiving_conveyor\.skirts\.liner: unknown liner 'steel'"):
        edited(HOOD, receiving_conveyor__skirts={**SKIRTS, "liner": "steel"})
    with pytest.raises(CaseError, match=r"receiving_conveyor\.skirts\.spacing_m: expected a spacing below the "
                                        r"receiving belt's width \(0\.3 m\)"):
        edited(HOOD, receiving_conveyor__skirts={**SKIRTS, "spacing_m": 0.3})
    with pytest.raises(CaseError, match=r"receiving_conveyor\.skirts\.height_m: expected a value greater than or equal"):
        edited(HOOD, receiving_conveyor__skirts={**SKIRTS, "height_m": -0.1})
    with pytest.raises(CaseError, match=r"receiving_conveyor\.skirts\.spacing_m: expected a spacing below the "
                                        r"receiving belt's width \(0\.18 m\)"):
        edited(HOOD, receiving_conveyor__belt_width_m=0.18, receiving_conveyor__skirts=SKIRTS)
    with pytest.raises(CaseError, match=r"receiving_conveyor\.skirts\.lenght_m: unknown key"):
        edited(HOOD, receiving_conveyor__skirts={**SKIRTS, "lenght_m": 1.0})
