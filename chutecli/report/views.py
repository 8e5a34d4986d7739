"""Off-screen 3-D pictures of a transfer (pyvista on VTK), as PNG bytes for the report and ``chute view``.

Three views, drawn in the case frame (x along travel, y across the belt, z up) and seen
from the side of the chute, a little above and in front:

* :func:`transfer_view`: every surface of the DEM model (hood and spoon translucent), the
  stream centroid of Roberts' model coloured by speed, and each trajectory method's
  lower and upper stream by family (the colours of the 2-D drawings); analytic streams are
  2-D, so they are drawn in the belt's centre plane y = 0.
* :func:`dem_frame_view`: the surfaces and one DEM frame, every particle coloured by speed.
* :func:`liner_map_view`: a run's per-facet liner map (``liners.vtu``, a
  triangle mesh with cell data), coloured by its first pressure or wear field.

Rendering needs no display: VTK draws into an EGL surface (Mesa's software rasteriser on
a machine without a GPU; Debian's ``libegl1``, ``libegl-mesa0`` and ``libgl1-mesa-dri``,
which ``make setup`` installs).  Asked for an X window first, VTK would try the missing X
server and print a warning before falling back to EGL; :data:`OPENGL_WINDOW` is asked for
instead unless the environment names another window class.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional, Sequence

import numpy as np

from chutecli.geometry.mesh import TriMesh, surface_grid

if TYPE_CHECKING:  # pragma: no cover
    from chutecli.analysis.dem_tables import ParticleFrame

#: The environment variable VTK reads for its render window class, and the class asked for.
OPENGL_WINDOW_ENV = "VTK_DEFAULT_OPENGL_WINDOW"
OPENGL_WINDOW = "vtkEGLRenderWindow"
#: Picture size [px] (width, height).
WINDOW_PX = (1400, 900)
#: Where the camera looks from, relative to the scene's centre (in front of the chute, to
#: the side of the stream, a little above): x along travel, −y the near side, z up.
VIEW_DIRECTION = (0.35, -1.0, 0.45)
#: Surfaces the stream is seen through are drawn translucent.
SURFACE_STYLE = {
    "hood": {"color": "#8c564b", "opacity": 0.35},
    "hood_sides": {"color": "#8c564b", "opacity": 0.15},
    "spoon": {"color": "#2a9d8f", "opacity": 0.35},
    "spoon_sides": {"color": "#2a9d8f", "opacity": 0.15},
    "pulley": {"color": "#b0b0b0", "opacity": 1.0},
}
DEFAULT_SURFACE_STYLE = {"color": "#9a9a9a", "opacity": 0.8}
#: Engine-only meshes (where particles are made and removed), not part of the chute.
HIDDEN_SURFACES = ("insert_face", "sink")
SPEED_COLOURMAP = "viridis"
#: A liner map's field drawn is the first of its cell data whose name holds one of these.
LINER_FIELDS = ("pressure", "wear", "shear", "force")


def _pyvista():
    """pyvista set up to render off screen (see the module docstring)."""
    os.environ.setdefault(OPENGL_WINDOW_ENV, OPENGL_WINDOW)
    import pyvista as pv

    pv.OFF_SCREEN = True
    return pv


def polydata(mesh: TriMesh):
    """``mesh`` as a pyvista surface (shared corners merged, as meshio writes it)."""
    pv = _pyvista()
    return pv.from_meshio(surface_grid(mesh)).extract_surface(algorithm="dataset_surface")


def _plotter(title: str):
    pv = _pyvista()
    plotter = pv.Plotter(off_screen=True, window_size=list(WINDOW_PX))
    plotter.set_background("white")
    plotter.add_text(title, position="upper_left", font_size=11, color="black")
    return plotter


def _add_surfaces(plotter, meshes: Mapping[str, TriMesh]) -> None:
    for name, mesh in meshes.items():
        if name in HIDDEN_SURFACES or len(mesh) == 0:
            continue
        style = SURFACE_STYLE.get(name, DEFAULT_SURFACE_STYLE)
        plotter.add_mesh(polydata(mesh), smooth_shading=False, **style)


def _scalar_bar(title: str) -> dict:
    return {"title": title, "color": "black", "vertical": True, "position_x": 0.88, "position_y": 0.35,
            "height": 0.55, "width": 0.05, "fmt": "%.2f", "title_font_size": 14, "label_font_size": 12}


def _png(plotter) -> bytes:
    """Frame the scene from :data:`VIEW_DIRECTION`, render, and encode the picture as PNG."""
    from PIL import Image

    plotter.view_vector(VIEW_DIRECTION, viewup=(0.0, 0.0, 1.0))
    plotter.reset_camera()
    plotter.camera.zoom(1.1)
    plotter.add_axes(color="black", line_width=2, viewport=(0.88, 0.0, 1.0, 0.15))
    image = plotter.screenshot(return_img=True)
    plotter.close()
    buf = io.BytesIO()
    Image.fromarray(np.asarray(image)).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def _on_centre_plane(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.column_stack([x, np.zeros_like(x), z])


def roberts_centroid(flow, *, with_discharge: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Roberts' stream centroid from the pulley (``with_discharge``, else from the first
    surface) to the receiving belt: points ``(n, 3)`` [m] in the centre plane and speed [m/s]
    at each; on the hood and the spoon the centroid is half the stream depth inside the arc."""
    from chutecli.physics.chute_flow import arc_point

    points, speeds = [], []

    def path(p) -> None:
        if p is not None and len(p.x_m):
            points.append(_on_centre_plane(np.asarray(p.x_m, float), np.asarray(p.z_m, float)))
            speeds.append(np.hypot(p.vx_mps, p.vz_mps))

    def zone(kind: str) -> None:
        z = getattr(flow, kind)
        arc = getattr(flow.case, kind)
        if z is None or arc is None or not len(z.theta_deg):
            return
        # continuity (depth = q / v) makes a stream near a stall deeper than the arc's radius: its
        # centroid is drawn no further in than half the radius (a depth that is not finite: on the liner)
        depth = np.asarray(z.depth_m, float)
        depth = np.where(np.isfinite(depth), np.clip(depth, 0.0, arc.radius_m), 0.0)
        xz = np.array([arc_point(kind, arc.centre_m, arc.radius_m - d / 2, t)
                       for t, d in zip(z.theta_deg, depth)]).reshape(-1, 2)
        points.append(_on_centre_plane(xz[:, 0], xz[:, 1]))
        speeds.append(np.asarray(z.v_mps, float))

    if with_discharge or (flow.hood is None and flow.spoon is None):
        path(flow.discharge)
    zone("hood")
    path(flow.free_fall)
    zone("spoon")
    path(flow.landing)
    if not points:
        return np.empty((0, 3)), np.empty(0)
    pts, sp = np.concatenate(points), np.concatenate(speeds)
    ok = np.all(np.isfinite(pts), axis=1) & np.isfinite(sp)
    return pts[ok], sp[ok]


def _tube(points: np.ndarray, radius_m: float, scalars: Optional[np.ndarray] = None):
    pv = _pyvista()
    keep = np.r_[True, np.any(np.diff(points, axis=0) != 0, axis=1)]  # a tube needs distinct points
    line = pv.lines_from_points(points[keep])
    if scalars is not None:
        line["speed [m/s]"] = np.asarray(scalars)[keep]
    return line.tube(radius=radius_m, n_sides=12)


def transfer_view(case, meshes: Mapping[str, TriMesh], flow=None, methods: Sequence = ()) -> bytes:
    """The transfer's surfaces with the analytic streams: Roberts' centroid coloured by speed
    (``flow``: a :class:`~chutecli.predict.transfer.TransferFlow`, or None) and the
    trajectory methods' lower and upper streams, each up to the first surface it meets."""
    from chutecli.report.plots import METHOD_FAMILIES, until_surface

    fc = case.feed_conveyor
    plotter = _plotter(f"{case.name}: belt {fc.belt_speed_mps:g} m/s, {fc.feed_rate_tph:g} t/h; analytic streams at y = 0")
    _add_surfaces(plotter, meshes)
    radius = 0.0025 * max(np.ptp(np.concatenate([m.vertices for m in meshes.values()]), axis=0))
    drawn: set[bool] = set()
    for res in methods:
        if not res.applicable:
            continue
        label, colour = METHOD_FAMILIES[bool(res.drag)]
        for stream in ("lower", "upper"):
            if stream in res.paths:
                x, z = until_surface(case, *(np.asarray(a, dtype=float) for a in res.paths[stream]))
                if x.size >= 2:
                    first = bool(res.drag) not in drawn
                    drawn.add(bool(res.drag))
                    plotter.add_mesh(_tube(_on_centre_plane(x, z), 0.6 * radius), color=colour,
                                     label=f"{label}: lower and upper streams" if first else None)
    if flow is not None:
        # from the first surface on: the flight onto it is the trajectory methods' (drawn above),
        # which a tube along the same path would hide
        pts, speed = roberts_centroid(flow, with_discharge=False)
        if len(pts) >= 2:
            plotter.add_mesh(_tube(pts, radius, speed), scalars="speed [m/s]", cmap=SPEED_COLOURMAP,
                             scalar_bar_args=_scalar_bar("Roberts speed [m/s]"))
            plotter.add_mesh(_tube(pts[:2], radius), color="black",
                             label="Roberts: stream centroid from the first surface, by speed")
    if drawn or flow is not None:
        plotter.add_legend(bcolor="white", border=True, size=(0.3, 0.12), loc="lower left", face="line")
    return _png(plotter)


def dem_frame_view(meshes: Mapping[str, TriMesh], frame: "ParticleFrame", title: str) -> bytes:
    """The surfaces and one DEM frame, every particle coloured by its speed."""
    pv = _pyvista()
    plotter = _plotter(title)
    _add_surfaces(plotter, meshes)
    if len(frame.points_m):
        cloud = pv.PolyData(np.asarray(frame.points_m, dtype=float))
        cloud["speed [m/s]"] = frame.speed_mps
        plotter.add_mesh(cloud, scalars="speed [m/s]", cmap=SPEED_COLOURMAP, render_points_as_spheres=True,
                         point_size=5, scalar_bar_args=_scalar_bar("particle speed [m/s]"))
    return _png(plotter)


def liner_field(grid) -> Optional[str]:
    """The cell-data field of a liner map to draw (:data:`LINER_FIELDS`), or None."""
    for key in LINER_FIELDS:
        for name in grid.cell_data.keys():
            if key in name.lower():
                return name
    return None


def liner_map_view(path: Path, title: str, meshes: Optional[Mapping[str, TriMesh]] = None) -> Optional[bytes]:
    """A run's liner map coloured by its pressure (else wear) per facet, among the run's other
    surfaces (``meshes``, faint); None when the file has no such field."""
    pv = _pyvista()
    grid = pv.read(str(path))
    field = liner_field(grid)
    if field is None:
        return None
    plotter = _plotter(title)
    for name, mesh in (meshes or {}).items():
        if name in ("feed_belt", "pulley", "receiving_belt", "skirts"):  # the liners themselves are in the map
            plotter.add_mesh(polydata(mesh), color="#bbbbbb", opacity=0.3)
    plotter.add_mesh(grid, scalars=field, preference="cell", cmap="inferno", show_edges=False,
                     scalar_bar_args=_scalar_bar(field))
    return _png(plotter)


# ---------------------------------------------------------------------------- what to draw
#: Liner maps a run folder may hold (per-facet pressure and wear), in the order looked for.
LINER_MAP_FILES = ("liners.vtu",)


@dataclass(frozen=True)
class View:
    """One picture: a file name stem, its title, the PNG and a caption saying what it shows."""

    stem: str
    title: str
    png: bytes
    caption: str


def model_meshes(case) -> dict[str, TriMesh]:
    """The surfaces of the case's DEM model, as ``chute dem render`` makes them."""
    from chutecli.geometry.transfer import transfer_meshes
    from chutecli.predict.trajectory import free_stream_reach_m

    return transfer_meshes(case, free_stream_reach_m=free_stream_reach_m(case))


def run_meshes(directory: Path) -> Optional[dict[str, TriMesh]]:
    """A run folder's own surfaces: geometry.pvd, else meshes/*.stl; None when it has neither."""
    from chutecli.dem.run import GEOMETRY_FILE
    from chutecli.geometry.mesh import read_stl, read_surfaces

    if (directory / GEOMETRY_FILE).is_file():
        return read_surfaces(directory / GEOMETRY_FILE)
    stls = sorted((directory / "meshes").glob("*.stl"))
    return {p.stem: read_stl(p) for p in stls if p.stem not in HIDDEN_SURFACES} or None


def liner_map_file(directory: Path) -> Optional[Path]:
    return next((directory / n for n in LINER_MAP_FILES if (directory / n).is_file()), None)


def dem_views(directory: Path, fallback_meshes: Optional[Mapping[str, TriMesh]] = None,
              name: str = "DEM") -> list[View]:
    """The DEM frame (the run's last dump, else its last steady frame) and the liner map of a
    run folder, each when it has one; drawn on the run's own surfaces, else on ``fallback_meshes``."""
    from chutecli.analysis.dem_tables import last_frame

    directory = Path(directory)
    out: list[View] = []
    frame = last_frame(directory)
    own = run_meshes(directory)
    meshes = own if own is not None else dict(fallback_meshes or {})
    surfaces = "the run's surfaces" if own is not None else "the compared case's surfaces (the run folder keeps none)"
    if frame is not None:
        title = f"{name}: {len(frame.points_m)} particles, {frame.source}"
        out.append(View("dem_3d", title, dem_frame_view(meshes, frame, title),
                        f"DEM frame of {directory} ({frame.source}), every particle coloured by speed; {surfaces}."))
    liners = liner_map_file(directory)
    if liners is not None:
        png = liner_map_view(liners, f"{name}: liner map ({liners.name})", meshes)
        if png is not None:
            out.append(View("liners_3d", f"{name}: liner map", png, f"Liner map {liners} per facet."))
    return out


def comparison_views(op) -> list[View]:
    """The 3-D views of one operating point of the report: the transfer with its analytic
    streams, then the DEM frame and liner map of its DEM run, when it has one."""
    case = op.case
    meshes = model_meshes(case)
    flow = op.default_flow if op.flows else None
    views = [View("transfer_3d", f"3-D view of the transfer: {case.name}",
                  transfer_view(case, meshes, flow, list(op.study.methods.values())),
                  "The DEM model's surfaces (hood and spoon translucent) with Roberts' stream centroid coloured by "
                  "speed and the trajectory methods' lower and upper streams by family, in the belt's centre plane.")]
    if op.dem is not None:
        views += dem_views(op.dem.directory, meshes, op.dem.label)
    return views


def run_views(directory: Path) -> list[View]:
    """Every 3-D view a run folder allows: the transfer with its analytic streams (from the
    case file the run keeps, ``case.yaml``), the DEM frame and the liner map.

    Raises
    ------
    RunError
        The folder holds none of a case file, particles or a liner map.
    """
    from chutecli.errors import RunError
    from chutecli.predict.trajectory import study_trajectories
    from chutecli.predict.transfer import predict_flow
    from chutecli.spec.loader import load_case

    directory = Path(directory)
    views: list[View] = []
    meshes = run_meshes(directory)
    case_file = directory / "case.yaml"
    case = load_case(case_file, check_recordings=False) if case_file.is_file() else None
    if case is not None:
        meshes = meshes if meshes is not None else model_meshes(case)
        flow = predict_flow(case) if (case.hood is not None or case.spoon is not None) else None
        methods = list(study_trajectories(case).methods.values())
        views.append(View("transfer_3d", f"3-D view of the transfer: {case.name}",
                          transfer_view(case, meshes, flow, methods),
                          "Surfaces of the run with Roberts' stream centroid by speed and the trajectory methods."))
    views += dem_views(directory, meshes, f"DEM ({directory.name})")
    if not views:
        raise RunError(directory, "nothing to draw: expected case.yaml, particles (dumps/ or particles.pvd) "
                                  "or a liner map (liners.vtu) in the run folder")
    return views
