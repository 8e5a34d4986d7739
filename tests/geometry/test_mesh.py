"""Tests of chutecli.geometry.mesh: the triangle-mesh type, the strip builders, the files.

Tolerances are stated per test.  Geometry built from closed forms is compared at 1e-12
(relative or in metres): a handful of float operations on O(1) numbers, so a few ulp.
"""

from __future__ import annotations

import math
import re

import meshio
import numpy as np
import pytest

from chutecli.geometry.mesh import (
    TriMesh,
    extrude_xz,
    facets_for_arc,
    merge,
    orient_facets,
    read_stl,
    read_surfaces,
    ruled_strip,
    sector_wall,
    write_stl,
    write_surfaces,
)

UNIT = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])


def sagitta(radius, delta_deg):
    return radius * (1 - math.cos(math.radians(delta_deg) / 2))


# ----------------------------------------------------------------------------
# TriMesh
# ----------------------------------------------------------------------------

def test_trimesh_basic_properties():
    # a unit right triangle in the xy plane: closed forms exact to 1e-15
    m = TriMesh("t", UNIT)
    assert len(m) == m.n_facets == 1
    assert np.allclose(m.normals, [[0, 0, 1]], atol=1e-15)  # right-hand rule of (0, 1, 2)
    assert m.area == pytest.approx(0.5, rel=1e-15)
    assert m.bounds == ((0.0, 0.0, 0.0), (1.0, 1.0, 0.0))
    f = m.flipped()
    assert np.allclose(f.normals, [[0, 0, -1]], atol=1e-15)
    assert f.area == pytest.approx(m.area, rel=1e-15)


def test_trimesh_is_immutable_and_validated():
    src = UNIT.copy()
    m = TriMesh("t", src)
    src[0, 0, 0] = 5.0  # the mesh holds its own copy
    assert m.triangles[0, 0, 0] == 0.0
    with pytest.raises(ValueError):
        m.triangles[0, 0, 0] = 1.0
    with pytest.raises(ValueError, match="shape"):
        TriMesh("bad", np.zeros((2, 4, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        TriMesh("bad", np.full((1, 3, 3), np.nan))


def test_normals_are_unit_for_a_scaled_triangle():
    # unit length to 1e-12 whatever the facet size (0.1 mm to 10 m)
    for s in (1e-4, 1.0, 10.0):
        tri = UNIT * s + np.array([0.3, -0.2, 1.0])
        n = TriMesh("t", tri).normals
        assert np.linalg.norm(n, axis=1) == pytest.approx(1.0, abs=1e-12)


def test_duplicate_facets_up_to_vertex_order():
    # same corners in another order (a flipped copy too) count; 1e-13 m apart still equal,
    # 1e-9 m apart (three orders above the 1e-12 m tolerance) do not.
    a = UNIT[0]
    others = np.array([[[5.0, 0, 0], [6.0, 0, 0], [5.0, 1.0, 0]]])
    assert TriMesh("t", np.concatenate([UNIT, others])).duplicate_facets() == 0
    tri = np.stack([a, a[[1, 2, 0]], a[[0, 2, 1]], others[0]])
    assert TriMesh("t", tri).duplicate_facets() == 3
    near = np.stack([a, a + 1e-13, others[0]])
    assert TriMesh("t", near).duplicate_facets() == 2
    apart = np.stack([a, a + 1e-9, others[0]])
    assert TriMesh("t", apart).duplicate_facets() == 0


def test_degenerate_facets():
    # a collinear facet and one with two coincident corners are degenerate; a sliver of
    # aspect 1e-6 (area/edge² far above the 1e-9 threshold) is not
    good = UNIT[0]
    line = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])
    point = np.array([[0, 0, 0], [0, 0, 0], [1, 1, 1.0]])
    sliver = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-6, 0.0]])
    m = TriMesh("t", np.stack([good, line, point, sliver]))
    assert m.degenerate_facets() == 2
    assert np.all(np.isfinite(m.normals))


# ----------------------------------------------------------------------------
# facetting
# ----------------------------------------------------------------------------

@pytest.mark.parametrize(
    "radius, span, tol, max_deg",
    [
        (0.66, 70.0, 0.05 * 0.00465, 1.0),   # the paper's hood: the facet-angle cap rules
        (0.66, 70.0, 0.05 * 0.00465, 10.0),  # the sagitta rules
        (5.0, 90.0, 1e-4, 10.0),
        (0.156, 360.0, 0.0002325, 1.0),
        (1.0, 0.3, 1e-3, 1.0),               # a short arc: one facet
    ],
)
def test_facets_for_arc_is_the_smallest_count_meeting_both_limits(radius, span, tol, max_deg):
    # exact integer property: n meets both limits, n - 1 fails one of them
    n = facets_for_arc(radius, span, tol, max_deg)
    delta = span / n
    assert sagitta(radius, delta) <= tol * (1 + 1e-12)
    assert delta <= max_deg * (1 + 1e-12)
    if n > 1:
        wider = span / (n - 1)
        assert sagitta(radius, wider) > tol or wider > max_deg


def test_facets_for_arc_exact_multiples_and_errors():
    assert facets_for_arc(1.0, 70.0, 1.0, 1.0) == 70  # 70/1 exactly: no 71st facet from rounding
    assert facets_for_arc(1.0, -70.0, 1.0, 1.0) == 70  # the sense of the arc does not matter
    assert facets_for_arc(1e-3, 90.0, 1.0, 10.0) == 9  # tolerance above the radius: the cap rules
    for bad in ((0.0, 10, 1e-3, 1), (1.0, 10, 0.0, 1), (1.0, 10, 1e-3, 0.0), (1.0, 0.0, 1e-3, 1)):
        with pytest.raises(ValueError):
            facets_for_arc(*bad)


# ----------------------------------------------------------------------------
# strip builders
# ----------------------------------------------------------------------------

def test_extrude_straight_segment():
    # a 2 m segment rising at 30 deg, 0.5 m wide: area 1 m², normals (−t_z, 0, t_x); 1e-12
    t = np.array([math.cos(math.radians(30)), math.sin(math.radians(30))])
    m = extrude_xz("s", np.array([[0.0, 0.0], 2 * t]), 0.25)
    assert len(m) == 2 and m.degenerate_facets() == 0
    assert m.area == pytest.approx(1.0, rel=1e-12)
    assert np.allclose(m.normals, [-t[1], 0.0, t[0]], atol=1e-12)
    assert m.bounds[0][1] == -0.25 and m.bounds[1][1] == 0.25


def test_extrude_tapering_strip_is_planar_trapezoids():
    # widths 0.4 -> 0.2 over 1 m: trapezoid area 0.3 m², both triangles coplanar (1e-12)
    m = extrude_xz("s", np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.2, 0.1]))
    assert m.area == pytest.approx(0.3, rel=1e-12)
    assert np.allclose(m.normals, [0, 0, 1], atol=1e-12)


def test_sector_wall_area_is_the_polygonal_annulus():
    # n chords of an annulus R, r: area n/2 sin(Δ)(R² − r²) exactly (1e-12 relative)
    R, r, n = 0.66, 0.51, 70
    th = np.radians(np.linspace(70, 0, n + 1))
    outer = np.column_stack([R * np.cos(th), R * np.sin(th)])
    inner = np.column_stack([r * np.cos(th), r * np.sin(th)])
    m = sector_wall("w", outer, inner, 0.15)
    d = math.radians(70 / n)
    assert m.area == pytest.approx(n / 2 * math.sin(d) * (R**2 - r**2), rel=1e-12)
    assert np.all(m.vertices[:, 1] == 0.15)
    assert m.degenerate_facets() == 0 and m.duplicate_facets() == 0


def test_ruled_strip_rejects_mismatched_edges():
    with pytest.raises(ValueError):
        ruled_strip("x", np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError):
        extrude_xz("x", np.array([[0, 0], [1, 0.0]]), 0.0)


def test_orient_facets_and_merge():
    # flipping is per facet; facets already facing the wanted side stay bit-identical
    m = extrude_xz("s", np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), 0.5)
    mixed = TriMesh("s", np.concatenate([m.triangles[:2], m.flipped().triangles[2:]]))
    up = orient_facets(mixed, (0, 0, 1))
    assert np.all(up.normals[:, 2] > 0)
    assert np.array_equal(up.triangles[:2], m.triangles[:2])
    down = orient_facets(mixed, lambda c: np.tile([0, 0, -1.0], (len(c), 1)))
    assert np.all(down.normals[:, 2] < 0)
    both = merge("both", [up, down])
    assert len(both) == 8 and both.name == "both"


# ----------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------

def _hood_strip():
    th = np.radians(np.linspace(0, 90, 31))
    return extrude_xz("hood", np.column_stack([0.6 * np.cos(th), 0.6 * np.sin(th) - 0.3]), 0.15)


def test_binary_stl_round_trip_through_meshio(tmp_path):
    # binary STL holds float32: what comes back is the float32 of every corner, exactly
    # (the engine reads the same float32), in the same vertex order (same normals)
    m = _hood_strip()
    path = write_stl(m, tmp_path / "hood.stl", binary=True)
    raw = path.read_bytes()
    assert not raw.startswith(b"solid") and len(raw) == 84 + 50 * len(m)
    assert int.from_bytes(raw[80:84], "little") == len(m)
    back = read_stl(path)
    assert back.name == "hood" and len(back) == len(m)
    assert np.array_equal(back.triangles, m.triangles.astype(np.float32).astype(float))
    assert np.all(np.einsum("ij,ij->i", back.normals, m.normals) > 1 - 1e-6)


def test_ascii_stl_is_diffable_and_nine_digits(tmp_path):
    # ASCII (the run folders' default): seven lines a facet, every coordinate the double of
    # its %.9g text, so the engine parses what the hand-written files of the recorded runs
    # held (within 0.5e-9 relative of the mesh)
    m = _hood_strip()
    path = write_stl(m, tmp_path / "hood.stl")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("solid") and lines[-1].startswith("endsolid")
    assert len(lines) == 7 * len(m) + 2 and sum(line.strip().startswith("vertex") for line in lines) == 3 * len(m)
    back = read_stl(path, name="renamed")
    assert back.name == "renamed"
    nine = np.vectorize(lambda v: float("%.9g" % v))(m.triangles)
    assert np.array_equal(back.triangles, nine)
    assert np.all(np.abs(back.triangles - m.triangles) <= 0.5e-8 * np.abs(m.triangles))


@pytest.mark.parametrize("case", ["smoke_hood.yaml", "dem/bench_transfer_5mm_2tph.yaml", "uow_trajectory_5mps.yaml"])
def test_ascii_stl_bytes_are_meshios(tmp_path, case):
    """The ASCII STL is written without meshio (its import was 60 ms of every chute dem run): the same
    bytes as meshio's writer on the same rounded mesh, for every mesh of a run's deck, and a degenerate facet."""
    import meshio

    from chutecli.dem.deck import render_deck
    from chutecli.geometry.mesh import STL_DIGITS, _stl_mesh
    from chutecli.spec.loader import load_case
    from tests.conftest import CASES

    meshes = dict(render_deck(load_case(CASES / case, check_recordings=False))[1])
    meshes["degenerate"] = TriMesh("d", np.concatenate([UNIT, [[[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]]]))
    for name, m in meshes.items():
        ours = write_stl(m, tmp_path / f"{name}.stl").read_bytes()
        meshio.write(tmp_path / f"{name}.meshio.stl", _stl_mesh(m, STL_DIGITS), file_format="stl", binary=False)
        assert ours == (tmp_path / f"{name}.meshio.stl").read_bytes(), name


def test_degenerate_facet_gets_a_zero_normal_not_nan(tmp_path):
    tri = np.concatenate([UNIT, [[[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]]])
    text = write_stl(TriMesh("d", tri), tmp_path / "d.stl", binary=False).read_text()
    assert "nan" not in text.lower()


def test_stl_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="empty"):
        write_stl(TriMesh("e", np.empty((0, 3, 3))), tmp_path / "e.stl")
    assert not (tmp_path / "e.stl").exists()
    bad = tmp_path / "bad.stl"
    bad.write_text("not an stl\n")
    with pytest.raises(ValueError, match="bad.stl"):
        read_stl(bad)


def test_surfaces_collection_round_trip(tmp_path):
    # the surfaces' VTU is ASCII with each float64's round-trip repr: corners come back exactly; the .pvd names every block
    from chutecli.paraview import read_pvd

    a = extrude_xz("a", np.array([[0.0, 0.0], [0.5, 0.0], [0.9, 0.1]]), 0.2)
    b = TriMesh("b", UNIT * 0.3)
    pvd = write_surfaces({"a": a, "b": b, "empty": TriMesh("empty", np.empty((0, 3, 3)))}, tmp_path / "geometry.pvd")
    entries = read_pvd(pvd)
    assert [(e["name"], e["part"], e["file"]) for e in entries] == [("a", "0", "geometry/a.vtu"), ("b", "1", "geometry/b.vtu")]
    back = read_surfaces(pvd)
    assert list(back) == ["a", "b"]
    assert np.array_equal(back["a"].triangles, a.triangles) and np.array_equal(back["b"].triangles, b.triangles)
    grid = meshio.read(tmp_path / "geometry" / "a.vtu")
    assert len(grid.points) == 6  # shared corners written once
    assert np.array_equal(grid.cell_data["surface_id"][0], np.zeros(len(a)))
    assert np.allclose(grid.cell_data["normal"][0], a.normals, atol=0) and np.allclose(grid.cell_data["area"][0], a.areas, atol=0)
    with pytest.raises(ValueError, match="one word"):
        write_surfaces({"two words": b}, tmp_path / "x.pvd")


def test_pvd_refuses_a_file_outside_its_folder(tmp_path):
    from chutecli.paraview import read_pvd, write_pvd

    pvd = write_pvd(tmp_path / "x.pvd", [{"file": "../elsewhere.vtu", "timestep": 0.5}])
    with pytest.raises(ValueError, match="not a path inside"):
        read_pvd(pvd)
    (tmp_path / "y.pvd").write_text("<html/>")
    with pytest.raises(ValueError, match="not a ParaView collection"):
        read_pvd(tmp_path / "y.pvd")


def test_surface_vtu_holds_what_meshio_would_write(tmp_path):
    """The surfaces' VTU is written without meshio (ASCII): read back, the points, triangles and the cell data
    and their dtypes are meshio's grid of the same mesh exactly, for every surface of a transfer deck."""
    from chutecli.dem.deck import render_deck
    from chutecli.geometry.mesh import surface_grid
    from chutecli.spec.loader import load_case
    from tests.conftest import CASES

    meshes = {k: v for k, v in render_deck(load_case(CASES / "dem" / "bench_transfer_5mm_2tph.yaml"))[1].items()
              if k not in ("insert_face", "sink")}
    write_surfaces(meshes, tmp_path / "geometry.pvd")
    for sid, (name, m) in enumerate(meshes.items()):
        ours, ref = meshio.read(tmp_path / "geometry" / f"{name}.vtu"), surface_grid(m, sid)
        assert np.array_equal(ours.points, ref.points), name
        assert np.array_equal(ours.get_cells_type("triangle"), ref.get_cells_type("triangle")), name
        for key in ("normal", "area", "surface_id"):
            assert ours.cell_data[key][0].dtype == ref.cell_data[key][0].dtype, (name, key)
            assert np.array_equal(ours.cell_data[key][0], ref.cell_data[key][0]), (name, key)
