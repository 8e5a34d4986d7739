"""Observation models: what a recording method would have recorded of a simulated stream.

A recording is not the stream; it is the stream seen through a method
(:data:`chutecli.spec.model.RecordingMethod`, ``recordings[].method`` in the case file).
This module holds one *observer* per method (:data:`OBSERVERS`), shared by ``chute synth``
(which records a DEM run as the rig would), ``chute compare`` and ``chute diagnose``
(which read the simulation the way each recording was taken, so that like is compared with
like).  Each observer turns either a reduced DEM run
(:class:`~chutecli.analysis.dem_reduce.DemResult`: its liner-layer samples and free-stream
points) or an analytic stream (Roberts' speeds, a trajectory method's lower and upper line)
into

* one reading, as the rig would have written it (``record_dem``: a table or an envelope), and
* the reading's sampling distribution (``observe_dem``, ``observe_stream``): per recorded
  quantity and position the expected reading and the scatter of one reading about it, by
  resampling the DEM frames or analytically, so that the error model knows the reading's
  own scatter (:class:`ObservedSimulation`).

Methods and their models (docs/observation-model.md gives the sources of the defaults):

* ``tracked_particles`` - the paper's hood recordings (section 5.1, Table 2).  In each bin at
  most ``count_per_bin`` *distinct* particles of the liner layer are tracked, each once, on
  a random frame it was seen in that bin; bins with fewer than ``min_per_bin`` are dropped.
  A speed read off two frames ``frames_apart`` apart is off by ``sqrt(2) position_error /
  dt`` per velocity component: the recorded speed is ``|v + e|``, ``e ~ N(0, sigma)`` per
  component (unbiased along the motion, a bias ``sigma^2 / 2v`` across it).  Note that a
  particle counts once however long it stays in the bin: the expected reading is the mean
  over *particles*, not over frames (slow particles dwell longer and weigh more in a
  frame average such as ``dem_velocity.csv``'s).
* ``grid_envelope`` - the paper's trajectory photographs (section 4.1).  At x stations every
  ``station_spacing_m`` the particles within ``station_halfwidth_m`` of the station's line
  are looked at on ``photographs`` random frames; the lower and upper limit are the lowest
  and highest of them (their outline for ``reads: edge``, their centres for ``centre``),
  rounded to ``reading_resolution_m``.  The envelope also enters as its *centre line*
  ``(lower + upper) / 2`` and its *width* ``upper - lower``, separately: a feed or a reading
  changes the width, slip and drag shift the centre line.
* ``raw_tracks`` - every position of every track counts, as DEM's own tables bin them.

Analytic streams (Roberts, the trajectory methods) carry no particles: a tracked-particles
reading of a stream of speed v has the Rice distribution's mean (|v + e|, exact); a grid
reading of a stream between the computed lower and upper line is the extreme of the
particles a few photographs see, taken as spread evenly across the stream's depth
(:func:`grid_reading_of_stream`), plus the rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pandas as pd
from scipy import special

from chutecli.analysis.binning import bin_speeds
from chutecli.spec.model import GridEnvelope, RawTracks, TrackedParticles
from chutecli.tables import Envelope, VelocityTable

#: Resampled readings behind an observed simulation's mean and scatter.  200 puts the
#: mean within 7 % of one reading's scatter (1/sqrt(200)) at a cost of well under a second.
DRAWS = 200
#: A station or bin is kept when at least this share of the draws read it.
MIN_SHARE_READ = 0.5
#: Quantities of an envelope reading, in the order they are reported.
ENVELOPE_QUANTITIES = ("z_lower", "z_upper", "z_centre", "z_width")


def default_method(kind: str):
    """The paper's method of that kind with every default (spec/model.py states the sources)."""
    return {"tracked_particles": TrackedParticles, "grid_envelope": GridEnvelope, "raw_tracks": RawTracks}[kind](kind=kind)


# --------------------------------------------------------------------------- what is returned
@dataclass
class ObservedSimulation:
    """A simulation as one recording method would read it: one row per quantity and position.

    Columns of ``frame``: ``quantity`` (``speed``; ``z_lower``, ``z_upper``, ``z_centre``,
    ``z_width``), ``position`` (θ [deg] or x [m]), ``expected`` (the mean reading), ``scatter``
    (the standard deviation of one reading about it: the reading's own scatter) and
    ``expected_se`` (the standard error of ``expected`` itself: the finite resampling and the
    finite pool of simulated particles; 0 for an analytic stream).
    """

    method: str
    zone: str
    frame: pd.DataFrame
    source: str = ""
    notes: list[str] = field(default_factory=list)

    def at(self, quantity: str, positions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Expected reading, scatter and expected_se at the given positions (NaN outside the read range)."""
        from chutecli.analysis.comparison import model_at

        g = self.frame[self.frame.quantity == quantity]
        pos = np.asarray(positions, dtype=float)
        return tuple(model_at(g.position, g[c], pos) for c in ("expected", "scatter", "expected_se"))  # type: ignore[return-value]

    def profile(self, quantity: str) -> tuple[np.ndarray, np.ndarray]:
        """(positions, expected readings) of one quantity, sorted by position."""
        g = self.frame[self.frame.quantity == quantity].sort_values("position")
        return g.position.to_numpy(float), g.expected.to_numpy(float)


def _frame(quantity, position, expected, scatter, expected_se) -> pd.DataFrame:
    return pd.DataFrame({"quantity": quantity, "position": np.asarray(position, float),
                         "expected": np.asarray(expected, float), "scatter": np.asarray(scatter, float),
                         "expected_se": np.asarray(expected_se, float)})


# --------------------------------------------------------------------------- tracked particles
def read_speed(speed_mps: np.ndarray, noise_mps: float, rng: np.random.Generator) -> np.ndarray:
    r"""Speeds as a tracker reads them: the length of the velocity plus isotropic noise.

    Parameters
    ----------
    speed_mps : true speeds in the camera plane [m/s]
    noise_mps : standard deviation of the error of each velocity component [m/s]
    rng : source of the noise

    Returns
    -------
    :math:`\sqrt{(v + e_1)^2 + e_2^2}` with :math:`e_i \sim N(0, \sigma)` [m/s], same shape;
    the direction of the true velocity does not matter because the noise is isotropic.
    """
    v = np.asarray(speed_mps, dtype=float)
    if noise_mps == 0 or v.size == 0:
        return v.copy()
    e = rng.standard_normal((2,) + v.shape) * noise_mps
    return np.hypot(v + e[0], e[1])


def expected_tracked_speed(speed_mps, noise_mps: float) -> np.ndarray:
    r"""Mean of :func:`read_speed` for a true speed v: the Rice distribution's mean [m/s].

    :math:`E|v + e| = \sigma\sqrt{\pi/2}\,L_{1/2}(-v^2/2\sigma^2)`, about
    :math:`v + \sigma^2/2v` for :math:`v \gg \sigma`; v itself for :math:`\sigma = 0`.
    With :math:`z = v^2/4\sigma^2`, :math:`L_{1/2}(-2z) = (1 + 2z)\,I_0^e(z) + 2z\,I_1^e(z)`
    in exponentially scaled Bessel functions, finite for every ratio: ``scipy.stats.rice.mean``
    overflows to NaN from :math:`v/\sigma \approx 50` (a 7 m/s stream at the default noise,
    or any stream read with a tiny position error).
    """
    v = np.abs(np.asarray(speed_mps, dtype=float))
    if noise_mps == 0:
        return v.copy()
    z = (v / noise_mps) ** 2 / 4.0
    return noise_mps * math.sqrt(math.pi / 2) * ((1 + 2 * z) * special.i0e(z) + 2 * z * special.i1e(z))



def tracked_speed_sd(speed_mps, noise_mps: float) -> np.ndarray:
    r"""Standard deviation of :func:`read_speed` for a true speed v: the Rice distribution's [m/s].

    :math:`\mathrm{var} = v^2 + 2\sigma^2 - E|v + e|^2` up to :math:`v/\sigma = 20`; beyond, where
    that difference cancels, :math:`\sigma\sqrt{1 - \sigma^2/2v^2}` (relative error below 2e-6
    at the switch). ``scipy.stats.rice.std`` integrates numerically there and takes minutes.
    """
    v = np.abs(np.asarray(speed_mps, dtype=float))
    if noise_mps == 0:
        return np.zeros_like(v)
    b = v / noise_mps
    with np.errstate(divide="ignore", invalid="ignore"):
        near = np.sqrt(np.maximum(v * v + 2 * noise_mps**2 - expected_tracked_speed(v, noise_mps) ** 2, 0.0))
        far = noise_mps * np.sqrt(1 - 1 / (2 * b * b))
    return np.where(b <= 20, near, far)

@dataclass
class _BinPool:
    """The liner-layer samples of one bin, grouped by particle (for fast resampling)."""

    theta_deg: float
    ids: np.ndarray  # distinct particle ids
    offsets: np.ndarray  # start of each particle's samples in the arrays below
    counts: np.ndarray  # samples of each particle in the bin
    speed: np.ndarray
    t_s: np.ndarray
    theta: np.ndarray


def _bin_pools(samples: pd.DataFrame, theta_range_deg, bin_width_deg: float) -> list[_BinPool]:
    lo, hi = sorted(theta_range_deg)
    s = samples[["id", "t_s", "theta_deg", "speed_mps"]]
    s = s[np.isfinite(s["theta_deg"].to_numpy()) & np.isfinite(s["speed_mps"].to_numpy())]
    b = np.floor(s["theta_deg"].to_numpy() / bin_width_deg + 0.5).astype(int)
    keep = (b * bin_width_deg >= lo - 1e-9) & (b * bin_width_deg <= hi + 1e-9)
    s = s[keep].assign(bin=b[keep]).sort_values(["bin", "id", "t_s"], kind="stable")
    pools = []
    for k, g in s.groupby("bin", sort=True):
        ids, first, counts = np.unique(g["id"].to_numpy(), return_index=True, return_counts=True)
        pools.append(_BinPool(k * bin_width_deg, ids, first, counts, g["speed_mps"].to_numpy(float),
                              g["t_s"].to_numpy(float), g["theta_deg"].to_numpy(float)))
    return pools


def _draw_bin(pool: _BinPool, n: int, draws: int, rng: np.random.Generator) -> np.ndarray:
    """Sample indices (draws x n) of n distinct particles, one random frame each."""
    chosen = np.argsort(rng.random((draws, pool.ids.size)), axis=1)[:, :n]
    frame = np.floor(rng.random((draws, n)) * pool.counts[chosen]).astype(int)
    return pool.offsets[chosen] + frame


class TrackedParticlesObserver:
    """``tracked_particles``: a few distinct particles per bin, each read once with tracking noise."""

    kind = "tracked_particles"

    def record_dem(self, method: TrackedParticles, zone: str, samples: pd.DataFrame, theta_range_deg,
                   rng: np.random.Generator, source: str = "") -> tuple[VelocityTable, pd.DataFrame]:
        """One recording of a zone: the table and the readings behind it (id, t_s, theta_deg, speed_mps, speed_read_mps)."""
        rows = []
        for pool in _bin_pools(samples, theta_range_deg, method.bin_width_deg):
            n = min(method.count_per_bin, pool.ids.size)
            if n < method.min_per_bin:
                continue
            idx = np.sort(_draw_bin(pool, n, 1, rng)[0])
            rows.append(pd.DataFrame({"id": pool.ids[np.searchsorted(pool.offsets, idx, side="right") - 1],
                                      "t_s": pool.t_s[idx], "theta_deg": pool.theta[idx], "speed_mps": pool.speed[idx]}))
        read = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
            {"id": np.array([], np.int64), "t_s": [], "theta_deg": [], "speed_mps": []})
        # Noise drawn in (bin, id) order, so a reading depends on the seed and the choice only.
        read = read.assign(speed_read_mps=read_speed(read["speed_mps"].to_numpy(float), method.speed_noise_mps, rng))
        t = bin_speeds(zone, read["theta_deg"].to_numpy(), read["speed_read_mps"].to_numpy(),
                       bin_width_deg=method.bin_width_deg, theta_range_deg=tuple(theta_range_deg), source=source)
        table = VelocityTable(zone, t.theta_deg, t.v_avg_mps, t.v_min_mps, t.v_max_mps, None, t.n, source=source)
        return table, read

    def observe_dem(self, method: TrackedParticles, zone: str, samples: pd.DataFrame, theta_range_deg,
                    rng: np.random.Generator, draws: int = DRAWS, source: str = "") -> ObservedSimulation:
        """The bin means' sampling distribution over ``draws`` resampled recordings."""
        pos, mean, scatter, se = [], [], [], []
        for pool in _bin_pools(samples, theta_range_deg, method.bin_width_deg):
            n = min(method.count_per_bin, pool.ids.size)
            if n < method.min_per_bin:
                continue
            v = read_speed(pool.speed[_draw_bin(pool, n, draws, rng)], method.speed_noise_mps, rng)
            bin_means = v.mean(axis=1)
            # The pool is one realisation: its particles' own spread over their number bounds
            # how well any number of draws pins the expected reading down.
            per_particle = np.add.reduceat(pool.speed, pool.offsets) / pool.counts
            pool_se = np.std(per_particle, ddof=1) / math.sqrt(pool.ids.size) if pool.ids.size > 1 else math.nan
            pos.append(pool.theta_deg)
            mean.append(bin_means.mean())
            scatter.append(bin_means.std(ddof=1))
            se.append(math.hypot(bin_means.std(ddof=1) / math.sqrt(draws), pool_se))
        return ObservedSimulation(self.kind, zone, _frame("speed", pos, mean, scatter, se), source)

    def observe_stream(self, method: TrackedParticles, zone: str, theta_deg, v_mps,
                       source: str = "") -> ObservedSimulation:
        """A stream of speed v(θ) with no spread of its own, read by ``count_per_bin`` tracked particles."""
        th = np.asarray(theta_deg, dtype=float)
        expected = expected_tracked_speed(v_mps, method.speed_noise_mps)
        sd_one = tracked_speed_sd(v_mps, method.speed_noise_mps) * np.ones(th.shape)
        return ObservedSimulation(self.kind, zone, _frame("speed", th, expected, sd_one / math.sqrt(method.count_per_bin),
                                                          np.zeros(th.shape)), source)


# --------------------------------------------------------------------------- raw tracks
class RawTracksObserver:
    """``raw_tracks``: every position counts (frame-weighted), as DEM's own tables bin them."""

    kind = "raw_tracks"

    def observe_tables(self, zone: str, table: VelocityTable, source: str = "") -> ObservedSimulation:
        from chutecli.analysis import uncertainty as unc

        ok = table.valid & (table.n > 0)
        return ObservedSimulation(self.kind, zone, _frame(
            "speed", table.theta_deg[ok], table.v_avg_mps[ok], table.v_std_mps[ok] / np.sqrt(table.n[ok]),
            unc.dem_speed_se(table.v_std_mps[ok], table.n[ok])), source)

    def observe_dem(self, method: RawTracks, zone: str, samples: pd.DataFrame, theta_range_deg,
                    rng: np.random.Generator, draws: int = DRAWS, source: str = "") -> ObservedSimulation:
        t = bin_speeds(zone, samples["theta_deg"], samples["speed_mps"], theta_range_deg=tuple(theta_range_deg))
        return self.observe_tables(zone, t, source)

    def observe_stream(self, method: RawTracks, zone: str, theta_deg, v_mps, source: str = "") -> ObservedSimulation:
        th = np.asarray(theta_deg, dtype=float)
        return ObservedSimulation(self.kind, zone, _frame("speed", th, v_mps, np.zeros(th.shape), np.zeros(th.shape)), source)


# --------------------------------------------------------------------------- grid envelope
@dataclass
class _Stations:
    """Free-stream points per station and frame: the lowest and highest reading and the count."""

    x_m: np.ndarray  # station positions
    low: list  # per station: per frame lowest z (edge or centre) [m]
    high: list
    count: list


def _trimmed_extremes(z: np.ndarray, gap_m: float) -> tuple[float, float]:
    """Lowest and highest of sorted centres z after dropping outermost strays (gap > gap_m)."""
    lo, hi = 0, z.size - 1
    while lo < hi and z[lo + 1] - z[lo] > gap_m:
        lo += 1
    while hi > lo and z[hi] - z[hi - 1] > gap_m:
        hi -= 1
    return float(z[lo]), float(z[hi])


def _stations(free_points: pd.DataFrame, method: GridEnvelope, radius_m: float) -> _Stations:
    """Per station and photograph (frame): the lowest and highest particle read, and the count."""
    x = free_points["x_m"].to_numpy(float)
    z = free_points["z_m"].to_numpy(float)
    t = free_points["t_s"].to_numpy(float)
    step, half = method.station_spacing_m, method.station_halfwidth_m
    k = np.floor(x / step + 0.5).astype(int)
    near = np.abs(x - k * step) <= half
    r = radius_m if method.reads == "edge" else 0.0
    k, t, z = k[near], t[near], z[near]
    order = np.lexsort((z, t, k))
    k, t, z = k[order], t[order], z[order]
    starts = np.flatnonzero(np.r_[True, (k[1:] != k[:-1]) | (t[1:] != t[:-1])])
    ends = np.r_[starts[1:], k.size]
    gap = method.stray_gap
    xs, low, high, count = [], [], [], []
    for s, e in zip(starts, ends):
        if not xs or k[s] * step != xs[-1]:
            xs.append(k[s] * step)
            low.append([])
            high.append([])
            count.append([])
        lo, hi = _trimmed_extremes(z[s:e], gap)
        low[-1].append(lo - r)
        high[-1].append(hi + r)
        count[-1].append(e - s)
    return _Stations(np.array(xs, dtype=float), [np.array(a) for a in low], [np.array(a) for a in high],
                     [np.array(a) for a in count])


def _read_stations(st: _Stations, method: GridEnvelope, draws: int, rng: np.random.Generator):
    """Lower and upper limit per draw and station (draws x stations); NaN where too few were seen."""
    grid = method.reading_resolution_m
    lower = np.full((draws, st.x_m.size), np.nan)
    upper = np.full((draws, st.x_m.size), np.nan)
    for j in range(st.x_m.size):
        frames = st.low[j].size
        k = min(method.photographs, frames)
        photos = np.argsort(rng.random((draws, frames)), axis=1)[:, :k]
        seen = st.count[j][photos].sum(axis=1)
        ok = seen >= method.min_per_station
        lower[ok, j] = np.round(st.low[j][photos].min(axis=1)[ok] / grid) * grid
        upper[ok, j] = np.round(st.high[j][photos].max(axis=1)[ok] / grid) * grid
    return lower, upper


class GridEnvelopeObserver:
    """``grid_envelope``: the extremes of the particles a few photographs show at each station."""

    kind = "grid_envelope"

    def record_dem(self, method: GridEnvelope, free_points: Optional[pd.DataFrame], radius_m: float,
                   rng: np.random.Generator, source: str = "") -> Optional[Envelope]:
        """One envelope as the rig reads it; None when no station had enough particles."""
        if free_points is None or len(free_points) == 0:
            return None
        st = _stations(free_points, method, radius_m)
        lower, upper = _read_stations(st, method, 1, rng)
        ok = np.isfinite(lower[0])
        if not ok.any():
            return None
        return Envelope(st.x_m[ok], lower[0, ok], upper[0, ok], source=source)

    def observe_dem(self, method: GridEnvelope, free_points: Optional[pd.DataFrame], radius_m: float,
                    rng: np.random.Generator, draws: int = DRAWS, source: str = "") -> ObservedSimulation:
        """Every envelope quantity's sampling distribution over ``draws`` resampled sets of photographs."""
        if free_points is None or len(free_points) == 0:
            return ObservedSimulation(self.kind, "trajectory", _frame([], [], [], [], []), source, ["no free stream"])
        st = _stations(free_points, method, radius_m)
        lower, upper = _read_stations(st, method, draws, rng)
        read = np.isfinite(lower)
        keep = read.mean(axis=0) >= MIN_SHARE_READ
        values = {"z_lower": lower, "z_upper": upper, "z_centre": 0.5 * (lower + upper), "z_width": upper - lower}
        frames = []
        for quantity, v in values.items():
            v = v[:, keep]
            n = read[:, keep].sum(axis=0)
            mean = np.nanmean(v, axis=0)
            sd = np.nanstd(v, axis=0, ddof=1)
            # draws beyond the number of distinct photograph sets repeat themselves
            distinct = np.array([max(1.0, st.low[j].size / method.photographs) for j in np.flatnonzero(keep)])
            frames.append(_frame(quantity, st.x_m[keep], mean, sd, sd / np.sqrt(np.minimum(n, distinct))))
        return ObservedSimulation(self.kind, "trajectory", pd.concat(frames, ignore_index=True), source)

    def observe_stream(self, method: GridEnvelope, x_m, z_lower_m, z_upper_m, radius_m: float,
                       particles_per_photo, source: str = "") -> ObservedSimulation:
        """An analytic stream between two lines read off the grid (:func:`grid_reading_of_stream`)."""
        out = grid_reading_of_stream(np.asarray(x_m, float), np.asarray(z_lower_m, float), np.asarray(z_upper_m, float),
                                     radius_m, particles_per_photo, method)
        frames = [_frame(q, x_m, out[q][0], out[q][1], np.zeros(np.shape(x_m))) for q in ENVELOPE_QUANTITIES]
        return ObservedSimulation(self.kind, "trajectory", pd.concat(frames, ignore_index=True), source)


def grid_reading_of_stream(x_m: np.ndarray, z_lower_m: np.ndarray, z_upper_m: np.ndarray, radius_m: float,
                           particles_per_photo, method: GridEnvelope) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    r"""Expected grid reading and its scatter for a stream between two computed lines.

    Parameters
    ----------
    x_m : stations [m]
    z_lower_m, z_upper_m : the stream's computed lower and upper line (its outline) [m]
    radius_m : particle radius [m]; the centres lie between the lines, a radius inside
    particles_per_photo : particles a photograph shows within the station's strip (>= 1)
    method : the reading (photographs, resolution, edge or centre)

    Returns
    -------
    quantity -> (expected, scatter of one reading) for ``z_lower``, ``z_upper``, ``z_centre``
    and ``z_width`` [m].  The centres are taken as spread evenly over the depth
    :math:`W` between the lines less a radius each side (the stream's computed depth; no
    other spread is known of an analytic stream): the lowest of :math:`K` = photographs x
    particles per photo lies :math:`W/(K+1)` above the bottom with a standard deviation
    :math:`W\sqrt{K}/((K+1)\sqrt{K+2})`, the highest likewise below the top; rounding to
    the resolution adds :math:`\Delta/\sqrt{12}`.  The two limits are taken as independent.
    """
    centre_lo = z_lower_m + radius_m
    centre_hi = np.maximum(z_upper_m - radius_m, centre_lo)
    depth = centre_hi - centre_lo
    k = np.maximum(1.0, method.photographs * np.asarray(particles_per_photo, float))
    inset = depth / (k + 1)
    sd_extreme = depth * np.sqrt(k) / ((k + 1) * np.sqrt(k + 2))
    edge = radius_m if method.reads == "edge" else 0.0
    lower = centre_lo + inset - edge
    upper = centre_hi - inset + edge
    sd = np.hypot(sd_extreme, method.reading_resolution_m / math.sqrt(12))
    return {"z_lower": (lower, sd), "z_upper": (upper, sd), "z_centre": (0.5 * (lower + upper), sd / math.sqrt(2)),
            "z_width": (upper - lower, sd * math.sqrt(2))}


def particles_per_photo(mass_flow_kgs: float, particle_mass_kg: float, horizontal_speed_mps: float,
                        station_halfwidth_m: float) -> float:
    """Particles of a steady stream within a station's strip at one instant [-].

    The strip (2 x half width wide) is crossed in 2h / v_x; the stream carries
    mass flow / particle mass particles per second.
    """
    if not (mass_flow_kgs > 0 and particle_mass_kg > 0 and horizontal_speed_mps > 0):
        return 1.0
    return mass_flow_kgs / particle_mass_kg * 2 * station_halfwidth_m / horizontal_speed_mps


# --------------------------------------------------------------------------- the registry
#: One observer per recording method (``recordings[].method.kind``).
OBSERVERS = {o.kind: o for o in (TrackedParticlesObserver(), GridEnvelopeObserver(), RawTracksObserver())}


# --------------------------------------------------------------------------- a DEM run, observed
_REDUCED: dict[str, object] = {}


def reduced_run(directory: str | Path):
    """The reduced DEM run behind a result directory (its dumps), cached; None without dumps."""
    from chutecli.analysis.dem_reduce import reduce_run
    from chutecli.errors import EngineError

    d = Path(directory)
    key = str(d.resolve())
    if key not in _REDUCED:
        if not (d / "dumps").is_dir() or not any((d / "dumps").iterdir()):
            _REDUCED[key] = None
        else:
            try:
                _REDUCED[key] = reduce_run(d, keep_samples=True)  # the observers read the samples
            except EngineError:
                _REDUCED[key] = None
    return _REDUCED[key]


def particle_radius_m(manifest) -> float:
    """The radius an edge reading adds to a particle centre [m]: the largest simulated one (the
    free-stream points carry no radius; the shipped DEM runs are monodisperse).

    ``manifest`` is a run's :class:`~chutecli.dem.manifest.RunManifest`.
    """
    return 0.5 * float(max(manifest.particle_diameters_m or [0.0]))


def observe_dem_zone(method, zone: str, result, rng: np.random.Generator, draws: int = DRAWS) -> ObservedSimulation:
    """A reduced DEM run (:class:`~chutecli.analysis.dem_reduce.DemResult`) read by ``method`` in ``zone``."""
    observer = OBSERVERS[method.kind]
    source = f"{result.directory}, read as {method.kind}"
    if zone == "trajectory":
        return observer.observe_dem(method, result.free_points, particle_radius_m(result.manifest), rng, draws, source)
    arc = result.manifest.arcs.get(zone)
    samples = result.layer_samples.get(zone)
    if arc is None or samples is None:
        return ObservedSimulation(method.kind, zone, _frame([], [], [], [], []), source, [f"the run has no {zone}"])
    return observer.observe_dem(method, zone, samples, (arc.theta_start_deg, arc.theta_end_deg), rng, draws, source)


def observe_dem_tables(method, zone: str, dem, seed: int = 0) -> tuple[Optional[ObservedSimulation], str]:
    """A DEM result directory (:class:`~chutecli.analysis.dem_tables.DemTables`) read by ``method``.

    Returns the observed simulation and a note; (None, note) when the result keeps no
    dumps to resample (the caller then compares the run's own tables, and says so).
    """
    result = reduced_run(dem.directory)
    if result is None:
        return None, f"{dem.directory}: no dumps kept, so the run is compared as its own tables, not as {method.kind} would read it"
    if method.kind == "raw_tracks" and zone in dem.tables:
        return OBSERVERS["raw_tracks"].observe_tables(zone, dem.tables[zone], str(dem.directory)), ""
    return observe_dem_zone(method, zone, result, np.random.default_rng(seed)), ""


def observe_speed_stream(method, zone: str, theta_deg, v_mps, source: str = "") -> ObservedSimulation:
    """An analytic speed profile (Roberts) read by ``method``."""
    if method.kind == "grid_envelope":
        raise ValueError("a grid envelope reads a free stream, not speeds")
    return OBSERVERS[method.kind].observe_stream(method, zone, theta_deg, v_mps, source)


def case_particles_per_photo(case, method: GridEnvelope) -> float:
    """Particles per photograph in a station's strip for the case's feed (real pellets, belt speed)."""
    m = case.material
    d = m.particle_diameter_m or (sum(f.diameter_m * f.mass_fraction for f in m.size_distribution)
                                  if m.size_distribution else None)
    if d is None:
        return 1.0
    mass = m.particle_density_kgm3 * math.pi * d**3 / 6
    fc = case.feed_conveyor
    flow = fc.feed_rate_tph * 1000 / 3600
    return particles_per_photo(flow, mass, fc.belt_speed_mps * math.cos(math.radians(fc.inclination_deg)),
                               method.station_halfwidth_m)


def case_particle_radius_m(case) -> float:
    m = case.material
    d = m.particle_diameter_m or max((f.diameter_m for f in (m.size_distribution or [])), default=0.0)
    return 0.5 * float(d)


def observe_envelope_stream(method: GridEnvelope, case, x_m, z_lower_m, z_upper_m, source: str = "") -> ObservedSimulation:
    """A trajectory method's lower and upper line read off the grid, with the case's particles and feed."""
    return OBSERVERS["grid_envelope"].observe_stream(method, x_m, z_lower_m, z_upper_m, case_particle_radius_m(case),
                                                     case_particles_per_photo(case, method), source)


#: Reading an observed simulation's quantity at a recording's positions.
Reader = Callable[[str, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def envelope_quantities(env: Envelope) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A recorded envelope as its four quantities: (x, value) per quantity."""
    return {"z_lower": (env.x_m, env.z_lower_m), "z_upper": (env.x_m, env.z_upper_m),
            "z_centre": (env.x_m, 0.5 * (env.z_lower_m + env.z_upper_m)), "z_width": (env.x_m, env.z_upper_m - env.z_lower_m)}


def stream_reading(method, case, x_m, z_lower_m, z_upper_m) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """An analytic stream's envelope quantities as ``method`` reads them: quantity -> (expected, scatter).

    ``grid_envelope``: :func:`grid_reading_of_stream` with the case's particles and feed;
    no method: the lines themselves, no scatter.
    """
    lo, hi = np.asarray(z_lower_m, float), np.asarray(z_upper_m, float)
    if getattr(method, "kind", None) == "grid_envelope":
        return grid_reading_of_stream(np.asarray(x_m, float), lo, hi, case_particle_radius_m(case),
                                      case_particles_per_photo(case, method), method)
    zero = np.zeros(lo.shape)
    return {"z_lower": (lo, zero), "z_upper": (hi, zero), "z_centre": (0.5 * (lo + hi), zero), "z_width": (hi - lo, zero)}
