"""Triangle meshes of the transfer's surfaces, and their files.

A :class:`TriMesh` is a named soup of triangles in metres, in the case frame (origin at
the head pulley centre, x along travel, y across the belt, z up).  Facet normals follow
the right-hand rule of the vertex order; the builders below take care to orient them
(the DEM only needs them for side-dependent features, but the tests and ParaView use
them, and a consistent orientation catches sign mistakes in the geometry).

Files: STL (ASCII to nine significant digits for the engine, so that recorded runs repeat
exactly, written here in meshio's layout; LIGGGHTS' ``fix mesh/surface file ...`` recomputes the
normals from the vertex order; binary on request, through meshio) and, for ParaView, one ASCII VTU
per surface gathered by a ``.pvd`` collection that names them.  Writing a run's files imports no
meshio (60 ms of CPU on every ``chute dem run``); reading them uses it.

The strip builders work on polylines in the case's 2D (x, z) plane and extrude them
across y, which is how every surface of a hood-and-spoon transfer is generated.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from chutecli.io import atomic_write

if TYPE_CHECKING:  # imported where used: meshio's import is 60 ms of CPU, and rendering a deck needs none of it
    import meshio

__all__ = [
    "TriMesh",
    "facets_for_arc",
    "ruled_strip",
    "extrude_xz",
    "sector_wall",
    "orient_facets",
    "merge",
    "STL_BINARY",
    "STL_DIGITS",
    "write_stl",
    "read_stl",
    "surface_grid",
    "write_surfaces",
    "read_surfaces",
]

#: Two facets closer than this (every vertex, after matching the vertex order) are duplicates [m].
DUPLICATE_TOL_M = 1e-12
#: A facet whose doubled area is below this share of its longest edge squared is degenerate.
DEGENERATE_REL = 1e-9
#: A surface's name becomes a file name: one word of letters, digits and underscores.
MESH_FILE_NAME = re.compile(r"^[A-Za-z0-9_]+$")


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A named set of triangles, shape ``(n, 3, 3)`` [m] (facet, vertex, xyz)."""

    name: str
    triangles: NDArray[np.float64] = field(repr=False)

    def __post_init__(self) -> None:
        tri = np.array(self.triangles, dtype=float, copy=True)
        if tri.ndim != 3 or tri.shape[1:] != (3, 3):
            raise ValueError(f"triangles must have shape (n, 3, 3), got {tri.shape}")
        if not np.all(np.isfinite(tri)):
            raise ValueError(f"mesh {self.name!r} has non-finite vertices")
        tri.flags.writeable = False
        object.__setattr__(self, "triangles", tri)

    def __len__(self) -> int:
        return int(self.triangles.shape[0])

    def __repr__(self) -> str:
        return f"TriMesh({self.name!r}, {len(self)} facets)"

    @property
    def n_facets(self) -> int:
        return len(self)

    @property
    def _cross(self) -> NDArray[np.float64]:
        t = self.triangles
        return np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])

    @property
    def normals(self) -> NDArray[np.float64]:
        """Unit facet normals (right-hand rule of the vertex order); zero for degenerate facets."""
        c = self._cross
        norm = np.linalg.norm(c, axis=1, keepdims=True)
        return np.divide(c, norm, out=np.zeros_like(c), where=norm > 0)

    @property
    def areas(self) -> NDArray[np.float64]:
        """Facet areas [m²]."""
        return 0.5 * np.linalg.norm(self._cross, axis=1)

    @property
    def area(self) -> float:
        """Total area [m²]."""
        return float(self.areas.sum())

    @property
    def centroids(self) -> NDArray[np.float64]:
        return self.triangles.mean(axis=1)

    @property
    def vertices(self) -> NDArray[np.float64]:
        """All facet corners, shape ``(3n, 3)`` (shared corners repeated)."""
        return self.triangles.reshape(-1, 3)

    @property
    def bounds(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """((xmin, ymin, zmin), (xmax, ymax, zmax)) [m]."""
        if len(self) == 0:
            raise ValueError(f"mesh {self.name!r} is empty")
        v = self.vertices
        lo, hi = v.min(axis=0), v.max(axis=0)
        return tuple(float(a) for a in lo), tuple(float(a) for a in hi)  # type: ignore[return-value]

    def flipped(self) -> "TriMesh":
        """The same surface with every normal reversed (two vertices swapped)."""
        return TriMesh(self.name, self.triangles[:, [0, 2, 1]])

    def renamed(self, name: str) -> "TriMesh":
        return TriMesh(name, self.triangles)

    def duplicate_facets(self, tol_m: float = DUPLICATE_TOL_M) -> int:
        """Number of facets equal to another facet up to vertex order (within ``tol_m``).

        Each facet's corners are sorted lexicographically, the facets sorted, and
        neighbours compared; a facet counts once however many copies it has.
        """
        n = len(self)
        if n < 2:
            return 0
        t = self.triangles
        # sort the three corners of every facet (on a grid, so that the order is stable)
        key = np.round(t / tol_m) if tol_m > 0 else t
        order = np.lexsort((key[:, :, 2], key[:, :, 1], key[:, :, 0]), axis=1)
        canon = np.take_along_axis(t, order[:, :, None], axis=1).reshape(n, 9)
        ckey = np.take_along_axis(key, order[:, :, None], axis=1).reshape(n, 9)
        rows = np.lexsort(ckey.T[::-1])
        canon = canon[rows]
        same = np.all(np.abs(canon[1:] - canon[:-1]) <= tol_m, axis=1)
        dup = np.zeros(n, dtype=bool)
        dup[1:] |= same
        dup[:-1] |= same
        return int(dup.sum())

    def degenerate_facets(self, rel_tol: float = DEGENERATE_REL) -> int:
        """Number of facets with (nearly) coincident or collinear corners.

        A facet is degenerate when twice its area is at most ``rel_tol`` times its
        longest edge squared (so the test is scale-free), or its longest edge is zero.
        """
        t = self.triangles
        edges = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 1], t[:, 0] - t[:, 2]], axis=1)
        longest2 = np.max(np.sum(edges**2, axis=2), axis=1)
        twice_area = np.linalg.norm(self._cross, axis=1)
        return int(np.sum((longest2 == 0) | (twice_area <= rel_tol * longest2)))


# ----------------------------------------------------------------------------
# facetting
# ----------------------------------------------------------------------------

def facets_for_arc(radius_m: float, span_deg: float, chord_tolerance_m: float, max_facet_deg: float) -> int:
    r"""Number of equal facets for an arc.

    The smallest n with sagitta :math:`R(1 - \cos(\Delta/2)) \le` ``chord_tolerance_m``
    and :math:`\Delta \le` ``max_facet_deg``, where :math:`\Delta` = span / n.  At least 1.
    """
    for name, value in (("radius_m", radius_m), ("chord_tolerance_m", chord_tolerance_m), ("max_facet_deg", max_facet_deg)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0, got {value!r}")
    span = abs(float(span_deg))
    if not math.isfinite(span):
        raise ValueError(f"span_deg must be finite, got {span_deg!r}")
    if span == 0:
        raise ValueError("span_deg must not be zero")
    ratio = chord_tolerance_m / radius_m
    # largest facet angle meeting the sagitta bound (a chord never spans more than 180 deg)
    tol_deg = 180.0 if ratio >= 1 else min(180.0, math.degrees(2 * math.acos(1 - ratio)))
    step = min(tol_deg, float(max_facet_deg))
    n = math.ceil(span / step * (1 - 1e-12))  # exact multiples do not gain a facet from rounding
    return max(1, n)


# ----------------------------------------------------------------------------
# strip builders
# ----------------------------------------------------------------------------

def ruled_strip(name: str, edge_a: ArrayLike, edge_b: ArrayLike) -> TriMesh:
    """Two triangles per segment between two polylines of equal length ``(m, 3)``.

    Facet k uses (a_k, a_k+1, b_k+1) and (a_k, b_k+1, b_k); for a strip whose
    ``edge_b`` lies to the left of ``edge_a``'s direction the normals follow
    (a_k+1 − a_k) × (b_k − a_k).
    """
    a = np.asarray(edge_a, dtype=float)
    b = np.asarray(edge_b, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 2:
        raise ValueError(f"edges must be two (m >= 2, 3) arrays of equal shape, got {a.shape} and {b.shape}")
    t1 = np.stack([a[:-1], a[1:], b[1:]], axis=1)
    t2 = np.stack([a[:-1], b[1:], b[:-1]], axis=1)
    tri = np.empty((2 * (a.shape[0] - 1), 3, 3))
    tri[0::2] = t1
    tri[1::2] = t2
    return TriMesh(name, tri)


def _xz_to_xyz(points_xz: NDArray[np.float64], y: ArrayLike) -> NDArray[np.float64]:
    y = np.broadcast_to(np.asarray(y, dtype=float), points_xz.shape[:1])
    return np.column_stack([points_xz[:, 0], y, points_xz[:, 1]])


def extrude_xz(name: str, points_xz: ArrayLike, half_width_m: ArrayLike, lanes: int = 1) -> TriMesh:
    """Extrude a polyline in the (x, z) plane across y, from −b to +b.

    ``half_width_m`` is one value or one per polyline point (a tapering strip: each
    segment becomes a trapezoid, which is planar).  With the polyline in travel order
    the normals point to the left of travel in (x, z), i.e. (−t_z, t_x): up for a belt
    running in +x.  ``lanes`` splits the strip across y into that many equal lanes (two
    triangles per segment and lane), so that loads on it can be told apart across the width.
    """
    p = np.asarray(points_xz, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points_xz must have shape (m, 2), got {p.shape}")
    b = np.broadcast_to(np.asarray(half_width_m, dtype=float), p.shape[:1])
    if np.any(b <= 0):
        raise ValueError("half widths must be > 0")
    if lanes < 1:
        raise ValueError("lanes must be at least 1")
    edges = [b * (-1.0 + 2.0 * k / lanes) for k in range(lanes + 1)]
    strips = [ruled_strip(name, _xz_to_xyz(p, lo), _xz_to_xyz(p, hi)) for lo, hi in zip(edges[:-1], edges[1:])]
    return strips[0] if lanes == 1 else merge(name, strips)


def sector_wall(name: str, outer_xz: ArrayLike, inner_xz: ArrayLike, y_m: ArrayLike) -> TriMesh:
    """A side wall between two (x, z) polylines (outer and inner edge) at y = ``y_m``.

    ``y_m`` is one value (a flat annular sector for arcs about one centre) or one per
    point (a wall that follows a tapering width: a ruled, slightly twisted surface).
    """
    o = np.asarray(outer_xz, dtype=float)
    i = np.asarray(inner_xz, dtype=float)
    if o.shape != i.shape or o.ndim != 2 or o.shape[1] != 2:
        raise ValueError(f"outer and inner edges must be (m, 2) arrays of equal shape, got {o.shape}, {i.shape}")
    return ruled_strip(name, _xz_to_xyz(o, y_m), _xz_to_xyz(i, y_m))


def orient_facets(mesh: TriMesh, wanted: ArrayLike | Callable[[NDArray[np.float64]], NDArray[np.float64]]) -> TriMesh:
    """Flip the facets whose normal points away from ``wanted``.

    ``wanted`` is one direction (3,), one per facet (n, 3), or a function of the facet
    centroids (n, 3) returning (n, 3).  A facet normal to ``wanted`` is left as it is.
    """
    w = wanted(mesh.centroids) if callable(wanted) else np.asarray(wanted, dtype=float)
    w = np.broadcast_to(w, (len(mesh), 3))
    flip = np.einsum("ij,ij->i", mesh.normals, w) < 0
    tri = mesh.triangles.copy()
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return TriMesh(mesh.name, tri)


def merge(name: str, meshes: Sequence[TriMesh]) -> TriMesh:
    """One mesh of all facets of ``meshes``."""
    parts = [m.triangles for m in meshes]
    return TriMesh(name, np.concatenate(parts, axis=0) if parts else np.empty((0, 3, 3)))


# ----------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------

#: The run folders' STL files are ASCII with every coordinate rounded to STL_DIGITS significant
#: digits: the engine then parses exactly the doubles of the earlier hand-written files (%.9g),
#: so a recorded run repeats bit for bit (LIGGGHTS repeats a deck exactly on one process; the
#: recorded transfer and bench runs of cases/dem/results and tests/data/bench_runs were made
#: so).  The packaged LIGGGHTS 3.8 reads binary STL too (``input_mesh_tri.cpp``: a first line
#: without ``solid`` means binary, float32 corners), a sixth of the size: ``binary=True``.
STL_BINARY = False
#: Significant digits of an ASCII STL coordinate: 0.5 nm below 1 m, 5 nm below 10 m.
STL_DIGITS = 9


def _round_significant(x: NDArray[np.float64], digits: int) -> NDArray[np.float64]:
    """``x`` rounded to ``digits`` significant digits, as ``%.{digits}g`` prints and parses it."""
    spec = f"%.{digits}g"
    return np.array([float(spec % v) for v in x.ravel().tolist()]).reshape(x.shape)


#: One ASCII STL facet, as meshio 5.3's STL writer lays it out (``"{}".format`` of each float, which
#: for a float64 is its shortest round-trip repr, as ``%r`` of a Python float).
_STL_FACET = ("facet normal %r %r %r\n outer loop\n  vertex %r %r %r\n  vertex %r %r %r\n  vertex %r %r %r\n"
              " endloop\nendfacet\n")


def _ascii_stl_text(mesh: TriMesh, digits: int) -> str:
    """The ASCII STL of ``mesh`` with every coordinate and normal to ``digits`` significant digits: the
    bytes meshio's writer gives for :func:`_stl_mesh` (``tests/geometry/test_mesh.py`` compares them),
    without importing meshio (60 ms of CPU on every ``chute dem run``) or formatting numpy scalars."""
    vertices = _round_significant(mesh.vertices, digits).ravel().tolist()
    normals = _round_significant(mesh.normals, digits).ravel().tolist()
    facets = "".join(_STL_FACET % (*normals[3 * i:3 * i + 3], *vertices[9 * i:9 * i + 9]) for i in range(len(mesh)))
    return "solid\n" + facets + "endsolid\n"


def _stl_mesh(mesh: TriMesh, digits: int | None) -> meshio.Mesh:
    """One STL facet per triangle; the normals given, so a degenerate facet gets 0, not NaN."""
    import meshio

    vertices = mesh.vertices if digits is None else _round_significant(mesh.vertices, digits)
    normals = mesh.normals if digits is None else _round_significant(mesh.normals, digits)
    return meshio.Mesh(vertices, [("triangle", np.arange(3 * len(mesh)).reshape(-1, 3))],
                       cell_data={"facet_normals": [normals]})


def write_stl(mesh: TriMesh, path: str | Path, *, binary: bool = STL_BINARY) -> Path:
    """Write ``mesh`` as an STL file through meshio: ASCII (coordinates to STL_DIGITS significant
    digits, one line per corner, diffable; what the run folders get), or binary (float32) with
    ``binary=True``."""
    if len(mesh) == 0:
        raise ValueError(f"mesh {mesh.name!r} is empty: an STL file needs at least one facet")
    if not binary:
        text = _ascii_stl_text(mesh, STL_DIGITS)
        return atomic_write(Path(path), lambda p: p.write_text(text, encoding="ascii"))
    import meshio

    stl = _stl_mesh(mesh, None)
    return atomic_write(Path(path), lambda p: meshio.write(p, stl, file_format="stl", binary=True))


def read_stl(path: str | Path, name: str | None = None) -> TriMesh:
    """Read an STL file (binary or ASCII, one solid) through meshio; the mesh is named ``name``
    (default: the file's stem).  The facet normals in the file are ignored, as LIGGGHTS does."""
    import meshio

    path = Path(path)
    try:
        # meshio sizes the file up as binary first: an ASCII file's first bytes overflow its count
        with np.errstate(over="ignore"):
            m = meshio.stl.read(str(path))
    except Exception as exc:  # noqa: BLE001 - meshio's parser raises what numpy raises on a damaged file
        raise ValueError(f"{path}: not an STL file ({exc})") from None
    tri = m.get_cells_type("triangle")
    return TriMesh(name or path.stem, np.asarray(m.points, dtype=float)[tri])


def _surface_arrays(mesh: TriMesh, surface_id: int) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Shared corners once, the triangles as indices into them, and the cell data ``normal`` (unit facet
    normal), ``area`` [m²] and ``surface_id``."""
    points, inverse = np.unique(mesh.vertices, axis=0, return_inverse=True)
    return points, inverse.reshape(-1, 3), {"normal": mesh.normals, "area": mesh.areas,
                                            "surface_id": np.full(len(mesh), surface_id, dtype=np.int32)}


def surface_grid(mesh: TriMesh, surface_id: int = 0) -> meshio.Mesh:
    """``mesh`` as a meshio unstructured grid: shared corners once, cell data ``normal``
    (unit facet normal), ``area`` [m²] and ``surface_id``."""
    import meshio

    points, triangles, data = _surface_arrays(mesh, surface_id)
    return meshio.Mesh(points, [("triangle", triangles)], cell_data={k: [v] for k, v in data.items()})


def write_surfaces(meshes: Mapping[str, TriMesh], pvd_path: str | Path) -> Path:
    """Every mesh as ``<stem>/<name>.vtu`` beside ``pvd_path``, and the ``.pvd`` collection that
    names them: ParaView opens it as one multi-block dataset whose blocks are the surfaces.

    Cell data: ``normal``, ``area`` [m²] and ``surface_id`` (the mesh's place in the mapping,
    0, 1, ...; the ``.pvd`` gives each part its name).  Empty meshes are left out.
    """
    from chutecli.paraview import triangle_vtu_text, write_pvd

    pvd_path = Path(pvd_path)
    folder = pvd_path.with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    parts = []
    for sid, (name, mesh) in enumerate(meshes.items()):
        if not MESH_FILE_NAME.match(name):
            raise ValueError(f"surface names must be one word of letters, digits and _, got {name!r}")
        if len(mesh) == 0:
            continue
        text = triangle_vtu_text(*_surface_arrays(mesh, sid))
        atomic_write(folder / f"{name}.vtu", lambda p, t=text: p.write_text(t, encoding="ascii"))
        parts.append({"part": sid, "name": name, "file": f"{folder.name}/{name}.vtu"})
    return write_pvd(pvd_path, parts)


def read_surfaces(pvd_path: str | Path) -> dict[str, TriMesh]:
    """The meshes of a ``.pvd`` collection written by :func:`write_surfaces`, by name."""
    import meshio

    from chutecli.paraview import read_pvd

    out = {}
    for entry in read_pvd(pvd_path):
        grid = meshio.vtu.read(str(entry["path"]))
        name = entry.get("name") or Path(entry["file"]).stem
        out[name] = TriMesh(name, np.asarray(grid.points, dtype=float)[grid.get_cells_type("triangle")])
    return out
