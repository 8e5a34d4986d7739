"""Reduce a DEM run's dumps to the tables the recordings and Roberts' model produce.

* **Steady window** from the data: the mass flow through the hood and the spoon
  (particles crossing the radius at the middle of each arc between two frames; a level
  below the pulley when there is neither) is smoothed, its plateau taken from the
  run's second half, and the window starts once every section's smoothed flow stays
  within ``STEADY_TOLERANCE`` of its plateau to the end.
* **Velocity by angle** as the paper measured it: particles in the layer next to the
  liner (centre within one particle diameter of the arc; for coarse-grained parcels,
  surface within half a *physical* diameter, :mod:`chutecli.dem.coarse_graining`), between the side walls, in
  5 deg bins (:mod:`chutecli.analysis.binning`, the code that bins rig tracks), speed in
  the x-z plane (the camera's view).
* **Trajectory envelope** of the free stream: particles past the pulley's tangent
  point that have not yet touched the hood, the spoon or the receiving belt (tracked by id), upstream of where
  the stream first meets a surface (10th percentile of the first-contact x), lower and
  upper limit (1st and 99th percentile) of z per x bin; for parcels, shifted inwards by
  parcel radius minus particle radius (the centres of the outermost physical particles).
* **Mass balance**: inserted, in the domain, delivered to the sink, lost.
* **Samples kept**: the individual liner-layer samples (particle id, time, angle,
  speed) and free-stream points (id, time, x, z) behind the tables and the envelope,
  so that a rig's way of recording can be replayed on the run
  (:mod:`chutecli.analysis.synth`).  They cost a few columns more than the arrays the
  reduction holds anyway.
* **Streaming**: the dumps are read twice, one frame after the other (the flow and
  the steady window first, then the layers and the free stream), so at most two frames
  are in memory whatever the length of the run (``make bench`` measures the peak).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.analysis.binning import bin_speeds
from chutecli.constants import G
from chutecli.dem.coarse_graining import analysis_lengths
from chutecli.dem.dumps import DumpError, DumpFrame, read_series
from chutecli.dem.manifest import RunManifest, read_manifest
from chutecli.errors import EngineError, RunError
from chutecli.geometry.arcs import arc_theta
from chutecli.tables import Envelope, VelocityTable

#: Smoothed flow within this share of its plateau counts as steady.
STEADY_TOLERANCE = 0.15
#: Width of the moving average of the flow [s].
SMOOTHING_S = 0.1
#: Percentiles of z taken as the stream's lower and upper limit (robust to strays).
ENVELOPE_PERCENTILES = (1.0, 99.0)
#: The launch direction is measured over the free stream this far past the tangent point [m].
LAUNCH_WINDOW_M = 0.05
#: A run whose lost mass exceeds this share of the inserted mass is flagged.
LOST_TOLERANCE = 0.01
#: Dump columns the reduction reads.
REQUIRED_COLUMNS = ("id", "x", "y", "z", "vx", "vz", "mass")


@dataclass
class DemResult:
    directory: Path
    manifest: RunManifest
    times_s: np.ndarray
    flow_kgs: np.ndarray
    steady_from_s: float
    steady_to_s: float
    tables: dict[str, VelocityTable]
    envelope: Optional[Envelope]
    mass_balance: dict
    n_frames_used: int
    warnings: list[str] = field(default_factory=list)
    #: Per zone, every liner-layer sample of the steady window, the rows ``tables`` bins:
    #: ``id`` (particle id), ``t_s`` [s], ``theta_deg`` [deg], ``speed_mps`` [m/s].
    layer_samples: dict[str, pd.DataFrame] = field(default_factory=dict)
    #: The free-stream points the envelope is taken from (after the first-contact cut):
    #: ``id``, ``t_s`` [s], ``x_m`` [m], ``z_m`` [m]; None for a result built without them.
    free_points: Optional[pd.DataFrame] = None
    #: How the stream leaves the feed belt: the mean velocity of the free stream over the
    #: first LAUNCH_WINDOW_M past the tangent point, each sample's v_z carried back to the
    #: tangent point along its free flight (+ g Δx / v_x), as ``angle_deg`` above horizontal
    #: (the belt's own is ``belt_inclination_deg``), ``speed_mps`` and ``samples``.
    launch: Optional[dict] = None

    def velocity_frame(self) -> pd.DataFrame:
        frames = [t.to_frame() for t in self.tables.values()]
        cols = ["zone", "theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "v_std_mps", "n"]
        return pd.concat(frames, ignore_index=True)[cols] if frames else pd.DataFrame(columns=cols)

    def summary(self) -> dict:
        out = {
            "case": self.manifest.case_name,
            "run_id": self.manifest.run_id,
            "steady_window_s": [self.steady_from_s, self.steady_to_s],
            "frames_used": self.n_frames_used,
            "plateau_flow_kgs": float(np.nanmean(self.flow_kgs[(self.times_s >= self.steady_from_s)])) if self.flow_kgs.size else None,
            "feed_rate_kgs": self.manifest.mass_flow_kgs,
            "mass_balance": self.mass_balance,
            "wall_time_s": self.manifest.wall_time_s,
            "timestep_s": self.manifest.timestep_s,
            "zones": {},
            "launch": self.launch,
            "warnings": self.warnings,
        }
        for zone, t in self.tables.items():
            ok = t.valid & (t.n > 0)
            if ok.any():
                exit_i = np.flatnonzero(ok)[-1]  # tables run in flow order
                out["zones"][zone] = {
                    "exit_theta_deg": float(t.theta_deg[exit_i]),
                    "exit_v_avg_mps": float(t.v_avg_mps[exit_i]),
                    "entry_theta_deg": float(t.theta_deg[np.flatnonzero(ok)[0]]),
                    "entry_v_avg_mps": float(t.v_avg_mps[np.flatnonzero(ok)[0]]),
                    "samples": int(np.nansum(t.n)),
                }
        return out


def _moving_average(y: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or y.size < n:
        return y.copy()
    kernel = np.ones(n) / n
    return np.convolve(y, kernel, mode="same")


def steady_window(times: np.ndarray, flow: np.ndarray, smoothing_s: float = SMOOTHING_S,
                  tolerance: float = STEADY_TOLERANCE) -> tuple[float, float, float]:
    """(start, end, plateau) of the steady part of a flow-rate series.

    The plateau is the median of the smoothed flow over the series' second half; the
    window starts at the first time after which the smoothed flow never leaves
    ``plateau ± tolerance·plateau``.  Raises ValueError when there is no flow.
    """
    if times.size < 4:
        raise ValueError("too few frames to find a steady window")
    dt = float(np.median(np.diff(times)))
    smooth = _moving_average(flow, max(1, int(round(smoothing_s / dt))))
    # 'same' convolution is biased at the ends; ignore half a window at each end
    half = max(1, int(round(smoothing_s / dt / 2)))
    plateau = float(np.median(smooth[times.size // 2: times.size - half]))
    if not plateau > 0:
        raise ValueError("no flow")
    outside = np.abs(smooth[: times.size - half] - plateau) > tolerance * plateau
    idx = np.flatnonzero(outside)
    start_i = idx[-1] + 1 if idx.size else 0
    if start_i >= times.size - half - 1:
        raise ValueError("the flow never levels off")
    return float(times[start_i]), float(times[-1]), plateau


def _zone_layer(frame: DumpFrame, arc: dict, kind: str, layer_m: float):
    cx, cz = arc["centre_m"]
    x, z = frame["x"], frame["z"]
    r = np.hypot(x - cx, z - cz)
    theta = arc_theta(kind, (cx, cz), x, z)
    lo, hi = sorted((arc["theta_start_deg"], arc["theta_end_deg"]))
    inside = (r <= arc["radius_m"]) & (theta >= lo - 2.5) & (theta <= hi + 2.5) & (np.abs(frame["y"]) <= arc["width_m"] / 2)
    layer = inside & (arc["radius_m"] - r <= layer_m)
    return theta, layer, inside, r


def _arc_flows(a: DumpFrame, b: DumpFrame, arcs: dict, sections: list[str], z_level: float) -> dict[str, float]:
    """Mass [kg] crossing each section (an arc's middle, or the level z) from frame a to frame b."""
    common, ia, ib = np.intersect1d(a["id"], b["id"], assume_unique=True, return_indices=True)
    out = {name: 0.0 for name in sections}
    if common.size == 0:
        return out
    for name in sections:
        if name == "level":
            crossed = (a["z"][ia] > z_level) & (b["z"][ib] <= z_level)
        else:
            arc = arcs[name]
            mid = 0.5 * (arc["theta_start_deg"] + arc["theta_end_deg"])
            ta, _, ina, _ = _zone_layer(a, arc, name, arc["radius_m"])
            tb, _, inb, _ = _zone_layer(b, arc, name, arc["radius_m"])
            sign = 1.0 if name == "hood" else -1.0  # the hood runs towards decreasing θ
            crossed = (sign * ta[ia] > sign * mid) & (sign * tb[ib] <= sign * mid) & ina[ia] & inb[ib]
        out[name] = float(np.sum(b["mass"][ib][crossed]))
    return out


def reduce_run(directory: str | Path, *, steady_from_s: Optional[float] = None,
               layer_depth_m: Optional[float] = None) -> DemResult:
    """Read a run's dumps and reduce them (see the module docstring).

    Parameters
    ----------
    directory : a run directory (``run.json`` and ``dumps/``)
    steady_from_s : start of the steady window [s].  None (the default) finds it from the
        flow, which needs a whole dump series; given, any frames at or after it are used
        (a short or partial series, such as the frames kept of a recorded run), and the
        result's warnings say the window was given.  The free stream still needs the
        frames from the run's start (to know who has touched a surface): a series that
        starts late gets a warning that its envelope is not to be trusted.
    layer_depth_m : depth of the liner layer whose speeds are tabulated [m]; None (the
        default) is the analysis length of the run (one physical particle diameter).
        Another depth is one of the definitions recordings cannot pin down
        (benchmarks/structural_uncertainty.py).
    """
    directory = Path(directory)
    manifest = read_manifest(directory, kind="transfer")
    if manifest.status == "failed":
        raise RunError(directory / "run.json", f"the run failed ({manifest.failure}): nothing to analyse")
    dt = manifest.timestep_s
    d_parcel = float(max(manifest.particle_diameters_m))
    # runs recorded before coarse-graining have no physical diameters: their parcels are the particles
    lengths = analysis_lengths(float(max(manifest.physical_particle_diameters_m or [d_parcel])), d_parcel)
    d = lengths.physical_diameter_m
    arcs = {kind: arc.model_dump() for kind, arc in manifest.arcs.items()}

    # --- pass 1: flow through each arc's middle (or a level below the pulley), particles
    # crossing it between frames; steady once every one of them has levelled off
    sections = list(arcs) or ["level"]
    z_level = -0.3 - manifest.belt_radius_m
    time_list: list[float] = []
    flow_lists: dict[str, list[float]] = {name: [] for name in sections}
    previous: Optional[DumpFrame] = None
    last_mass = 0.0
    for frame in read_series(directory / "dumps"):
        _check_frame(frame)
        time_list.append(frame.timestep * dt)
        crossed = (_arc_flows(previous, frame, arcs, sections, z_level) if previous is not None
                   else dict.fromkeys(sections, 0.0))
        for name in sections:
            span = time_list[-1] - time_list[-2] if len(time_list) > 1 else 1.0
            flow_lists[name].append(crossed[name] / span)
        last_mass = float(np.sum(frame["mass"])) if frame.n_atoms else 0.0
        previous = frame
    del previous
    times = np.array(time_list)
    if times.size < (4 if steady_from_s is None else 1):
        raise RunError(directory / "dumps", f"{times.size} dump frame(s); a run needs "
                       f"{'4 or more' if steady_from_s is None else 'one or more'} to be analysed")
    flows = {name: np.array(v) for name, v in flow_lists.items()}
    flow_zone = sections[0]
    warnings: list[str] = []
    if steady_from_s is None:
        t0, plateaus = 0.0, {}
        for name in sections:
            try:
                start, t1, plateaus[name] = steady_window(times, flows[name])
            except ValueError as exc:
                where = f"the {name}" if name != "level" else f"z = {z_level:.2f} m"
                raise EngineError(f"{directory}: the stream never reaches a steady flow through {where} ({exc}); "
                                  "run longer (dem.duration_s) or check the geometry") from None
            t0 = max(t0, start)
        flow, plateau = flows[flow_zone], plateaus[flow_zone]
        feed = manifest.mass_flow_kgs
        if feed and abs(plateau - feed) > 0.1 * feed:
            warnings.append(f"steady flow through the {flow_zone} is {plateau:.3f} kg/s against a feed of {feed:.3f} kg/s")
    else:
        if not np.any(times >= steady_from_s):
            raise EngineError(f"{directory}: no dump frame at or after the given steady start {steady_from_s:g} s "
                              f"(the last is at {times[-1]:g} s)")
        t0, t1, flow = float(steady_from_s), float(times[-1]), flows[flow_zone]
        warnings.append(f"steady window given from {t0:g} s, not found from the flow")
        interval = float(manifest.dump_every) * dt
        if interval > 0 and times[0] > 1.5 * interval:
            # Who has touched a surface is known only from the frames seen: without the
            # run's start, strays that left the hood earlier pass for free stream.
            warnings.append(f"the dump series starts at {times[0]:.3g} s, not at the run's start: particles that met "
                            "a surface before it count as free stream, so the envelope is not to be trusted")

    # --- liner layers and the free stream, over the steady window
    thetas: dict[str, list] = {k: [] for k in arcs}
    speeds: dict[str, list] = {k: [] for k in arcs}
    layer_ids: dict[str, list] = {k: [] for k in arcs}
    layer_t: dict[str, list] = {k: [] for k in arcs}
    touched = np.array([], dtype=float)  # ids that have met a surface, sorted
    first_contact_x: list = []
    env_x, env_z, env_id, env_t = [], [], [], []
    beta = math.radians(manifest.inclination_deg)
    x_tangent = -manifest.belt_radius_m * math.sin(beta)
    used = 0
    receiving_z = manifest.receiving_surface_z_m
    launch_sum = np.zeros(3)  # sum of vx, sum of vz, count
    # --- pass 2: liner layers and the free stream, one frame at a time
    for f in read_series(directory / "dumps"):
        t = f.timestep * dt
        ids = f["id"]
        near = np.zeros(ids.size, dtype=bool)
        for kind, arc in arcs.items():
            theta, layer, inside, r = _zone_layer(f, arc, kind, layer_depth_m or lengths.layer_m)
            near |= inside & (arc["radius_m"] - r <= lengths.near_m)
            if t >= t0:
                speed = np.hypot(f["vx"], f["vz"])[layer]
                thetas[kind].append(theta[layer])
                speeds[kind].append(speed)
                layer_ids[kind].append(ids[layer])
                layer_t[kind].append(np.full(speed.size, t))
        was_touched = np.isin(ids, touched, assume_unique=True)
        if arcs and near.any():
            fresh = near & ~was_touched
            first_contact_x.append(f["x"][fresh])
            touched = np.union1d(touched, ids[fresh])
            was_touched |= fresh
        if receiving_z is not None:
            # Landed on the receiving belt (or below it): no longer free stream, even if it
            # bounces up again.  A thick stream's outer particles never come near the
            # liner, so without this they would pass for free stream on the belt.
            landed = (f["z"] <= receiving_z + lengths.near_m) & ~was_touched
            if not arcs:
                # a hoodless run's stream ends where it lands, as a transfer's ends at the hood
                first_contact_x.append(f["x"][landed])
            touched = np.union1d(touched, ids[landed])
            was_touched |= landed
        if t >= t0:
            used += 1
            free = (f["x"] > x_tangent + d) & ~was_touched
            env_x.append(f["x"][free])
            env_z.append(f["z"][free])
            env_id.append(ids[free])
            env_t.append(np.full(env_x[-1].size, t))
            launching = free & (f["x"] <= x_tangent + d + LAUNCH_WINDOW_M) & (f["vx"] > 0)
            vx_l = f["vx"][launching]
            # back to the tangent point along the free flight: gravity has taken g (x - x_t) / v_x off v_z
            vz_l = f["vz"][launching] + G * (f["x"][launching] - x_tangent) / vx_l
            launch_sum += np.array([vx_l.sum(), vz_l.sum(), launching.sum()])

    tables, layer_samples = {}, {}
    for kind, arc in arcs.items():
        th = np.concatenate(thetas[kind]) if thetas[kind] else np.array([])
        sp = np.concatenate(speeds[kind]) if speeds[kind] else np.array([])
        tables[kind] = bin_speeds(kind, th, sp, theta_range_deg=(arc["theta_start_deg"], arc["theta_end_deg"]),
                                  source=str(directory))
        layer_samples[kind] = pd.DataFrame({
            "id": _ints(layer_ids[kind]), "t_s": _floats(layer_t[kind]), "theta_deg": th, "speed_mps": sp})
        if th.size == 0:
            warnings.append(f"no particles rode the {kind} in the steady window")
    ex = np.concatenate(env_x) if env_x else np.array([])
    ez = np.concatenate(env_z) if env_z else np.array([])
    eid, et = _ints(env_id), _floats(env_t)
    if first_contact_x:
        # The free stream ends where it meets the first surface: strays that fall clear
        # of the hood (or bounce off it unseen) would otherwise widen the envelope.
        x_cut = float(np.percentile(np.concatenate(first_contact_x), 10))
        keep = ex < x_cut
        ez, ex, eid, et = ez[keep], ex[keep], eid[keep], et[keep]
    envelope = _envelope(ex, ez, d, str(directory), edge_offset_m=lengths.edge_offset_m)
    free_points = pd.DataFrame({"id": eid, "t_s": et, "x_m": ex, "z_m": ez})

    in_domain = last_mass
    inserted = float(manifest.inserted_kg or 0.0)
    delivered = float(manifest.delivered_kg or 0.0)
    lost = inserted - in_domain - delivered
    balance = {"inserted_kg": inserted, "in_domain_kg": in_domain, "delivered_kg": delivered, "lost_kg": lost,
               "lost_share": lost / inserted if inserted > 0 else None}
    if inserted > 0 and lost > LOST_TOLERANCE * inserted:
        warnings.append(f"{lost:.3f} kg ({100 * lost / inserted:.1f} %) of the inserted mass left the domain "
                        "outside the sink: particles lost")
    launch = None
    if launch_sum[2] > 0:
        vx, vz = launch_sum[:2] / launch_sum[2]
        launch = {"angle_deg": math.degrees(math.atan2(vz, vx)), "speed_mps": math.hypot(vx, vz),
                  "samples": int(launch_sum[2]), "belt_inclination_deg": float(manifest.inclination_deg)}
    return DemResult(directory, manifest, times, flow, t0, t1, tables, envelope, balance, used, warnings, launch=launch,
                     layer_samples=layer_samples, free_points=free_points)


def _check_frame(frame: DumpFrame) -> None:
    """A frame the reduction can use: its columns present, each particle once."""
    for name in REQUIRED_COLUMNS:
        frame[name]  # a DumpError naming the file, the header line and the columns it has
    ids = frame["id"]
    if ids.size and np.unique(ids).size != ids.size:
        raise DumpError(frame.source, f"frame at step {frame.timestep} lists a particle id twice", frame.header_line)


def _ints(parts: list) -> np.ndarray:
    """Concatenated particle ids (dumps write them as floats) as integers."""
    return np.concatenate(parts).astype(np.int64) if parts else np.array([], dtype=np.int64)


def _floats(parts: list) -> np.ndarray:
    return np.concatenate(parts).astype(float) if parts else np.array([], dtype=float)


def _envelope(x: np.ndarray, z: np.ndarray, d: float, source: str, *, edge_offset_m: float = 0.0) -> Optional[Envelope]:
    """Lower and upper limit of the stream per x bin of 2 d (at least 10 mm).

    ``edge_offset_m`` moves each limit outwards: the outermost physical particle's
    centre lies that much further out than the centre of the parcel standing for it."""
    if x.size < 20:
        return None
    width = max(2 * d, 0.01)
    edges = np.arange(np.floor(x.min() / width) * width, x.max() + width, width)
    idx = np.digitize(x, edges) - 1
    xs, lo, hi = [], [], []
    for i in np.unique(idx):
        zz = z[idx == i]
        if zz.size < 10:  # too few samples for a percentile
            continue
        xs.append(0.5 * (edges[i] + edges[i + 1]))
        lo.append(np.percentile(zz, ENVELOPE_PERCENTILES[0]) - edge_offset_m)
        hi.append(np.percentile(zz, ENVELOPE_PERCENTILES[1]) + edge_offset_m)
    if not xs:
        return None
    return Envelope(np.array(xs), np.array(lo), np.array(hi), source=source)


def write_particles_vtk(frame: DumpFrame, path: Path) -> Path:
    """One dump frame as a legacy VTK point cloud (positions, velocity, radius, type)."""
    n = frame.n_atoms
    pts = np.column_stack([frame["x"], frame["y"], frame["z"]]) if n else np.empty((0, 3))
    vel = np.column_stack([frame["vx"], frame["vy"], frame["vz"]]) if n else np.empty((0, 3))
    with open(path, "w") as fh:
        fh.write("# vtk DataFile Version 3.0\nchute DEM particles\nASCII\nDATASET POLYDATA\n")
        fh.write(f"POINTS {n} double\n")
        np.savetxt(fh, pts, fmt="%.7g")
        fh.write(f"VERTICES {n} {2 * n}\n")
        np.savetxt(fh, np.column_stack([np.ones(n, int), np.arange(n)]), fmt="%d")
        fh.write(f"POINT_DATA {n}\nVECTORS velocity double\n")
        np.savetxt(fh, vel, fmt="%.7g")
        for name in ("radius", "type", "id"):
            if name in frame.columns:
                fh.write(f"SCALARS {name} double 1\nLOOKUP_TABLE default\n")
                np.savetxt(fh, frame[name], fmt="%.7g")
    return path
