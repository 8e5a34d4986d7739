"""Synthetic rig recordings: sample a DEM run the way the rig of Hastie, Grima & Wypych
(2008) recorded, so that ``chute diagnose`` can be tried on data whose cause is known.

The rig (the paper's section 5.1 and Table 2) filmed the hood at 1000 frames per
second and tracked particles *by hand* at 5 deg increments: 8 to 31 particles per bin,
each giving one speed from its positions on a few frames, reported as average, minimum,
maximum and count (no standard deviation).  Its trajectories (section 4) were read off
still photographs against a 100 mm square grid.  The functions here replay both on the
samples that :func:`chutecli.analysis.dem_reduce.reduce_run` keeps of a run's steady
window (``DemResult.layer_samples`` and ``DemResult.free_points``):

* **Velocity by angle.**  In each 5 deg bin (the bins of
  :mod:`chutecli.analysis.binning`) at most ``n_per_bin`` *distinct* particles are
  tracked, each once, on a random one of the frames it was seen in that bin.  Bins with
  fewer than ``min_per_bin`` distinct particles are dropped (the rig would not report a
  min-max from two pellets).
* **Tracking noise.**  A hand-clicked position is off by sigma_x per coordinate on each
  frame; a velocity from two frames dt apart is off by ``sqrt(2) sigma_x / dt`` per
  velocity component, independently in x and z.  The recorded speed is the length of the
  noisy velocity, ``hypot(v + e1, e2)`` with ``e1, e2 ~ N(0, sigma_v)``: unbiased along
  the motion, and a small bias ``sigma_v^2 / (2 v)`` (4 mm/s at 2.5 m/s) across it, as a
  real reading has.  Default sigma_v = 0.14 m/s: sigma_x = 0.5 mm (half a pixel of the
  Redlake X3's 1280 px frame across a field of view of ~1.3 m, the hood's size - the
  field of view is assumed, the paper does not give it - i.e. a careful manual click on
  a 4.65 mm pellet) on frames 5 ms apart (5 frames at 1000 fps; at 2-3 m/s the pellet
  moves 10-15 mm, two to three diameters, the least that is read reliably by eye).
  Not modelled: that the camera sees the layer through the acrylic side wall (the
  samples span the chute's width) and the framework that hid the paper's 5 deg bin.
* **Trajectory envelope read off a grid.**  At x stations every ``x_station_m``
  (default 25 mm: a quarter of the paper's 100 mm grid square, so that the smoke case's
  short free throw of ~150 mm still gives seven stations), the free-stream particles
  whose centre is within ``station_halfwidth_m`` (5 mm) of the station's vertical grid
  line are looked at on ``n_photos`` random frames of the steady window (the paper's
  still photographs of small regions); the lower and upper limit are the lowest and
  highest of them, rounded to the nearest ``z_grid_m`` (default 10 mm: a tenth of a
  grid square, what one reads by eye).  Stations with fewer than ``min_per_station``
  particles on those photographs are dropped.

All randomness comes from the :class:`numpy.random.Generator` the caller passes in,
so a seed fixes the recordings.  Nothing here knows how the run was made: which effect
a run conceals is the caller's (``chute synth``'s) business, and is written only to its
sealed ``truth.json``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.analysis.binning import BIN_WIDTH_DEG, bin_speeds
from chutecli.io import write_text
from chutecli.tables import Envelope, VelocityTable

#: Table 2's counts run from 8 to 31 particles per bin; 14 is its 45 deg bin at 5 t/h.
N_PER_BIN = 14
#: Fewer distinct particles than this in a bin and the rig reports nothing there.
MIN_PER_BIN = 5
#: Position error of a hand-clicked particle centre, per coordinate and frame [m].
POSITION_ERROR_M = 0.5e-3
#: Time between the two frames a speed is read from [s] (5 frames at 1000 fps).
FRAME_GAP_S = 5e-3
#: Tracking noise per velocity component, sqrt(2) sigma_x / dt [m/s] (0.141 m/s).
SPEED_NOISE_MPS = math.sqrt(2) * POSITION_ERROR_M / FRAME_GAP_S

#: Columns of a binned recording as the rig writes it (the paper's Table 2: no v_std).
BINNED_COLUMNS = ("theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "n")
ENVELOPE_COLUMNS = ("x_m", "z_lower_m", "z_upper_m")


@dataclass(frozen=True)
class SamplingSettings:
    """How the synthetic rig records (module docstring gives the rationale of each default)."""

    #: Most distinct particles tracked per 5 deg bin.
    n_per_bin: int = N_PER_BIN
    #: Bins with fewer distinct particles are dropped.
    min_per_bin: int = MIN_PER_BIN
    #: Tracking noise per velocity component [m/s]; 0 for noise-free sampling.
    speed_noise_mps: float = SPEED_NOISE_MPS
    #: Angular bin width [deg] (the paper's 5 deg increments).
    bin_width_deg: float = BIN_WIDTH_DEG
    #: Spacing of the envelope's x stations [m].
    x_station_m: float = 0.025
    #: Particles within this distance of a station's grid line are read there [m].
    station_halfwidth_m: float = 0.005
    #: Resolution the envelope's z limits are read to [m].
    z_grid_m: float = 0.010
    #: Photographs (random steady frames) looked at per station.
    n_photos: int = 3
    #: Stations with fewer particles on their photographs are dropped.
    min_per_station: int = 5

    def __post_init__(self) -> None:
        if self.n_per_bin < 1 or self.min_per_bin < 1:
            raise ValueError("n_per_bin and min_per_bin must be at least 1")
        if not (self.speed_noise_mps >= 0 and math.isfinite(self.speed_noise_mps)):
            raise ValueError("speed_noise_mps must be a finite number >= 0")
        for name in ("bin_width_deg", "x_station_m", "station_halfwidth_m", "z_grid_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")
        if self.n_photos < 1 or self.min_per_station < 1:
            raise ValueError("n_photos and min_per_station must be at least 1")

    def describe(self) -> list[str]:
        """The method in words, for the comment lines of the recordings files."""
        return [
            f"velocity: at most {self.n_per_bin} distinct tracked particles per {self.bin_width_deg:g} deg bin, "
            f"one reading each on a random frame; bins with fewer than {self.min_per_bin} dropped",
            f"tracking noise: {self.speed_noise_mps:.3g} m/s per velocity component (Gaussian)",
            f"envelope: stations every {1000 * self.x_station_m:g} mm, particles within "
            f"{1000 * self.station_halfwidth_m:g} mm of the grid line on {self.n_photos} photographs, "
            f"lowest and highest read to {1000 * self.z_grid_m:g} mm",
        ]


@dataclass
class SyntheticRecordings:
    """What the synthetic rig recorded of one run."""

    #: Velocity by angle per zone, flow order, v_std NaN (the rig reports none).
    tables: dict[str, VelocityTable]
    #: Free-stream envelope read off the grid, or None when no station had enough particles.
    envelope: Optional[Envelope]
    settings: SamplingSettings
    #: The readings behind each table: zone -> id, t_s, theta_deg, speed_mps (true), speed_read_mps.
    readings: dict[str, pd.DataFrame] = field(default_factory=dict)

    @property
    def zones(self) -> list[str]:
        """Zones with something recorded, in the transfer's order."""
        out = ["trajectory"] if self.envelope is not None else []
        return out + [z for z in ("hood", "spoon") if z in self.tables]


def read_speed(speed_mps: np.ndarray, noise_mps: float, rng: np.random.Generator) -> np.ndarray:
    r"""Speeds as a tracker reads them: the length of the velocity plus isotropic noise.

    Parameters
    ----------
    speed_mps : true speeds in the camera plane [m/s]
    noise_mps : standard deviation of the error of each velocity component [m/s]
    rng : source of the noise

    Returns
    -------
    :math:`\sqrt{(v + e_1)^2 + e_2^2}` with :math:`e_i \sim N(0, \sigma)` [m/s]; the
    direction of the true velocity does not matter because the noise is isotropic.
    """
    v = np.asarray(speed_mps, dtype=float)
    if noise_mps == 0 or v.size == 0:
        return v.copy()
    e = rng.standard_normal((2, v.size)) * noise_mps
    return np.hypot(v + e[0], e[1])


def sample_zone(zone: str, samples: pd.DataFrame, theta_range_deg: tuple[float, float],
                rng: np.random.Generator, settings: SamplingSettings = SamplingSettings(),
                source: str = "") -> tuple[VelocityTable, pd.DataFrame]:
    """Track at most ``n_per_bin`` distinct particles per bin, once each, and bin their readings.

    Parameters
    ----------
    zone : ``"hood"`` or ``"spoon"``
    samples : liner-layer samples, columns ``id``, ``t_s`` [s], ``theta_deg`` [deg],
        ``speed_mps`` [m/s] (``DemResult.layer_samples[zone]``)
    theta_range_deg : the arc's angular range [deg]; bins centred outside it are not read
    rng : source of every random choice
    settings : the sampling (:class:`SamplingSettings`)

    Returns
    -------
    table : the bins with at least ``min_per_bin`` particles, flow order, v_std NaN
    readings : one row per reading: id, t_s, theta_deg, speed_mps (true), speed_read_mps
    """
    w = settings.bin_width_deg
    lo, hi = sorted(theta_range_deg)
    s = samples[["id", "t_s", "theta_deg", "speed_mps"]]
    s = s[np.isfinite(s["theta_deg"].to_numpy()) & np.isfinite(s["speed_mps"].to_numpy())]
    b = np.floor(s["theta_deg"].to_numpy() / w + 0.5).astype(int)
    keep = (b * w >= lo - 1e-9) & (b * w <= hi + 1e-9)
    s = s[keep].assign(bin=b[keep])
    # One random permutation does both draws: the first row of each (bin, id) in the
    # shuffled order is a random frame of that particle in that bin, and the first
    # n_per_bin distinct ids of a bin in that order are a random subset of its particles.
    s = s.iloc[rng.permutation(len(s))]
    s = s.drop_duplicates(["bin", "id"]).groupby("bin", sort=False).head(settings.n_per_bin)
    counts = s.groupby("bin")["id"].transform("size").to_numpy() if len(s) else np.array([], dtype=int)
    s = s[counts >= settings.min_per_bin].sort_values(["bin", "id"], kind="stable")
    # Noise drawn in (bin, id) order, so a reading depends on the seed and the choice only.
    s = s.assign(speed_read_mps=read_speed(s["speed_mps"].to_numpy(), settings.speed_noise_mps, rng))
    t = bin_speeds(zone, s["theta_deg"].to_numpy(), s["speed_read_mps"].to_numpy(), bin_width_deg=w,
                   theta_range_deg=(lo, hi), source=source)
    table = VelocityTable(zone, t.theta_deg, t.v_avg_mps, t.v_min_mps, t.v_max_mps, None, t.n, source=source)
    return table, s.drop(columns="bin").reset_index(drop=True)


def read_envelope(free_points: pd.DataFrame, rng: np.random.Generator,
                  settings: SamplingSettings = SamplingSettings(), source: str = "") -> Optional[Envelope]:
    """The free stream's lower and upper limit read off a grid at x stations.

    Parameters
    ----------
    free_points : free-stream points, columns ``id``, ``t_s`` [s], ``x_m`` [m], ``z_m`` [m]
        (``DemResult.free_points``)
    rng : source of the choice of photographs
    settings : the stations, the grid and the photographs (:class:`SamplingSettings`)

    Returns
    -------
    The envelope at the stations that had at least ``min_per_station`` particles on their
    photographs, z rounded to the nearest ``z_grid_m`` [m]; None when none had.
    """
    if free_points is None or len(free_points) == 0:
        return None
    x = free_points["x_m"].to_numpy(float)
    z = free_points["z_m"].to_numpy(float)
    t = free_points["t_s"].to_numpy(float)
    step, half, grid = settings.x_station_m, settings.station_halfwidth_m, settings.z_grid_m
    k = np.floor(x / step + 0.5).astype(int)
    near = np.abs(x - k * step) <= half
    xs, lo, hi = [], [], []
    for station in np.unique(k[near]):
        here = near & (k == station)
        frames = np.unique(t[here])
        photos = rng.choice(frames, size=min(settings.n_photos, frames.size), replace=False)
        seen = here & np.isin(t, photos)
        if np.count_nonzero(seen) < settings.min_per_station:
            continue
        xs.append(station * step)
        lo.append(np.round(z[seen].min() / grid) * grid)
        hi.append(np.round(z[seen].max() / grid) * grid)
    if not xs:
        return None
    return Envelope(np.array(xs), np.array(lo), np.array(hi), source=source)


def synthesize(result, rng: np.random.Generator, settings: SamplingSettings = SamplingSettings()) -> SyntheticRecordings:
    """Record a reduced DEM run the way the rig records (see the module docstring).

    Parameters
    ----------
    result : a :class:`~chutecli.analysis.dem_reduce.DemResult` with ``layer_samples``
        and ``free_points`` (as :func:`~chutecli.analysis.dem_reduce.reduce_run` returns)
    rng : the only source of randomness; seed it to fix the recordings
    settings : the sampling
    """
    arcs = {kind: arc.model_dump() for kind, arc in result.manifest.arcs.items()}
    source = f"synthetic, from {result.directory}"
    tables, readings = {}, {}
    for zone in ("hood", "spoon"):  # a fixed order: the draws, hence the seed's meaning, do not depend on dict order
        if zone not in arcs or zone not in result.layer_samples:
            continue
        arc = arcs[zone]
        table, read = sample_zone(zone, result.layer_samples[zone], (arc["theta_start_deg"], arc["theta_end_deg"]),
                                  rng, settings, source=source)
        if table.theta_deg.size:
            tables[zone], readings[zone] = table, read
    envelope = read_envelope(result.free_points, rng, settings, source=source)
    return SyntheticRecordings(tables, envelope, settings, readings)


def binned_frame(table: VelocityTable) -> pd.DataFrame:
    """A velocity table in the recordings' binned CSV columns (no v_std)."""
    return pd.DataFrame({c: getattr(table, c) for c in BINNED_COLUMNS})


def write_recordings(rec: SyntheticRecordings, folder: str | Path, header: list[str]) -> dict[str, Path]:
    """Write ``{zone}.csv`` for every recorded zone, each headed by ``# `` comment lines.

    Speeds are written to 1 mm/s and positions to 1 mm (the grid's z values are whole
    centimetres anyway); counts as whole numbers.  Returns zone -> path.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    comments = "".join(f"# {line}\n" for line in header)
    out: dict[str, Path] = {}
    if rec.envelope is not None:
        env = rec.envelope
        rows = "".join(f"{x:.3f},{lo:.3f},{hi:.3f}\n" for x, lo, hi in zip(env.x_m, env.z_lower_m, env.z_upper_m))
        out["trajectory"] = folder / "trajectory.csv"
        write_text(out["trajectory"], comments + ",".join(ENVELOPE_COLUMNS) + "\n" + rows)
    for zone, t in rec.tables.items():
        rows = "".join(f"{th:g},{a:.3f},{lo:.3f},{hi:.3f},{int(n)}\n"
                       for th, a, lo, hi, n in zip(t.theta_deg, t.v_avg_mps, t.v_min_mps, t.v_max_mps, t.n))
        out[zone] = folder / f"{zone}.csv"
        write_text(out[zone], comments + ",".join(BINNED_COLUMNS) + "\n" + rows)
    return out


def settings_record(settings: SamplingSettings) -> dict:
    """The settings with their units, for truth.json."""
    d = asdict(settings)
    d["noise_model"] = ("speed read = |v + e| with e ~ N(0, speed_noise_mps) per velocity component, "
                        f"speed_noise_mps = sqrt(2) sigma_x / dt (default sigma_x = {1000 * POSITION_ERROR_M:g} mm, "
                        f"dt = {1000 * FRAME_GAP_S:g} ms)")
    return d
