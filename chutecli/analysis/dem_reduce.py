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
* **Streaming**: the dumps are read twice, one frame after the other (the flow, the
  steady window and where the stream first meets a surface; then the layers and the
  free stream), and the tables and the envelope are accumulated as the frames come:
  per 5 deg bin its count, mean, spread and extremes (:class:`~chutecli.analysis.binning.SpeedBins`),
  per envelope bin the free-stream points counted in z cells of ``ENVELOPE_Z_RESOLUTION_M``
  (:class:`EnvelopeCounts`; each percentile within half a cell, 0.125 mm, of the exact one).
  Memory is two frames plus the bins, whatever the length of the run (``make bench``
  measures the peak), plus one number per particle that has met a surface (its x).
* **Samples kept** on request (``keep_samples=True``): the individual liner-layer
  samples (particle id, time, angle, speed) and free-stream points (id, time, x, z)
  behind the tables and the envelope, so that a rig's way of recording can be replayed
  on the run (:mod:`chutecli.analysis.synth`).  They grow with the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.analysis.binning import SpeedBins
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
#: What summary.json and ``chute dem analyse`` say of a run made with ``dem.liner_maps: false``.
LINER_MAPS_OFF = "liner maps not computed (dem.liner_maps: false)"
#: Fewest frames in which a steady window can be found from the flow.
MIN_FRAMES_FOR_STEADY_WINDOW = 4
#: A hoodless run's flow is measured through the level this far below the pulley's bottom [m].
LEVEL_BELOW_PULLEY_M = 0.3
#: A steady flow further than this share from the feed rate is flagged.
FEED_MISMATCH_SHARE = 0.1
#: A section whose flow over the run's last quarter stays below this share of the feed has material held upstream.
HELD_UPSTREAM_FLOW_SHARE = 0.2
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
#: Height of the z cells the streaming envelope counts points in [m]: a percentile read from
#: the counts lies within half a cell (0.125 mm) of the exact one, 80 times below the 10 mm
#: the envelope is validated to across coarse-graining factors (docs/coarse-graining.md).
#: Finer cells cost memory (0.1 mm: 11 MB against 6 MB on the 35 t/h trajectory at k = 2,
#: docs/benchmarks-dem.md) for an accuracy no comparison uses.
ENVELOPE_Z_RESOLUTION_M = 2.5e-4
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
    #: ``id`` (particle id), ``t_s`` [s], ``theta_deg`` [deg], ``speed_mps`` [m/s]
    #: (``reduce_run(keep_samples=True)``; empty otherwise).
    layer_samples: dict[str, pd.DataFrame] = field(default_factory=dict)
    #: The free-stream points the envelope is taken from (after the first-contact cut):
    #: ``id``, ``t_s`` [s], ``x_m`` [m], ``z_m`` [m]; None unless ``keep_samples=True``.
    free_points: Optional[pd.DataFrame] = None
    #: How the stream leaves the feed belt: the mean velocity of the free stream over the
    #: first LAUNCH_WINDOW_M past the tangent point, each sample's v_z carried back to the
    #: tangent point along its free flight (+ g Δx / v_x), as ``angle_deg`` above horizontal
    #: (the belt's own is ``belt_inclination_deg``), ``speed_mps`` and ``samples``.
    launch: Optional[dict] = None
    #: The liner maps (:class:`chutecli.analysis.liners.LinerMaps`), set when the outputs are written.
    liners: Optional[object] = None
    #: The receiving belt's load (:class:`chutecli.analysis.belt_load.BeltLoad`), set likewise.
    belt: Optional[object] = None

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
        elif not self.manifest.liner_maps:
            out["liner_maps"] = LINER_MAPS_OFF
        if self.belt is not None:
            out["belt_load"] = self.belt.summary()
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


def late_flow_kgs(times: np.ndarray, flow: np.ndarray, tail_share: float = 0.25) -> float:
    """Mean mass flow [kg/s] over the last ``tail_share`` of a series' duration (nan for an empty series)."""
    if times.size == 0:
        return math.nan
    late = times >= times[-1] - tail_share * (times[-1] - times[0])
    return float(np.mean(flow[late]))


def _zone_layer(frame: DumpFrame, arc: dict, kind: str, layer_m: float):
    cx, cz = arc["centre_m"]
    x, z = frame["x"], frame["z"]
    r = np.hypot(x - cx, z - cz)
    theta = arc_theta(kind, (cx, cz), x, z)
    lo, hi = sorted((arc["theta_start_deg"], arc["theta_end_deg"]))
    inside = (r <= arc["radius_m"]) & (theta >= lo - ARC_MARGIN_DEG) & (theta <= hi + ARC_MARGIN_DEG) & (np.abs(frame["y"]) <= arc["width_m"] / 2)
    layer = inside & (arc["radius_m"] - r <= layer_m)
    return theta, layer, inside, r


def particle_zones(frame: DumpFrame, manifest: RunManifest) -> tuple[np.ndarray, np.ndarray]:
    """Per particle of ``frame``: its liner zone (:data:`chutecli.paraview.ZONE_CODES`: 0
    elsewhere, 1 hood, 2 spoon) and whether it is in the liner layer the velocity tables
    sample (the run's default layer depth), as the reduction classifies it."""
    from chutecli.paraview import ZONE_CODES

    lengths, arcs = _lengths_and_arcs(manifest)
    zone = np.zeros(frame.n_atoms, dtype=np.int32)
    layer = np.zeros(frame.n_atoms, dtype=np.int32)
    for kind, (_, in_layer, inside, _) in _zones(frame, arcs, lengths.layer_m).items():
        zone[inside & (zone == 0)] = ZONE_CODES[kind]
        layer[in_layer] = 1
    return zone, layer


def _lengths_and_arcs(manifest: RunManifest) -> tuple[AnalysisLengths, dict[str, dict]]:
    """The run's analysis lengths and its arcs (as the zone tests take them)."""
    d_parcel = float(max(manifest.particle_diameters_m))
    # runs recorded before coarse-graining have no physical diameters: their parcels are the particles
    lengths = analysis_lengths(float(max(manifest.physical_particle_diameters_m or [d_parcel])), d_parcel)
    return lengths, {kind: arc.model_dump() for kind, arc in manifest.arcs.items()}


def _zones(frame: DumpFrame, arcs: dict, layer_m: float) -> dict[str, tuple]:
    """Per arc, :func:`_zone_layer` of a frame (θ, layer, inside, r), computed once per frame."""
    return {kind: _zone_layer(frame, arc, kind, layer_m) for kind, arc in arcs.items()}


def _arc_flows(a: DumpFrame, b: DumpFrame, zones_a: dict, zones_b: dict, arcs: dict, sections: list[str],
               z_level: float) -> dict[str, float]:
    """Mass [kg] crossing each section (an arc's middle, or the level z) from frame a to frame b
    (``zones_a``, ``zones_b``: their :func:`_zones`)."""
    common, ia, ib = np.intersect1d(a["id"], b["id"], assume_unique=True, return_indices=True)
    out = {name: 0.0 for name in sections}
    if common.size == 0:
        return out
    for name in sections:
        if name == "level":
            crossed = (a["z"][ia] > z_level) & (b["z"][ib] <= z_level)
        else:
            crossed = section_crossed(arcs[name], name, zones_a[name], zones_b[name], a["y"][ia], b["y"][ib], ia, ib)
        out[name] = float(np.sum(b["mass"][ib][crossed]))
    return out


def section_crossed(arc: dict, kind: str, zone_a: tuple, zone_b: tuple, y_a: np.ndarray, y_b: np.ndarray,
                    ia: np.ndarray, ib: np.ndarray) -> np.ndarray:
    """Which particles (paired ``ia`` in frame a, ``ib`` in frame b) crossed the arc's middle radius.

    The section is the radius at the arc's middle angle, from the centre to the liner, across the
    liner's width.  A particle crosses it when its angle passes the middle angle between the frames
    (by less than 90 deg: no wrap-around) at a radius and a y, interpolated at the crossing, inside
    the liner.  The positions in the frames themselves may lie anywhere: a fast stream on a short arc
    moves further between dumps than half the arc (the designed 0.2 m hood of the design smoke run,
    5 m/s and 0.02 s between dumps: 0.1 m of its 0.12 m of arc), and asking both frames to be inside
    the arc's zone then missed 83 % of the flow (docs/design.md).
    """
    mid = 0.5 * (arc["theta_start_deg"] + arc["theta_end_deg"])
    ta, rad_a = zone_a[0][ia], zone_a[3][ia]
    tb, rad_b = zone_b[0][ib], zone_b[3][ib]
    sign = 1.0 if kind == "hood" else -1.0  # the hood runs towards decreasing θ
    passing = (sign * ta > sign * mid) & (sign * tb <= sign * mid) & (np.abs(ta - tb) < 90.0)
    share = np.divide(ta - mid, ta - tb, out=np.zeros_like(ta), where=passing & (ta != tb))
    r_at = rad_a + share * (rad_b - rad_a)
    y_at = y_a + share * (y_b - y_a)
    return passing & (r_at <= arc["radius_m"]) & (np.abs(y_at) <= arc["width_m"] / 2)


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
    """Pass 1: frame times [s], mass flow [kg/s] through each section, the mass in the last frame [kg],
    and the x [m] at which each particle first met a surface."""
    times_s: np.ndarray
    flows_kgs: dict[str, np.ndarray]
    last_mass_kg: float
    first_contact_x: np.ndarray


@dataclass
class _Window:
    start_s: float
    end_s: float
    flow_kgs: np.ndarray  # the flow reported with the result (through the first section)


class _Contacts:
    """Who has met a surface (a liner, or the receiving belt) so far, frame by frame.

    Only ids of the current frame are kept: a particle leaves the dumps for good (the
    sink deletes it), so the set stays as large as a frame whatever the run's length."""

    def __init__(self, run: _RunFrame) -> None:
        self.run = run
        self.touched = np.array([], dtype=float)
        #: Per frame, the x of the particles meeting their first surface in it.
        self.first_contact_x: list[np.ndarray] = []

    def update(self, f: DumpFrame, zones: dict) -> np.ndarray:
        """The frame's particles that have met a surface by now (``zones``: its :func:`_zones`)."""
        run, ids = self.run, f["id"]
        near_m = run.lengths.near_m
        near = np.zeros(ids.size, dtype=bool)
        for kind, arc in run.arcs.items():
            _, _, inside, r = zones[kind]
            near |= inside & (arc["radius_m"] - r <= near_m)
        was_touched = np.isin(ids, self.touched, assume_unique=True)
        if run.arcs and near.any():
            fresh = near & ~was_touched
            self.first_contact_x.append(f["x"][fresh])
            was_touched |= fresh
        receiving_z = run.manifest.receiving_surface_z_m
        if receiving_z is not None:
            # Landed on the receiving belt (or below it): no longer free stream, even if it
            # bounces up again.  A thick stream's outer particles never come near the
            # liner, so without this they would pass for free stream on the belt.
            landed = (f["z"] <= receiving_z + near_m) & ~was_touched
            if not run.arcs:
                # a hoodless run's stream ends where it lands, as a transfer's ends at the hood
                self.first_contact_x.append(f["x"][landed])
            was_touched |= landed
        self.touched = ids[was_touched]
        return was_touched


class EnvelopeCounts:
    """The free stream's points counted per x bin and z cell, added frame by frame.

    Memory is the occupied cells (the stream's area over a cell's), not the points.  The
    percentiles of z per bin are read from the cumulative counts with
    ``np.percentile``'s linear interpolation between order statistics, each order
    statistic taken at its cell's centre: within half a cell of the exact value.

    Parameters
    ----------
    bin_width_m : width of the x bins [m]; bins are [k w, (k + 1) w)
    z_resolution_m : height of the z cells [m]
    """

    #: z cells per x bin in the packed key (z up to ±2^31 cells, ±540 km at 0.25 mm).
    _CELLS = 2 ** 32

    def __init__(self, bin_width_m: float, z_resolution_m: float = ENVELOPE_Z_RESOLUTION_M) -> None:
        self.bin_width_m = float(bin_width_m)
        self.z_resolution_m = float(z_resolution_m)
        self._keys = np.array([], dtype=np.int64)
        self._counts = np.array([], dtype=np.int64)

    def add(self, x: np.ndarray, z: np.ndarray) -> None:
        if not np.size(x):
            return
        ix = np.floor(np.asarray(x) / self.bin_width_m).astype(np.int64)
        iz = np.floor(np.asarray(z) / self.z_resolution_m).astype(np.int64) + self._CELLS // 2
        keys, counts = np.unique(ix * self._CELLS + iz, return_counts=True)
        # merged into the sorted cells in place where they exist, inserted where they are new
        at = np.searchsorted(self._keys, keys)
        known = at < self._keys.size
        known[known] = self._keys[at[known]] == keys[known]
        np.add.at(self._counts, at[known], counts[known])
        if not known.all():
            self._keys = np.insert(self._keys, at[~known], keys[~known])
            self._counts = np.insert(self._counts, at[~known], counts[~known])

    @property
    def n_points(self) -> int:
        return int(self._counts.sum())

    @property
    def n_cells(self) -> int:
        return int(self._keys.size)

    def envelope(self, source: str, *, edge_offset_m: float = 0.0,
                 percentiles: tuple[float, float] = ENVELOPE_PERCENTILES) -> Optional[Envelope]:
        """Lower and upper limit per bin of ENVELOPE_MIN_BIN_POINTS or more points (None below
        ENVELOPE_MIN_POINTS in all), each moved outwards by ``edge_offset_m`` [m]."""
        if self.n_points < ENVELOPE_MIN_POINTS:
            return None
        bins = self._keys // self._CELLS
        z_centres = ((self._keys % self._CELLS) - self._CELLS // 2 + 0.5) * self.z_resolution_m
        starts = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])
        xs, lo, hi = [], [], []
        for start, end in zip(starts, np.r_[starts[1:], bins.size]):
            cumulative = np.cumsum(self._counts[start:end])
            n = int(cumulative[-1])
            if n < ENVELOPE_MIN_BIN_POINTS:  # too few samples for a percentile
                continue
            zc = z_centres[start:end]

            def order_statistic(k: np.ndarray) -> np.ndarray:  # the k-th smallest (0-based), at its cell's centre
                return zc[np.searchsorted(cumulative, k, side="right")]

            rank = np.asarray(percentiles) / 100.0 * (n - 1)
            below = np.floor(rank)
            z_lo, z_hi = order_statistic(below), order_statistic(np.minimum(below + 1, n - 1))
            value = z_lo + (rank - below) * (z_hi - z_lo)
            xs.append((bins[start] + 0.5) * self.bin_width_m)
            lo.append(value[0] - edge_offset_m)
            hi.append(value[1] + edge_offset_m)
        if not xs:
            return None
        return Envelope(np.array(xs), np.array(lo), np.array(hi), source=source)


@dataclass
class _LayerPass:
    """Pass 2, as the frames come: liner-layer bins per zone, the free stream's counts, launch sums,
    and the samples behind them when they are kept."""
    bins: dict[str, SpeedBins]
    envelope: EnvelopeCounts
    keep_samples: bool = False
    #: Per zone, the liner-layer samples' columns (id, t, θ, speed), one array per frame (kept samples only).
    layer_samples: dict[str, list] = field(default_factory=dict)
    #: The free-stream points' columns (id, t, x, z), one array per frame (kept samples only).
    free_points: list = field(default_factory=list)
    launch_sum: np.ndarray = field(default_factory=lambda: np.zeros(3))  # sum of vx, sum of vz, count
    frames_used: int = 0


def reduce_run(directory: str | Path, *, steady_from_s: Optional[float] = None,
               layer_depth_m: Optional[float] = None, keep_samples: bool = False) -> DemResult:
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
    keep_samples : keep the liner-layer samples and free-stream points behind the tables
        and the envelope (``DemResult.layer_samples``, ``DemResult.free_points``), for
        replaying a rig's way of recording on the run; they grow with the run, which the
        tables and the envelope do not.
    """
    run = _run_frame(Path(directory))
    series = _flow_pass(run)
    _check_frame_count(run, series, steady_from_s)
    warnings: list[str] = []
    if steady_from_s is None:
        window = _found_window(run, series, warnings)
    else:
        window = _given_window(run, series, steady_from_s, warnings)
    x_cut = _free_stream_end(series)
    layers = _layer_pass(run, window.start_s, layer_depth_m or run.lengths.layer_m, x_cut, keep_samples)
    tables, layer_samples = _liner_tables(run, layers, warnings)
    envelope = layers.envelope.envelope(str(run.directory), edge_offset_m=run.lengths.edge_offset_m)
    free_points = _free_points(layers) if keep_samples else None
    balance = _mass_balance(run.manifest, series.last_mass_kg, warnings)
    return DemResult(run.directory, run.manifest, series.times_s, window.flow_kgs, window.start_s, window.end_s,
                     tables, envelope, balance, layers.frames_used, warnings, launch=_launch(run.manifest, layers),
                     layer_samples=layer_samples, free_points=free_points)


def _run_frame(directory: Path) -> _RunFrame:
    """The run's manifest (a failed run is an error) and the lengths and places measured at."""
    manifest = read_manifest(directory, kind="transfer")
    if manifest.status == "failed":
        raise RunError(directory / "run.json", f"the run failed ({manifest.failure}): nothing to analyse")
    lengths, arcs = _lengths_and_arcs(manifest)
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
    previous_zones: dict = {}
    contacts = _Contacts(run)
    last_mass = 0.0
    for frame in read_series(run.dumps):
        _check_frame(frame)
        time_list.append(frame.timestep * run.timestep_s)
        zones = _zones(frame, run.arcs, run.lengths.layer_m)
        contacts.update(frame, zones)
        crossed = (_arc_flows(previous, frame, previous_zones, zones, run.arcs, run.sections, run.level_z_m)
                   if previous is not None else dict.fromkeys(run.sections, 0.0))
        for name in run.sections:
            span = time_list[-1] - time_list[-2] if len(time_list) > 1 else 1.0
            flow_lists[name].append(crossed[name] / span)
        last_mass = float(np.sum(frame["mass"])) if frame.n_atoms else 0.0
        previous, previous_zones = frame, zones  # only the previous frame is held: the series streams
    return _FlowSeries(np.array(time_list), {name: np.array(v) for name, v in flow_lists.items()}, last_mass,
                       _floats(contacts.first_contact_x))


def _free_stream_end(series: _FlowSeries) -> float:
    """Where the free stream ends [m]: the FIRST_CONTACT_PERCENTILE of the x at which particles
    first meet a surface (strays that fall clear of the hood, or bounce off it unseen, would
    otherwise widen the envelope); +inf when none does."""
    if not series.first_contact_x.size:
        return math.inf
    return float(np.percentile(series.first_contact_x, FIRST_CONTACT_PERCENTILE))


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
            raise EngineError(_unsteady_message(run, series, name, exc)) from None
        t0 = max(t0, start)
    flow_zone = run.sections[0]
    plateau, feed = plateaus[flow_zone], run.manifest.mass_flow_kgs
    if feed and abs(plateau - feed) > FEED_MISMATCH_SHARE * feed:
        warnings.append(f"steady flow through the {flow_zone} is {plateau:.3f} kg/s against a feed of {feed:.3f} kg/s")
    return _Window(t0, t1, series.flows_kgs[flow_zone])


def _section_name(run: _RunFrame, section: str) -> str:
    return f"the {section}" if section != "level" else f"z = {run.level_z_m:.2f} m"


def _unsteady_message(run: _RunFrame, series: _FlowSeries, name: str, exc: ValueError) -> str:
    """Why no steady window was found through section ``name``; a section starved while the feed goes on
    is said to be held upstream (a chute blocking on a cohesive material or a stall), with the command that
    maps where it stays over the contact dump's window."""
    from chutecli.dem.deck import impact_window_s  # the error path only: the deck module is not needed to reduce

    feed = run.manifest.mass_flow_kgs
    late = {section: late_flow_kgs(series.times_s, series.flows_kgs[section]) for section in run.sections}
    starved = min(late, key=late.get)  # where it is held may be downstream of the first unsteady section
    if feed and late[starved] < HELD_UPSTREAM_FLOW_SHARE * feed:
        start = max(float(series.times_s[0]), float(series.times_s[-1]) - impact_window_s(run.manifest.duration_s))
        return (f"{run.directory}: the flow through {_section_name(run, starved)} falls to {late[starved]:.3f} kg/s "
                "over the run's last quarter "
                f"against a feed of {feed:.3f} kg/s, with {series.last_mass_kg:.2f} kg in the domain at the end: "
                "material is held upstream (a blocking transfer: cohesion, a stall); map where it stays with "
                f"`chute dem analyse {run.directory} --steady-from {start:.2f}` (summary.json, liners.contacts: "
                "the liner area with long residence and a slow layer)")
    return (f"{run.directory}: the stream never reaches a steady flow through {_section_name(run, name)} ({exc}); "
            "run longer (dem.duration_s) or check the geometry")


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


def _layer_pass(run: _RunFrame, t0: float, layer_m: float, x_cut: float, keep_samples: bool) -> _LayerPass:
    """Pass 2: the liner layers and the free stream (upstream of ``x_cut``) over the steady window,
    one frame at a time.

    Every frame is read (from the run's start) to follow who has touched a surface; only
    those at or after ``t0`` give samples."""
    arcs, lengths = run.arcs, run.lengths
    acc = _LayerPass({k: SpeedBins() for k in arcs},
                     EnvelopeCounts(max(ENVELOPE_BIN_DIAMETERS * lengths.physical_diameter_m, ENVELOPE_MIN_BIN_M)),
                     keep_samples, {k: [] for k in arcs})
    contacts = _Contacts(run)
    free_from_x = run.tangent_x_m + lengths.physical_diameter_m
    for f in read_series(run.dumps):
        t = f.timestep * run.timestep_s
        zones = _zones(f, arcs, layer_m)
        was_touched = contacts.update(f, zones)
        if t < t0:
            continue
        acc.frames_used += 1
        speed_all = np.hypot(f["vx"], f["vz"])
        for kind in arcs:
            theta, layer, _, _ = zones[kind]
            acc.bins[kind].add(theta[layer], speed_all[layer])
            if keep_samples:
                acc.layer_samples[kind].append((f["id"][layer], np.full(int(layer.sum()), t), theta[layer],
                                                speed_all[layer]))
        x = f["x"]
        free = (x > free_from_x) & ~was_touched
        stream = free & (x < x_cut)
        acc.envelope.add(x[stream], f["z"][stream])
        if keep_samples:
            acc.free_points.append((f["id"][stream], np.full(int(stream.sum()), t), x[stream], f["z"][stream]))
        launching = free & (x <= free_from_x + LAUNCH_WINDOW_M) & (f["vx"] > 0)
        vx_l = f["vx"][launching]
        # back to the tangent point along the free flight: gravity has taken g (x - x_t) / v_x off v_z
        vz_l = f["vz"][launching] + G * (x[launching] - run.tangent_x_m) / vx_l
        acc.launch_sum += np.array([vx_l.sum(), vz_l.sum(), launching.sum()])
    return acc


def _liner_tables(run: _RunFrame, layers: _LayerPass,
                  warnings: list[str]) -> tuple[dict[str, VelocityTable], dict[str, pd.DataFrame]]:
    """Per zone, the binned velocity table (and the samples behind it, when kept)."""
    tables, layer_samples = {}, {}
    for kind, arc in run.arcs.items():
        tables[kind] = layers.bins[kind].table(kind, theta_range_deg=(arc["theta_start_deg"], arc["theta_end_deg"]),
                                               source=str(run.directory))
        if layers.keep_samples:
            parts = layers.layer_samples[kind]
            layer_samples[kind] = pd.DataFrame({
                "id": _ints([p[0] for p in parts]), "t_s": _floats([p[1] for p in parts]),
                "theta_deg": _floats([p[2] for p in parts]), "speed_mps": _floats([p[3] for p in parts])})
        if not layers.bins[kind].n_samples:
            warnings.append(f"no particles rode the {kind} in the steady window")
    return tables, layer_samples


def _free_points(layers: _LayerPass) -> pd.DataFrame:
    """The kept free-stream points the envelope counts: id, t_s [s], x_m [m], z_m [m]."""
    parts = layers.free_points
    return pd.DataFrame({"id": _ints([p[0] for p in parts]), "t_s": _floats([p[1] for p in parts]),
                         "x_m": _floats([p[2] for p in parts]), "z_m": _floats([p[3] for p in parts])})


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
