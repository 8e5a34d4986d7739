"""Synthetic rig recordings: sample a DEM run the way the rig of Hastie, Grima & Wypych
(2008) recorded, so that ``chute diagnose`` can be tried on data whose cause is known.

The rig (the paper's section 5.1 and Table 2) filmed the hood at 1000 frames per
second and tracked particles *by hand* at 5 deg increments: 8 to 31 particles per bin,
each giving one speed from its positions on a few frames, reported as average, minimum,
maximum and count (no standard deviation).  Its trajectories (section 4) were read off
still photographs against a 100 mm square grid.  The functions here replay both on the
samples that :func:`chutecli.analysis.dem_reduce.reduce_run` keeps of a run's steady
window (``DemResult.layer_samples`` and ``DemResult.free_points``), with the observers
of :mod:`chutecli.analysis.observe` - the same code ``chute compare`` and ``chute
diagnose`` read a simulation with, so a synthetic recording and the simulation it is
compared with are read alike.  That module's docstring and docs/observation-model.md
describe the two methods (``tracked_particles``: at most ``n_per_bin`` distinct particles
per 5 deg bin, each read once with 0.141 m/s tracking noise per velocity component;
``grid_envelope``: the extremes of the particles 3 photographs show within 5 mm of a
station every 25 mm, their outline read to 10 mm) and the sources of every default.
The recordings' ``#`` header carries the method as a ``# method: {...}`` line.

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

from chutecli.analysis.binning import BIN_WIDTH_DEG
from chutecli.analysis.observe import OBSERVERS, particle_radius_m, read_speed  # noqa: F401 (read_speed: synth's API)
from chutecli.io import write_text
from chutecli.spec.model import GridEnvelope, TrackedParticles
from chutecli.tables import Envelope, VelocityTable

_TRACKED = TrackedParticles(kind="tracked_particles")
_GRID = GridEnvelope(kind="grid_envelope")
#: Table 2's counts run from 8 to 31 particles per bin; 14 is its 45 deg bin at 5 t/h.
N_PER_BIN = _TRACKED.count_per_bin
#: Fewer distinct particles than this in a bin and the rig reports nothing there.
MIN_PER_BIN = _TRACKED.min_per_bin
#: Position error of a hand-clicked particle centre, per coordinate and frame [m].
POSITION_ERROR_M = _TRACKED.position_error_m
#: Time between the two frames a speed is read from [s] (5 frames at 1000 fps).
FRAME_GAP_S = _TRACKED.frames_apart / _TRACKED.frame_rate_hz
#: Tracking noise per velocity component, sqrt(2) sigma_x / dt [m/s] (0.141 m/s).
SPEED_NOISE_MPS = _TRACKED.speed_noise_mps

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
    x_station_m: float = _GRID.station_spacing_m
    #: Particles within this distance of a station's grid line are read there [m].
    station_halfwidth_m: float = _GRID.station_halfwidth_m
    #: Resolution the envelope's z limits are read to [m].
    z_grid_m: float = _GRID.reading_resolution_m
    #: Photographs (random steady frames) looked at per station.
    n_photos: int = _GRID.photographs
    #: Stations with fewer particles on their photographs are dropped.
    min_per_station: int = _GRID.min_per_station
    #: What the envelope is read at: the particles' outline (``edge``) or their centres.
    reads: str = _GRID.reads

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

    def tracked(self) -> TrackedParticles:
        """The velocity sampling as the recording method it is (what ``# method:`` lines carry)."""
        return TrackedParticles(kind="tracked_particles", count_per_bin=self.n_per_bin, min_per_bin=self.min_per_bin,
                                bin_width_deg=self.bin_width_deg, tracking_noise_mps=self.speed_noise_mps)

    def grid(self) -> GridEnvelope:
        """The envelope reading as the recording method it is."""
        return GridEnvelope(kind="grid_envelope", station_spacing_m=self.x_station_m,
                            station_halfwidth_m=self.station_halfwidth_m, photographs=self.n_photos,
                            reading_resolution_m=self.z_grid_m, reads=self.reads, min_per_station=self.min_per_station)

    def describe(self) -> list[str]:
        """The method in words, for the comment lines of the recordings files."""
        return [
            f"velocity: at most {self.n_per_bin} distinct tracked particles per {self.bin_width_deg:g} deg bin, "
            f"one reading each on a random frame; bins with fewer than {self.min_per_bin} dropped",
            f"tracking noise: {self.speed_noise_mps:.3g} m/s per velocity component (Gaussian)",
            f"envelope: stations every {1000 * self.x_station_m:g} mm, particles within "
            f"{1000 * self.station_halfwidth_m:g} mm of the grid line on {self.n_photos} photographs, "
            f"lowest and highest ({'outline' if self.reads == 'edge' else 'centre'}) read to {1000 * self.z_grid_m:g} mm",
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


def sample_zone(zone: str, samples: pd.DataFrame, theta_range_deg: tuple[float, float],
                rng: np.random.Generator, settings: SamplingSettings = SamplingSettings(),
                source: str = "") -> tuple[VelocityTable, pd.DataFrame]:
    """Track at most ``n_per_bin`` distinct particles per bin, once each, and bin their readings.

    The ``tracked_particles`` observer of :mod:`chutecli.analysis.observe` (the code
    ``compare`` and ``diagnose`` read the simulation with).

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
    return OBSERVERS["tracked_particles"].record_dem(settings.tracked(), zone, samples, theta_range_deg, rng, source)


def read_envelope(free_points: pd.DataFrame, rng: np.random.Generator,
                  settings: SamplingSettings = SamplingSettings(), source: str = "",
                  radius_m: float = 0.0) -> Optional[Envelope]:
    """The free stream's lower and upper limit read off a grid at x stations.

    The ``grid_envelope`` observer of :mod:`chutecli.analysis.observe`.

    Parameters
    ----------
    free_points : free-stream points, columns ``id``, ``t_s`` [s], ``x_m`` [m], ``z_m`` [m]
        (``DemResult.free_points``)
    rng : source of the choice of photographs
    settings : the stations, the grid and the photographs (:class:`SamplingSettings`)
    radius_m : particle radius [m]: an ``edge`` reading sees a particle's outline, a
        radius beyond its centre (0: the centres)

    Returns
    -------
    The envelope at the stations that had at least ``min_per_station`` particles on their
    photographs, z rounded to the nearest ``z_grid_m`` [m]; None when none had.
    """
    return OBSERVERS["grid_envelope"].record_dem(settings.grid(), free_points, radius_m, rng, source)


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
    envelope = read_envelope(result.free_points, rng, settings, source=source,
                             radius_m=particle_radius_m(result.manifest))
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
        write_text(out["trajectory"], comments + method_line(rec.settings.grid()) + ",".join(ENVELOPE_COLUMNS) + "\n" + rows)
    for zone, t in rec.tables.items():
        rows = "".join(f"{th:g},{a:.3f},{lo:.3f},{hi:.3f},{int(n)}\n"
                       for th, a, lo, hi, n in zip(t.theta_deg, t.v_avg_mps, t.v_min_mps, t.v_max_mps, t.n))
        out[zone] = folder / f"{zone}.csv"
        write_text(out[zone], comments + method_line(rec.settings.tracked()) + ",".join(BINNED_COLUMNS) + "\n" + rows)
    return out


def method_line(method) -> str:
    """The ``# method: {...}`` header line a recordings file states its method with
    (:func:`chutecli.spec.recordings.header_method` reads it back)."""
    import yaml

    text = yaml.safe_dump(method.model_dump(exclude_none=True), default_flow_style=True, sort_keys=False, width=10**6)
    return f"# method: {text.strip()}\n"


def settings_record(settings: SamplingSettings) -> dict:
    """The settings with their units, for truth.json."""
    d = asdict(settings)
    d["noise_model"] = ("speed read = |v + e| with e ~ N(0, speed_noise_mps) per velocity component, "
                        f"speed_noise_mps = sqrt(2) sigma_x / dt (default sigma_x = {1000 * POSITION_ERROR_M:g} mm, "
                        f"dt = {1000 * FRAME_GAP_S:g} ms)")
    return d
