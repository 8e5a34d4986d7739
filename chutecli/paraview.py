"""The files a run leaves for ParaView: VTU datasets, gathered by ``.pvd`` collections.

* ``geometry.pvd`` + ``geometry/<surface>.vtu``: every surface of the model, one block each
  (written by :func:`chutecli.geometry.mesh.write_surfaces`).
* ``particles.pvd`` + ``particles/particles_<step>.vtu``: the steady frames of a DEM run as a
  time series (ParaView's time slider steps through the steady window), each a point cloud
  with named point data (:data:`PARTICLE_POINT_DATA`).

A ``.pvd`` is ParaView's collection index, a few lines of XML naming VTU files (by time step
or by part).  meshio writes the particle datasets; the surfaces' are ASCII VTU written here
(:func:`triangle_vtu_text`), so that rendering a deck does not import meshio.  Whatever a ``.pvd``
names must be a plain relative path inside its folder: a collection that points elsewhere is
refused, not followed.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Mapping, Optional, Sequence

import numpy as np

from chutecli.errors import RunError
from chutecli.io import atomic_write

if TYPE_CHECKING:  # meshio is imported where it is used: 60 ms of CPU that chute dem run need not pay
    import meshio

__all__ = [
    "PARTICLES_DIR",
    "PARTICLES_SERIES",
    "ZONE_CODES",
    "PARTICLE_POINT_DATA",
    "write_pvd",
    "read_pvd",
    "particle_grid",
    "write_particles",
    "read_particles",
]

#: A DEM run's steady frames: the folder of VTU files and the series naming them.
PARTICLES_DIR = "particles"
PARTICLES_SERIES = "particles.pvd"
#: The ``zone`` point data of a particle: where its centre is (the reduction's liner zones).
ZONE_CODES = {"elsewhere": 0, "hood": 1, "spoon": 2}
#: The point data of every particle file, with their units.
PARTICLE_POINT_DATA = {
    "velocity": "m/s (vector)", "speed": "m/s", "radius": "m", "id": "-", "type": "- (when dumped)",
    "zone": "-, ZONE_CODES", "layer": "1 in the liner layer the velocity tables sample, else 0",
}


def _entry_path(folder: Path, file: str, pvd: Path) -> Path:
    rel = PurePosixPath(file)
    if rel.is_absolute() or ".." in rel.parts or not rel.parts:
        raise ValueError(f"{pvd}: DataSet file {file!r} is not a path inside {folder}")
    return folder.joinpath(*rel.parts)


def write_pvd(path: str | Path, datasets: Sequence[Mapping[str, object]]) -> Path:
    """A ParaView collection: one ``<DataSet>`` per mapping, its keys the attributes
    (``file`` relative to the ``.pvd``; ``timestep`` [s] for a series, ``part`` and ``name``
    for blocks)."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for d in datasets:
        ET.SubElement(coll, "DataSet", {k: (repr(float(v)) if isinstance(v, float) else str(v)) for k, v in d.items()})
    ET.indent(root)
    text = ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
    return atomic_write(Path(path), lambda p: p.write_text(text, encoding="utf-8"))


def read_pvd(path: str | Path) -> list[dict[str, object]]:
    """The ``<DataSet>`` attributes of a ``.pvd``, in file order, each with ``path`` (the file,
    resolved beside the ``.pvd``) and ``timestep`` as a float where given."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not a ParaView collection ({exc})") from None
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise ValueError(f"{path}: not a ParaView collection (root {root.tag} type={root.get('type')!r})")
    out: list[dict[str, object]] = []
    for ds in root.iter("DataSet"):
        entry: dict[str, object] = dict(ds.attrib)
        if "file" not in entry:
            raise ValueError(f"{path}: a DataSet without a file")
        entry["path"] = _entry_path(path.parent, str(entry["file"]), path)
        if "timestep" in entry:
            entry["timestep"] = float(entry["timestep"])  # type: ignore[arg-type]
        out.append(entry)
    return out


#: Particle positions and fields are stored as float32: a text dump carries 6 significant
#: digits, float32 holds 7, and a frame takes half the room.
PARTICLE_FLOAT = np.float32


#: VTK's cell type of a triangle.
VTK_TRIANGLE = 5
#: VTK XML type names of the numpy dtypes a surface VTU holds.
_VTK_TYPES = {"f8": "Float64", "f4": "Float32", "i8": "Int64", "i4": "Int32", "u1": "UInt8"}


def _vtk_array(values: np.ndarray, name: Optional[str] = None) -> str:
    """One ASCII ``<DataArray>``: floats as their shortest round-trip repr (exact), integers as integers."""
    a = np.asarray(values)
    comps = f' NumberOfComponents="{a.shape[1]}"' if a.ndim == 2 else ""  # none for one value a cell, as meshio writes
    text = " ".join(map(repr if a.dtype.kind == "f" else str, a.ravel().tolist()))
    named = f' Name="{name}"' if name else ""
    return (f'<DataArray type="{_VTK_TYPES[a.dtype.str[1:]]}"{named}{comps} format="ascii">'
            f"{text}</DataArray>\n")


def triangle_vtu_text(points: np.ndarray, triangles: np.ndarray, cell_data: Mapping[str, np.ndarray]) -> str:
    """An unstructured grid of triangles as ASCII VTU (VTK XML) text, without meshio: ``points`` (n, 3) [m],
    ``triangles`` (m, 3) point indices, ``cell_data`` one array (m,) or (m, k) per name.  ParaView and
    :func:`meshio.vtu.read` read it; every float is written exactly."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    m = len(triangles)
    cells = (_vtk_array(triangles.ravel(), "connectivity")
             + _vtk_array(np.arange(3, 3 * m + 1, 3, dtype=np.int64), "offsets")
             + _vtk_array(np.full(m, VTK_TRIANGLE, dtype=np.uint8), "types"))
    data = "".join(_vtk_array(np.asarray(v), k) for k, v in cell_data.items())
    return ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
            f'<UnstructuredGrid>\n<Piece NumberOfPoints="{len(points)}" NumberOfCells="{m}">\n'
            f"<Points>\n{_vtk_array(points)}</Points>\n<Cells>\n{cells}</Cells>\n<CellData>\n{data}</CellData>\n"
            "</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")


def particle_grid(points: np.ndarray, point_data: Mapping[str, np.ndarray]) -> meshio.Mesh:
    """A point cloud (one VTK vertex per particle) with its named point data (floats as float32)."""
    import meshio

    n = len(points)
    data = {k: (np.asarray(v, dtype=PARTICLE_FLOAT) if np.asarray(v).dtype.kind == "f" else np.asarray(v))
            for k, v in point_data.items()}
    return meshio.Mesh(np.asarray(points, dtype=PARTICLE_FLOAT).reshape(n, 3),
                       [("vertex", np.arange(n).reshape(-1, 1))], point_data=data)


def write_particles(path: str | Path, frame, *, zone: Optional[np.ndarray] = None,
                    layer: Optional[np.ndarray] = None) -> Path:
    """One dump frame as a VTU point cloud: ``velocity``, ``speed`` and the dump's ``radius``,
    ``id`` and ``type`` where it has them; ``zone`` and ``layer`` when given (per particle)."""
    n = frame.n_atoms
    pts = np.column_stack([frame["x"], frame["y"], frame["z"]]) if n else np.empty((0, 3))
    vel = np.column_stack([frame["vx"], frame["vy"], frame["vz"]]) if n else np.empty((0, 3))
    data: dict[str, np.ndarray] = {"velocity": vel, "speed": np.linalg.norm(vel, axis=1)}
    for name, dtype in (("radius", float), ("id", np.int64), ("type", np.int32)):
        if name in frame.columns:
            data[name] = np.asarray(frame[name]).astype(dtype)
    if zone is not None:
        data["zone"] = np.asarray(zone, dtype=np.int32)
    if layer is not None:
        data["layer"] = np.asarray(layer, dtype=np.int32)
    import meshio

    grid = particle_grid(pts, data)
    return atomic_write(Path(path), lambda p: meshio.write(p, grid, file_format="vtu"))


def read_particles(path: str | Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Positions ``(n, 3)`` [m] and point data of a particle VTU.

    Raises
    ------
    RunError
        The file is not a VTU point cloud meshio can read.
    """
    import meshio

    path = Path(path)
    try:
        m = meshio.vtu.read(str(path))
    except Exception as exc:  # noqa: BLE001 - meshio's parsers raise what their libraries raise (zlib, base64, XML)
        raise RunError(path, f"not a particle VTU file ({exc})") from None
    return np.asarray(m.points, dtype=float), {k: np.asarray(v) for k, v in m.point_data.items()}
