"""Triangle meshes of the transfer's surfaces, and their files.

A :class:`TriMesh` is a named soup of triangles in metres, in the case frame (origin at
the head pulley centre, x along travel, y across the belt, z up).  Facet normals follow
the right-hand rule of the vertex order; the builders below take care to orient them
(the DEM only needs them for side-dependent features, but the tests and ParaView use
them, and a consistent orientation catches sign mistakes in the geometry).

Files: ASCII STL (what LIGGGHTS' ``fix mesh/surface file ...`` reads; it ignores the
``facet normal`` line and recomputes normals from the vertex order) and a legacy ASCII
VTK POLYDATA file of several meshes together, for ParaView.

The strip builders work on polylines in the case's 2D (x, z) plane and extrude them
across y, which is how every surface of a hood-and-spoon transfer is generated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from chutecli.io import write_text

__all__ = [
    "TriMesh",
    "facets_for_arc",
    "ruled_strip",
    "extrude_xz",
    "sector_wall",
    "orient_facets",
    "merge",
    "write_stl_ascii",
    "read_stl_ascii",
    "write_vtk",
]

#: Two facets closer than this (every vertex, after matching the vertex order) are duplicates [m].
DUPLICATE_TOL_M = 1e-12
#: A facet whose doubled area is below this share of its longest edge squared is degenerate.
DEGENERATE_REL = 1e-9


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


def extrude_xz(name: str, points_xz: ArrayLike, half_width_m: ArrayLike) -> TriMesh:
    """Extrude a polyline in the (x, z) plane across y, from −b to +b.

    ``half_width_m`` is one value or one per polyline point (a tapering strip: each
    segment becomes a trapezoid, which is planar).  With the polyline in travel order
    the normals point to the left of travel in (x, z), i.e. (−t_z, t_x): up for a belt
    running in +x.
    """
    p = np.asarray(points_xz, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points_xz must have shape (m, 2), got {p.shape}")
    b = np.broadcast_to(np.asarray(half_width_m, dtype=float), p.shape[:1])
    if np.any(b <= 0):
        raise ValueError("half widths must be > 0")
    return ruled_strip(name, _xz_to_xyz(p, -b), _xz_to_xyz(p, b))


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

def _fmt(values: NDArray[np.float64], fmt: str) -> str:
    return " ".join(fmt % float(v) for v in values)


def write_stl_ascii(mesh: TriMesh, path: str | Path, fmt: str = "%.9g") -> Path:
    """Write ``mesh`` as an ASCII STL file; the solid's name is ``mesh.name``.

    ``%.9g`` keeps nine significant digits: every coordinate is within half a unit
    of its ninth digit (below 0.5 nm for coordinates under 1 m, 5 nm under 10 m),
    and exactly float32-faithful.
    """
    path = Path(path)
    if not mesh.name or any(c.isspace() for c in mesh.name):
        raise ValueError(f"an STL solid name must be one word, got {mesh.name!r}")
    lines = [f"solid {mesh.name}"]
    for tri, n in zip(mesh.triangles, mesh.normals):
        lines.append(f"  facet normal {_fmt(n, fmt)}")
        lines.append("    outer loop")
        for v in tri:
            lines.append(f"      vertex {_fmt(v, fmt)}")
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append(f"endsolid {mesh.name}")
    return write_text(path, "\n".join(lines) + "\n")


def read_stl_ascii(path: str | Path) -> TriMesh:
    """Read an ASCII STL file (one solid; facet normals are ignored, as LIGGGHTS does)."""
    path = Path(path)
    name: str | None = None
    verts: list[list[float]] = []
    in_loop = False
    loop_count = 0
    for lineno, raw in enumerate(path.read_text(encoding="ascii").splitlines(), start=1):
        words = raw.split()
        if not words:
            continue
        key = words[0].lower()
        if key == "solid":
            if name is not None:
                raise ValueError(f"{path}:{lineno}: a second solid (only one per file is read)")
            name = " ".join(words[1:])
        elif key == "outer":
            in_loop, loop_count = True, 0
        elif key == "vertex":
            if not in_loop or len(words) != 4:
                raise ValueError(f"{path}:{lineno}: malformed vertex line {raw.strip()!r}")
            verts.append([float(w) for w in words[1:]])
            loop_count += 1
        elif key == "endloop":
            if loop_count != 3:
                raise ValueError(f"{path}:{lineno}: a facet with {loop_count} vertices (triangles only)")
            in_loop = False
        elif key in ("facet", "endfacet", "endsolid"):
            continue
        else:
            raise ValueError(f"{path}:{lineno}: unexpected line {raw.strip()!r}")
    if name is None:
        raise ValueError(f"{path}: not an ASCII STL file (no 'solid' line)")
    return TriMesh(name, np.asarray(verts, dtype=float).reshape(-1, 3, 3))


def write_vtk(meshes: Mapping[str, TriMesh], path: str | Path) -> Path:
    """Write all ``meshes`` into one legacy ASCII VTK POLYDATA file for ParaView.

    Cell data ``surface_id`` numbers the meshes in the mapping's order (0, 1, ...);
    the dataset's field data ``surface_names`` lists their names in that order (one
    string array, so ParaView shows which id is which), and the header line repeats
    the list.  Corners shared within a mesh are written once.
    """
    path = Path(path)
    names = list(meshes)
    for n in names:
        if not n or any(c.isspace() for c in n):
            raise ValueError(f"surface names must be one word, got {n!r}")
    points, polys, ids = [], [], []
    offset = 0
    for sid, n in enumerate(names):
        tri = meshes[n].triangles
        if len(tri) == 0:
            continue
        uniq, inverse = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
        points.append(uniq)
        polys.append(inverse.reshape(-1, 3) + offset)
        ids.append(np.full(len(tri), sid, dtype=int))
        offset += len(uniq)
    pts = np.concatenate(points) if points else np.empty((0, 3))
    cells = np.concatenate(polys) if polys else np.empty((0, 3), dtype=int)
    sids = np.concatenate(ids) if ids else np.empty(0, dtype=int)
    out = [
        "# vtk DataFile Version 3.0",
        "chute geometry: " + " ".join(f"{i}={n}" for i, n in enumerate(names)),
        "ASCII",
        "DATASET POLYDATA",
        "FIELD FieldData 1",
        f"surface_names 1 {len(names)} string",
        *names,
        f"POINTS {len(pts)} double",
        *(_fmt(p, "%.9g") for p in pts),
        f"POLYGONS {len(cells)} {4 * len(cells)}",
        *(f"3 {a} {b} {c}" for a, b, c in cells),
        f"CELL_DATA {len(cells)}",
        "SCALARS surface_id int 1",
        "LOOKUP_TABLE default",
        *(str(int(s)) for s in sids),
    ]
    return write_text(path, "\n".join(out) + "\n")
