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
from chutecli.dem.coarse_graining import AnalysisLengths, analysis_lengths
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
#: Fewest frames in which a steady window can be found from the flow.
MIN_FRAMES_FOR_STEADY_WINDOW = 4
#: A hoodless run's flow is measured through the level this far below the pulley's bottom [m].
LEVEL_BELOW_PULLEY_M = 0.3
#: A steady flow further than this share from the feed rate is flagged.
FEED_MISMATCH_SHARE = 0.1
#: A given-window series whose first frame is later than this many dump intervals did not start with the run.
LATE_START_DUMP_INTERVALS = 1.5
#: The liner zone reaches this far past the arc's ends [deg] (half a 5 deg bin).
ARC_MARGIN_DEG = 2.5
#: The free stream ends at this percentile of the x where particles first meet a surface.
FIRST_CONTACT_PERCENTILE = 10
#: Envelope bins are this many particle diameters wide, and at least ENVELOPE_MIN_BIN_M [m].
ENVELOPE_BIN_DIAMETERS = 2
ENVELOPE_MIN_BIN_M = 0.01
#: Fewest free-stream points for an envelope, and per bin for its percentiles.
ENVELOPE_MIN_POINTS = 20
ENVELOPE_MIN_BIN_POINTS = 10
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
    #: The liner maps (:class:`chutecli.analysis.liners.LinerMaps`), set when the outputs are written.
    liners: Optional[object] = None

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
        if self.liners is not None:
            out["liners"] = self.liners.summary()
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
    inside = (r <= arc["radius_m"]) & (theta >= lo - ARC_MARGIN_DEG) & (theta <= hi + ARC_MARGIN_DEG) & (np.abs(frame["y"]) <= arc["width_m"] / 2)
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


@dataclass
class _RunFrame:
    """What the two passes need to know of a run: its manifest and the places they measure at."""
    directory: Path
    manifest: RunManifest
    timestep_s: float
    lengths: AnalysisLengths
    arcs: dict[str, dict]
    #: The sections the flow is measured through: each arc's middle, or the level below the pulley.
    sections: list[str]
    level_z_m: float
    tangent_x_m: float

    @property
    def dumps(self) -> Path:
        return self.directory / "dumps"


@dataclass
class _FlowSeries:
    """Pass 1: frame times [s], mass flow [kg/s] through each section, the mass in the last frame [kg]."""
    times_s: np.ndarray
    flows_kgs: dict[str, np.ndarray]
    last_mass_kg: float


@dataclass
class _Window:
    start_s: float
    end_s: float
    flow_kgs: np.ndarray  # the flow reported with the result (through the first section)


@dataclass
class _LayerPass:
    """Pass 2, as the frames come: liner-layer samples per zone, free-stream points, launch sums."""
    thetas: dict[str, list]
    speeds: dict[str, list]
    ids: dict[str, list]
    times: dict[str, list]
    first_contact_x: list = field(default_factory=list)
    free_x: list = field(default_factory=list)
    free_z: list = field(default_factory=list)
    free_id: list = field(default_factory=list)
    free_t: list = field(default_factory=list)
    launch_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))  # sum of vx, sum of vz, count
    frames_used: int = 0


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
    run = _run_frame(Path(directory))
    series = _flow_pass(run)
    _check_frame_count(run, series, steady_from_s)
    warnings: list[str] = []
    if steady_from_s is None:
        window = _found_window(run, series, warnings)
    else:
        window = _given_window(run, series, steady_from_s, warnings)
    layers = _layer_pass(run, window.start_s, layer_depth_m or run.lengths.layer_m)
    tables, layer_samples = _liner_tables(run, layers, warnings)
    envelope, free_points = _free_stream(run, layers)
    balance = _mass_balance(run.manifest, series.last_mass_kg, warnings)
    return DemResult(run.directory, run.manifest, series.times_s, window.flow_kgs, window.start_s, window.end_s,
                     tables, envelope, balance, layers.frames_used, warnings, launch=_launch(run.manifest, layers),
                     layer_samples=layer_samples, free_points=free_points)


def _run_frame(directory: Path) -> _RunFrame:
    """The run's manifest (a failed run is an error) and the lengths and places measured at."""
    manifest = read_manifest(directory, kind="transfer")
    if manifest.status == "failed":
        raise RunError(directory / "run.json", f"the run failed ({manifest.failure}): nothing to analyse")
    d_parcel = float(max(manifest.particle_diameters_m))
    # runs recorded before coarse-graining have no physical diameters: their parcels are the particles
    lengths = analysis_lengths(float(max(manifest.physical_particle_diameters_m or [d_parcel])), d_parcel)
    arcs = {kind: arc.model_dump() for kind, arc in manifest.arcs.items()}
    beta = math.radians(manifest.inclination_deg)
    return _RunFrame(directory=directory, manifest=manifest, timestep_s=manifest.timestep_s, lengths=lengths,
                     arcs=arcs, sections=list(arcs) or ["level"],
                     level_z_m=-LEVEL_BELOW_PULLEY_M - manifest.belt_radius_m,
                     tangent_x_m=-manifest.belt_radius_m * math.sin(beta))


def _flow_pass(run: _RunFrame) -> _FlowSeries:
    """Pass 1: the flow through each section, from the particles crossing it between frames."""
    time_list: list[float] = []
    flow_lists: dict[str, list[float]] = {name: [] for name in run.sections}
    previous: Optional[DumpFrame] = None
    last_mass = 0.0
    for frame in read_series(run.dumps):
        _check_frame(frame)
        time_list.append(frame.timestep * run.timestep_s)
        crossed = (_arc_flows(previous, frame, run.arcs, run.sections, run.level_z_m) if previous is not None
                   else dict.fromkeys(run.sections, 0.0))
        for name in run.sections:
            span = time_list[-1] - time_list[-2] if len(time_list) > 1 else 1.0
            flow_lists[name].append(crossed[name] / span)
        last_mass = float(np.sum(frame["mass"])) if frame.n_atoms else 0.0
        previous = frame  # only the previous frame is held: the series streams
    return _FlowSeries(np.array(time_list), {name: np.array(v) for name, v in flow_lists.items()}, last_mass)


def _check_frame_count(run: _RunFrame, series: _FlowSeries, steady_from_s: Optional[float]) -> None:
    needed = MIN_FRAMES_FOR_STEADY_WINDOW if steady_from_s is None else 1
    if series.times_s.size < needed:
        raise RunError(run.dumps, f"{series.times_s.size} dump frame(s); a run needs "
                       f"{f'{needed} or more' if steady_from_s is None else 'one or more'} to be analysed")


def _found_window(run: _RunFrame, series: _FlowSeries, warnings: list[str]) -> _Window:
    """The steady window from the flow: it starts once every section has levelled off."""
    t0, plateaus = 0.0, {}
    for name in run.sections:
        try:
            start, t1, plateaus[name] = steady_window(series.times_s, series.flows_kgs[name])
        except ValueError as exc:
            where = f"the {name}" if name != "level" else f"z = {run.level_z_m:.2f} m"
            raise EngineError(f"{run.directory}: the stream never reaches a steady flow through {where} ({exc}); "
                              "run longer (dem.duration_s) or check the geometry") from None
        t0 = max(t0, start)
    flow_zone = run.sections[0]
    plateau, feed = plateaus[flow_zone], run.manifest.mass_flow_kgs
    if feed and abs(plateau - feed) > FEED_MISMATCH_SHARE * feed:
        warnings.append(f"steady flow through the {flow_zone} is {plateau:.3f} kg/s against a feed of {feed:.3f} kg/s")
    return _Window(t0, t1, series.flows_kgs[flow_zone])


def _given_window(run: _RunFrame, series: _FlowSeries, steady_from_s: float, warnings: list[str]) -> _Window:
    """The steady window from the caller's start to the last frame."""
    times = series.times_s
    if not np.any(times >= steady_from_s):
        raise EngineError(f"{run.directory}: no dump frame at or after the given steady start {steady_from_s:g} s "
                          f"(the last is at {times[-1]:g} s)")
    window = _Window(float(steady_from_s), float(times[-1]), series.flows_kgs[run.sections[0]])
    warnings.append(f"steady window given from {window.start_s:g} s, not found from the flow")
    interval = float(run.manifest.dump_every) * run.timestep_s
    if interval > 0 and times[0] > LATE_START_DUMP_INTERVALS * interval:
        # Who has touched a surface is known only from the frames seen: without the
        # run's start, strays that left the hood earlier pass for free stream.
        warnings.append(f"the dump series starts at {times[0]:.3g} s, not at the run's start: particles that met "
                        "a surface before it count as free stream, so the envelope is not to be trusted")
    return window


def _layer_pass(run: _RunFrame, t0: float, layer_m: float) -> _LayerPass:
    """Pass 2: the liner layers and the free stream over the steady window, one frame at a time.

    Every frame is read (from the run's start) to follow who has touched a surface; only
    those at or after ``t0`` give samples."""
    arcs, lengths = run.arcs, run.lengths
    acc = _LayerPass({k: [] for k in arcs}, {k: [] for k in arcs}, {k: [] for k in arcs}, {k: [] for k in arcs})
    touched = np.array([], dtype=float)  # ids that have met a surface, sorted
    receiving_z = run.manifest.receiving_surface_z_m
    free_from_x = run.tangent_x_m + lengths.physical_diameter_m
    for f in read_series(run.dumps):
        t = f.timestep * run.timestep_s
        ids = f["id"]
        near = np.zeros(ids.size, dtype=bool)
        for kind, arc in arcs.items():
            theta, layer, inside, r = _zone_layer(f, arc, kind, layer_m)
            near |= inside & (arc["radius_m"] - r <= lengths.near_m)
            if t >= t0:
                speed = np.hypot(f["vx"], f["vz"])[layer]
                acc.thetas[kind].append(theta[layer])
                acc.speeds[kind].append(speed)
                acc.ids[kind].append(ids[layer])
                acc.times[kind].append(np.full(speed.size, t))
        was_touched = np.isin(ids, touched, assume_unique=True)
        if arcs and near.any():
            fresh = near & ~was_touched
            acc.first_contact_x.append(f["x"][fresh])
            touched = np.union1d(touched, ids[fresh])
            was_touched |= fresh
        if receiving_z is not None:
            # Landed on the receiving belt (or below it): no longer free stream, even if it
            # bounces up again.  A thick stream's outer particles never come near the
            # liner, so without this they would pass for free stream on the belt.
            landed = (f["z"] <= receiving_z + lengths.near_m) & ~was_touched
            if not arcs:
                # a hoodless run's stream ends where it lands, as a transfer's ends at the hood
                acc.first_contact_x.append(f["x"][landed])
            touched = np.union1d(touched, ids[landed])
            was_touched |= landed
        if t >= t0:
            acc.frames_used += 1
            free = (f["x"] > free_from_x) & ~was_touched
            acc.free_x.append(f["x"][free])
            acc.free_z.append(f["z"][free])
            acc.free_id.append(ids[free])
            acc.free_t.append(np.full(acc.free_x[-1].size, t))
            launching = free & (f["x"] <= free_from_x + LAUNCH_WINDOW_M) & (f["vx"] > 0)
            vx_l = f["vx"][launching]
            # back to the tangent point along the free flight: gravity has taken g (x - x_t) / v_x off v_z
            vz_l = f["vz"][launching] + G * (f["x"][launching] - run.tangent_x_m) / vx_l
            acc.launch_sum += np.array([vx_l.sum(), vz_l.sum(), launching.sum()])
    return acc


def _liner_tables(run: _RunFrame, layers: _LayerPass,
                  warnings: list[str]) -> tuple[dict[str, VelocityTable], dict[str, pd.DataFrame]]:
    """Per zone, the binned velocity table and the samples behind it."""
    tables, layer_samples = {}, {}
    for kind, arc in run.arcs.items():
        th = np.concatenate(layers.thetas[kind]) if layers.thetas[kind] else np.array([])
        sp = np.concatenate(layers.speeds[kind]) if layers.speeds[kind] else np.array([])
        tables[kind] = bin_speeds(kind, th, sp, theta_range_deg=(arc["theta_start_deg"], arc["theta_end_deg"]),
                                  source=str(run.directory))
        layer_samples[kind] = pd.DataFrame({
            "id": _ints(layers.ids[kind]), "t_s": _floats(layers.times[kind]), "theta_deg": th, "speed_mps": sp})
        if th.size == 0:
            warnings.append(f"no particles rode the {kind} in the steady window")
    return tables, layer_samples


def _free_stream(run: _RunFrame, layers: _LayerPass) -> tuple[Optional[Envelope], pd.DataFrame]:
    """The envelope of the free stream upstream of its first contact, and the points it is taken from."""
    ex = np.concatenate(layers.free_x) if layers.free_x else np.array([])
    ez = np.concatenate(layers.free_z) if layers.free_z else np.array([])
    eid, et = _ints(layers.free_id), _floats(layers.free_t)
    if layers.first_contact_x:
        # The free stream ends where it meets the first surface: strays that fall clear
        # of the hood (or bounce off it unseen) would otherwise widen the envelope.
        x_cut = float(np.percentile(np.concatenate(layers.first_contact_x), FIRST_CONTACT_PERCENTILE))
        keep = ex < x_cut
        ez, ex, eid, et = ez[keep], ex[keep], eid[keep], et[keep]
    envelope = _envelope(ex, ez, run.lengths.physical_diameter_m, str(run.directory),
                         edge_offset_m=run.lengths.edge_offset_m)
    return envelope, pd.DataFrame({"id": eid, "t_s": et, "x_m": ex, "z_m": ez})


def _mass_balance(manifest: RunManifest, in_domain_kg: float, warnings: list[str]) -> dict:
    """Inserted, in the domain (the last frame), delivered to the sink and lost [kg]."""
    inserted = float(manifest.inserted_kg or 0.0)
    delivered = float(manifest.delivered_kg or 0.0)
    lost = inserted - in_domain_kg - delivered
    if inserted > 0 and lost > LOST_TOLERANCE * inserted:
        warnings.append(f"{lost:.3f} kg ({100 * lost / inserted:.1f} %) of the inserted mass left the domain "
                        "outside the sink: particles lost")
    return {"inserted_kg": inserted, "in_domain_kg": in_domain_kg, "delivered_kg": delivered, "lost_kg": lost,
            "lost_share": lost / inserted if inserted > 0 else None}


def _launch(manifest: RunManifest, layers: _LayerPass) -> Optional[dict]:
    """The mean launch velocity of the free stream (DemResult.launch); None without samples."""
    if not layers.launch_sum[2] > 0:
        return None
    vx, vz = layers.launch_sum[:2] / layers.launch_sum[2]
    return {"angle_deg": math.degrees(math.atan2(vz, vx)), "speed_mps": math.hypot(vx, vz),
            "samples": int(layers.launch_sum[2]), "belt_inclination_deg": float(manifest.inclination_deg)}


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
    """Lower and upper limit of the stream per x bin of ENVELOPE_BIN_DIAMETERS d (at least ENVELOPE_MIN_BIN_M).

    ``edge_offset_m`` moves each limit outwards: the outermost physical particle's
    centre lies that much further out than the centre of the parcel standing for it."""
    if x.size < ENVELOPE_MIN_POINTS:
        return None
    width = max(ENVELOPE_BIN_DIAMETERS * d, ENVELOPE_MIN_BIN_M)
    edges = np.arange(np.floor(x.min() / width) * width, x.max() + width, width)
    idx = np.digitize(x, edges) - 1
    xs, lo, hi = [], [], []
    for i in np.unique(idx):
        zz = z[idx == i]
        if zz.size < ENVELOPE_MIN_BIN_POINTS:  # too few samples for a percentile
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
