"""Measure a bench run the way the rig's camera measures the test.

Pure functions on particle arrays (SI units), then a reader that applies them to a
run directory's dumps (columns looked up by name, :mod:`chutecli.dem.dumps`).

**Heap diameter.**  The particles are binned by their centre's distance ρ from the
heap's axis in annuli one particle diameter wide; an annulus's *coverage* is the
projected area of its particles (Σ π r²) over its area - what a camera looking down
sees of the belt hidden.  The heap's edge is where the coverage falls through
:data:`COVERAGE_EDGE` (interpolated between annulus centres): the outermost such
crossing, so that stray particles rolling away on the belt (sparse: their coverage is
tiny) do not count, as an experimenter ignores them on a side image.

**Heap height.**  The top of the highest particle inside the edge, above the belt.

Particles faster than :data:`IN_FLIGHT_MPS` (the hopper's falling stream, strays
rolling away) are not heap; at rest, when the heap is measured, there are none.

**Time to form the heap.**  From the start of the lift (the gate's opening) to the
first dump after which diameter and height stay within one particle diameter (the
resolution of both measures) of their final values (the median of the last three
dumps).  When the last dumps still differ by more than that, the heap was not at rest
when the run ended and the time is flagged as a lower bound.

**Heap profile and angle of repose** (the paper's side photographs).  The heap seen
from the side, looking along y: in columns :data:`PROFILE_COLUMN_DIAMETERS` of a particle
diameter wide across x, the top of the silhouette of the heap's particles (at rest,
inside its edge; each sphere
seen as a disc: its top above a column is z + √(r² - (x - x_i)²)).  These edge points
(``heap_profile.csv``: ``x_m`` from the axis, ``z_m`` above the belt) are what edge
detection on a side image gives.  The angle of repose is the slope of a straight line
fitted by least squares to the flank points of both sides, z against |x|, between
:data:`FLANK_LOW` and :data:`FLANK_HIGH` of the heap's height (the rounded top and the
toe, where strays lie, left out); its uncertainty is the fit's standard error.  The
same function measures a rig's edge points (``chute calibrate --profile``).

**Spread radius** (a top view of the belt at the end).  The radius round the heap's axis
within which :data:`SPREAD_SHARE` of the fill lies, the single particles that rolled
away from the heap included (a particle that left the modelled belt lies beyond any
radius; NaN when more than 1 - :data:`SPREAD_SHARE` of the fill left it).  The heap's
shape stops changing once rolling is harder than sliding, but a sphere rolling away on
the belt is stopped by its rolling resistance alone (it decelerates at about
(5/7) mu_r g, so it runs ∝ 1/mu_r): the strays tell rolling frictions apart where the
heap's shape no longer does, though their run-out too flattens as 1/mu_r (issue 14).  A
rig measures it on a photograph from above by counting the pellets outside a circle
(the fill's count from its mass).

**Discharge time** (hopper).  From the gate's opening until
:data:`DISCHARGED_SHARE` of the fill has left the hopper (mass above the outlet,
interpolated between dumps): the last few particles, which a camera sees trickle
out, do not set it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.dem.dumps import dump_files, iter_frames
from chutecli.dem.engine import read_manifest
from chutecli.errors import EngineError, RunError

#: Coverage (projected particle area over annulus area) at the heap's edge.  A single
#: layer of touching spheres covers 0.6-0.9 of the belt; strays a few per cent.
COVERAGE_EDGE = 0.5
#: Share of the fill that has left the hopper at the end of its discharge.
DISCHARGED_SHARE = 0.99
#: Dumps whose median gives a run's final heap.
FINAL_FRAMES = 3
#: A run whose final heap holds less than this share of the fill formed no heap.
MIN_HEAP_SHARE = 0.5
#: Particles faster than this are in flight, not heap [m/s]: the hopper's falling
#: stream (about 1.3 m/s after its 75 mm drop) and strays rolling away; the heap's own
#: surface avalanches run at a few tenths of a metre per second.
IN_FLIGHT_MPS = 0.5

#: Width of a column of the side profile, in particle diameters (half a diameter
#: resolves a flank of single spheres).
PROFILE_COLUMN_DIAMETERS = 0.5
#: The flank of the heap, as shares of its height, where the angle of repose is fitted.
FLANK_LOW, FLANK_HIGH = 0.2, 0.8
#: Fewest flank points for an angle of repose.
MIN_FLANK_POINTS = 4
#: Share of the fill inside the spread radius (the outermost tenth: the strays).
SPREAD_SHARE = 0.9

QUANTITIES = {
    "slump": ("heap_diameter_m", "heap_height_m", "heap_time_s", "angle_of_repose_deg", "spread_radius_m"),
    "hopper": ("heap_diameter_m", "heap_height_m", "heap_time_s", "angle_of_repose_deg", "spread_radius_m",
               "discharge_time_s"),
}


# --------------------------------------------------------------------------- pure measures
def annulus_coverage(rho_m: np.ndarray, radius_m: np.ndarray, bin_m: float,
                     rho_max_m: Optional[float] = None) -> tuple[np.ndarray, np.ndarray]:
    """Coverage of the belt in annuli of width ``bin_m`` round the heap's axis.

    Parameters
    ----------
    rho_m : distance of each particle's centre from the axis [m]
    radius_m : each particle's radius [m]
    bin_m : annulus width [m], > 0
    rho_max_m : outermost radius binned [m]; default the farthest particle

    Returns
    -------
    centres : radius of each annulus's middle [m]
    coverage : Σ π r² of the particles centred in it over its area [-] (above 1 where
        the heap is several layers deep)
    """
    if not bin_m > 0:
        raise ValueError(f"bin_m must be > 0, got {bin_m!r}")
    rho = np.asarray(rho_m, dtype=float)
    r = np.broadcast_to(np.asarray(radius_m, dtype=float), rho.shape)
    top = rho_max_m if rho_max_m is not None else (float(rho.max()) if rho.size else bin_m)
    n = max(1, int(math.ceil(top / bin_m)) + 1)
    edges = np.arange(n + 1) * bin_m
    area = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    covered, _ = np.histogram(rho, bins=edges, weights=np.pi * r**2)
    return 0.5 * (edges[1:] + edges[:-1]), covered / area


def edge_radius(centres_m: np.ndarray, coverage: np.ndarray, threshold: float = COVERAGE_EDGE) -> float:
    """Radius [m] where the coverage last falls through ``threshold``, outwards.

    Linear between the centres of the last annulus at or above the threshold and the
    next one.  0 when no annulus reaches it (no heap).
    """
    c = np.asarray(coverage, dtype=float)
    x = np.asarray(centres_m, dtype=float)
    above = np.flatnonzero(c >= threshold)
    if above.size == 0:
        return 0.0
    i = int(above[-1])
    if i + 1 >= c.size:
        return float(x[i])
    c0, c1 = c[i], c[i + 1]
    return float(x[i] + (c0 - threshold) / (c0 - c1) * (x[i + 1] - x[i]))


@dataclass(frozen=True)
class HeapState:
    """The heap in one frame, as the camera would measure it."""

    time_s: float
    diameter_m: float
    height_m: float
    mass_in_heap_kg: float
    mass_total_kg: float
    n_particles: int

    @property
    def angle_deg(self) -> float:
        """Slope of the cone with the heap's base and height [deg] (a summary, not calibrated)."""
        return math.degrees(math.atan2(self.height_m, self.diameter_m / 2)) if self.diameter_m > 0 else math.nan


def heap_state(x: np.ndarray, y: np.ndarray, z: np.ndarray, radius: np.ndarray, mass: np.ndarray, *,
               time_s: float, centre_xy_m: tuple[float, float] = (0.0, 0.0), surface_z_m: float = 0.0,
               bin_m: Optional[float] = None, below_z_m: Optional[float] = None,
               speed_mps: Optional[np.ndarray] = None, max_speed_mps: float = IN_FLIGHT_MPS) -> HeapState:
    """Diameter, height and mass of the heap formed by these particles.

    Parameters
    ----------
    x, y, z : centres [m]; radius [m]; mass [kg] (arrays of equal length)
    time_s : the frame's time [s]
    centre_xy_m : the heap's axis [m]
    surface_z_m : the belt's level [m]
    bin_m : annulus width [m]; default the largest particle diameter
    below_z_m : only particles whose centre is below this level count (the hopper's
        outlet: the material still in the hopper is not heap)
    speed_mps : each particle's speed [m/s]; those faster than ``max_speed_mps`` are in
        flight and do not count
    """
    x, y, z = (np.asarray(a, dtype=float) for a in (x, y, z))
    r = np.asarray(radius, dtype=float)
    mass = np.asarray(mass, dtype=float)
    keep = np.ones(x.size, dtype=bool) if below_z_m is None else z < below_z_m
    if speed_mps is not None:
        keep &= np.asarray(speed_mps, dtype=float) <= max_speed_mps
    if not keep.any():
        return HeapState(time_s, 0.0, 0.0, 0.0, float(mass.sum()), int(x.size))
    xs, ys, zs, rs, ms = x[keep], y[keep], z[keep], r[keep], mass[keep]
    rho = np.hypot(xs - centre_xy_m[0], ys - centre_xy_m[1])
    width = bin_m if bin_m is not None else 2 * float(rs.max())
    centres, cov = annulus_coverage(rho, rs, width)
    edge = edge_radius(centres, cov)
    inside = rho <= edge
    height = float(np.max(zs[inside] + rs[inside]) - surface_z_m) if inside.any() else 0.0
    return HeapState(time_s, 2 * edge, height, float(ms[inside].sum()), float(mass.sum()), int(x.size))


def side_profile(x: np.ndarray, z: np.ndarray, radius: np.ndarray, *, centre_x_m: float = 0.0,
                 surface_z_m: float = 0.0, column_m: float) -> pd.DataFrame:
    """Edge points of the heap's silhouette seen from the side (looking along y).

    Parameters
    ----------
    x, z : particle centres [m]; radius : their radii [m] (the particles at rest)
    centre_x_m : the heap's axis [m]; surface_z_m : the belt's level [m]
    column_m : width of a profile column [m], > 0

    Returns
    -------
    DataFrame ``x_m`` (column centre from the axis [m]), ``z_m`` (top of the silhouette
    above the belt [m]), one row per column that a particle covers, in x order.
    """
    if not column_m > 0:
        raise ValueError(f"column_m must be > 0, got {column_m!r}")
    x = np.asarray(x, dtype=float) - centre_x_m
    z = np.asarray(z, dtype=float) - surface_z_m
    r = np.broadcast_to(np.asarray(radius, dtype=float), x.shape)
    if x.size == 0:
        return pd.DataFrame({"x_m": [], "z_m": []})
    lo = math.floor(float(np.min(x - r)) / column_m)
    hi = math.ceil(float(np.max(x + r)) / column_m)
    centres = (np.arange(lo, hi) + 0.5) * column_m
    # every sphere against every column: (columns, particles); heaps are thousands of spheres
    dx = centres[:, None] - x[None, :]
    cover = r[None, :] ** 2 - dx**2
    top = np.where(cover >= 0, z[None, :] + np.sqrt(np.clip(cover, 0, None)), -np.inf).max(axis=1)
    seen = np.isfinite(top)
    return pd.DataFrame({"x_m": centres[seen], "z_m": top[seen]})


def angle_of_repose(x_m: np.ndarray, z_m: np.ndarray, *, low: float = FLANK_LOW,
                    high: float = FLANK_HIGH) -> tuple[float, float]:
    """Angle of repose [deg] and its standard error [deg] from a heap's side edge points.

    Parameters
    ----------
    x_m : horizontal position of each edge point from the heap's axis [m] (both sides)
    z_m : its height above the belt [m]
    low, high : the flank, as shares of the highest point, 0 <= low < high <= 1

    Returns
    -------
    (angle, standard error): the least-squares line z = a - b |x| through the flank
    points, angle = atan(b); (nan, nan) with fewer than :data:`MIN_FLANK_POINTS` points
    or a flank that does not fall outwards.
    """
    if not 0 <= low < high <= 1:
        raise ValueError(f"expected 0 <= low < high <= 1, got {low!r}, {high!r}")
    x = np.abs(np.asarray(x_m, dtype=float))
    z = np.asarray(z_m, dtype=float)
    if z.size == 0:
        return math.nan, math.nan
    top = float(np.max(z))
    flank = (z >= low * top) & (z <= high * top)
    if int(flank.sum()) < MIN_FLANK_POINTS or np.ptp(x[flank]) == 0:
        return math.nan, math.nan
    xf, zf = x[flank], z[flank]
    (slope, _), cov = np.polyfit(xf, zf, 1, cov="unscaled")
    residual = zf - np.polyval([slope, _], xf)
    dof = xf.size - 2
    s2 = float(residual @ residual) / dof if dof > 0 else 0.0
    if not slope < 0:
        return math.nan, math.nan
    b, sb = -float(slope), math.sqrt(max(0.0, s2 * float(cov[0, 0])))
    return math.degrees(math.atan(b)), math.degrees(sb / (1 + b**2))


def spread_radius(rho_m: np.ndarray, mass_kg: np.ndarray, fill_mass_kg: float,
                  share: float = SPREAD_SHARE) -> float:
    """Radius [m] round the heap's axis within which ``share`` of the fill lies.

    Parameters
    ----------
    rho_m : distance of each particle's centre from the axis [m] (the particles on the belt)
    mass_kg : each particle's mass [kg]
    fill_mass_kg : the fill's mass [kg], > 0: particles missing from the arrays (off the
        modelled belt) count as beyond every radius
    share : 0 < share <= 1

    Returns
    -------
    The distance of the particle at which the mass counted outwards from the axis first
    reaches ``share`` x the fill; NaN when the arrays hold less than that.
    """
    if not 0 < share <= 1:
        raise ValueError(f"share must lie in (0, 1], got {share!r}")
    if not fill_mass_kg > 0:
        raise ValueError(f"fill_mass_kg must be > 0, got {fill_mass_kg!r}")
    rho = np.asarray(rho_m, dtype=float)
    m = np.broadcast_to(np.asarray(mass_kg, dtype=float), rho.shape)
    order = np.argsort(rho)
    counted = np.cumsum(m[order])
    # a relative tolerance: the share of a fill of equal particles is a whole count
    reached = np.flatnonzero(counted >= share * fill_mass_kg * (1 - 1e-9))
    return float(rho[order][reached[0]]) if reached.size else math.nan


def formation_time(times_s: np.ndarray, diameters_m: np.ndarray, heights_m: np.ndarray, start_s: float,
                   tolerance_m: float, final_frames: int = FINAL_FRAMES) -> tuple[float, bool]:
    """Time from ``start_s`` until the heap stops changing [s], and whether it did.

    The heap has formed at the first frame from which every later frame's diameter and
    height lie within ``tolerance_m`` of the final values (the median of the last
    ``final_frames`` frames).  The flag is False when those last frames themselves
    spread wider than the tolerance: the heap was still moving when the run ended.
    """
    t = np.asarray(times_s, dtype=float)
    d = np.asarray(diameters_m, dtype=float)
    h = np.asarray(heights_m, dtype=float)
    use = t >= start_s - 1e-12
    t, d, h = t[use], d[use], h[use]
    if t.size == 0:
        raise ValueError("no frame after the start of the test")
    k = min(final_frames, t.size)
    d_end, h_end = float(np.median(d[-k:])), float(np.median(h[-k:]))
    off = (np.abs(d - d_end) > tolerance_m) | (np.abs(h - h_end) > tolerance_m)
    at_rest = bool(np.ptp(d[-k:]) <= tolerance_m and np.ptp(h[-k:]) <= tolerance_m)
    idx = np.flatnonzero(off)
    first = 0 if idx.size == 0 else int(idx[-1]) + 1
    first = min(first, t.size - 1)
    return float(t[first] - start_s), at_rest


def discharge_time(times_s: np.ndarray, mass_in_hopper_kg: np.ndarray, start_s: float,
                   share: float = DISCHARGED_SHARE) -> float:
    """Time from ``start_s`` until ``share`` of the hopper's mass at ``start_s`` has left [s].

    Linear between frames; NaN when the hopper never empties that far.
    """
    if not 0 < share <= 1:
        raise ValueError(f"share must lie in (0, 1], got {share!r}")
    t = np.asarray(times_s, dtype=float)
    m = np.asarray(mass_in_hopper_kg, dtype=float)
    use = t >= start_s - 1e-12
    t, m = t[use], m[use]
    if t.size == 0 or not m[0] > 0:
        return math.nan
    left = m[0] * (1 - share)
    below = np.flatnonzero(m <= left + 1e-15)
    if below.size == 0:
        return math.nan
    i = int(below[0])
    if i == 0:
        return 0.0
    f = (m[i - 1] - left) / (m[i - 1] - m[i])
    return float(t[i - 1] + f * (t[i] - t[i - 1]) - start_s)


# --------------------------------------------------------------------------- a run directory
@dataclass
class BenchMeasurement:
    """What the rig would have measured on one bench run."""

    test: str
    directory: str
    quantities: dict[str, float]
    fill_mass_kg: float
    fill_mass_target_kg: float
    final: dict
    at_rest: bool
    lost_kg: float
    flags: list[str] = field(default_factory=list)
    series: Optional[pd.DataFrame] = None
    wall_time_s: Optional[float] = None  # the engine's, from the run manifest
    profile: Optional[pd.DataFrame] = None  # side-image edge points of the final heap (x_m, z_m)

    def as_dict(self) -> dict:
        out = {k: v for k, v in asdict(self).items() if k not in ("series", "profile")}
        return out


def _frame_time(step: int, dt: float) -> float:
    return step * dt


def measure_run(directory: str | Path) -> BenchMeasurement:
    """Measure a bench run from its manifest and dumps (see the module docstring)."""
    directory = Path(directory)
    manifest = read_manifest(directory, kind="bench")
    if manifest.test is None or manifest.motion_start_s is None or manifest.fill_mass_target_kg is None:
        raise RunError(directory / "run.json", "a bench run needs test, motion_start_s and fill_mass_target_kg")
    test = manifest.test
    dt = manifest.timestep_s
    start = float(manifest.motion_start_s)
    d = max(manifest.particle_diameters_m)
    outlet = manifest.outlet_z_m
    top_r = manifest.top_radius_m
    cxy = tuple(manifest.centre_xy_m)
    files = dump_files(directory / "dumps")
    if not files:
        raise EngineError(f"{directory}: no dumps to measure")
    rows = []
    profiles: list[pd.DataFrame] = []  # the side profile of the last frames
    fill_mass = math.nan
    for path in files:
        for frame in iter_frames(path):
            t = _frame_time(frame.timestep, dt)
            if t < start - 0.5 * dt:
                continue
            x, y, z, r, m = frame["x"], frame["y"], frame["z"], frame["radius"], frame["mass"]
            speed = np.sqrt(frame["vx"] ** 2 + frame["vy"] ** 2 + frame["vz"] ** 2)
            state = heap_state(x, y, z, r, m, time_s=t, centre_xy_m=cxy, surface_z_m=manifest.surface_z_m,
                               bin_m=d, below_z_m=outlet, speed_mps=speed)
            # the heap's own particles: at rest, below the outlet, inside its edge (strays
            # lying on the belt beyond it are no flank)
            at_rest_now = (speed <= IN_FLIGHT_MPS) & (np.hypot(x - cxy[0], y - cxy[1]) <= state.diameter_m / 2)
            if outlet is not None:
                at_rest_now &= z < outlet
            profiles = [*profiles[-(FINAL_FRAMES - 1):], side_profile(
                x[at_rest_now], z[at_rest_now], r[at_rest_now], centre_x_m=cxy[0],
                surface_z_m=manifest.surface_z_m, column_m=PROFILE_COLUMN_DIAMETERS * d)]
            if math.isnan(fill_mass):
                fill_mass = float(m.sum())
            on_belt = np.ones(x.size, dtype=bool) if outlet is None else z < outlet
            row = {"time_s": t, "diameter_m": state.diameter_m, "height_m": state.height_m,
                   "mass_in_heap_kg": state.mass_in_heap_kg, "mass_total_kg": state.mass_total_kg,
                   "n_particles": state.n_particles,
                   "spread_radius_m": spread_radius(np.hypot(x[on_belt] - cxy[0], y[on_belt] - cxy[1]), m[on_belt],
                                                    fill_mass)}
            if outlet is not None:
                inside = (z >= outlet) & (np.hypot(x - cxy[0], y - cxy[1]) <= top_r)
                row["mass_in_hopper_kg"] = float(m[inside].sum())
            rows.append(row)
    if len(rows) < 2:
        raise EngineError(f"{directory}: fewer than two dumps after the start of the test")
    series = pd.DataFrame(rows)
    t = series["time_s"].to_numpy()
    tform, at_rest = formation_time(t, series["diameter_m"].to_numpy(), series["height_m"].to_numpy(), start, d)
    last = series.tail(FINAL_FRAMES)
    q = {
        "heap_diameter_m": float(last["diameter_m"].median()),
        "heap_height_m": float(last["height_m"].median()),
        "heap_time_s": tform,
        "spread_radius_m": float(last["spread_radius_m"].median()),
    }
    angles = [angle_of_repose(p["x_m"].to_numpy(), p["z_m"].to_numpy())[0] for p in profiles]
    q["angle_of_repose_deg"] = float(np.median(angles)) if all(math.isfinite(a) for a in angles) else math.nan
    flags = []
    if not math.isfinite(q["angle_of_repose_deg"]):
        flags.append("no angle of repose: the side profile has too few flank points")
    if not math.isfinite(q["spread_radius_m"]):
        flags.append(f"no spread radius: more than {1 - SPREAD_SHARE:.0%} of the fill left the modelled belt")
    elif np.ptp(last["spread_radius_m"].to_numpy()) > d:
        flags.append(f"particles still rolling away at the end of the run: spread_radius_m = {q['spread_radius_m']:.3g} m "
                     "is a lower bound")
    if not at_rest:
        flags.append(f"heap still changing at the end of the run: heap_time_s = {tform:.3g} s is a lower bound")
    if test == "hopper":
        q["discharge_time_s"] = discharge_time(t, series["mass_in_hopper_kg"].to_numpy(), start)
        if math.isnan(q["discharge_time_s"]):
            flags.append(f"the hopper did not discharge {100 * DISCHARGED_SHARE:g} % of its fill within the run")
    target = float(manifest.fill_mass_target_kg)
    if abs(fill_mass - target) > 0.05 * target:
        flags.append(f"filled {fill_mass:.4g} kg against the {target:.4g} kg of the vessel at bulk density")
    lost = float(fill_mass - series["mass_total_kg"].iloc[-1])
    if lost > 0.01 * fill_mass:
        flags.append(f"{lost / fill_mass:.1%} of the fill rolled off the modelled belt")
    final = {"heap_angle_deg": math.degrees(math.atan2(q["heap_height_m"], q["heap_diameter_m"] / 2))
             if q["heap_diameter_m"] > 0 else None,
             "mass_in_heap_share": float(last["mass_in_heap_kg"].median() / fill_mass) if fill_mass > 0 else None}
    if final["mass_in_heap_share"] is not None and final["mass_in_heap_share"] < MIN_HEAP_SHARE:
        flags.insert(0, f"NO HEAP: only {final['mass_in_heap_share']:.0%} of the fill lies in a heap at the end, the rest "
                        "spread out as single rolling particles; the heap's diameter, height and time describe no heap "
                        "and should not be interpolated (bracket where a heap forms)")
    return BenchMeasurement(test, str(directory), q, fill_mass, target, final, at_rest, lost, flags, series,
                            manifest.wall_time_s, profile=profiles[-1])


def write_measurement(result: BenchMeasurement, directory: Optional[Path] = None) -> list[Path]:
    """``bench.json`` (quantities, flags) and ``heap_series.csv`` (the heap in every dump)."""
    from chutecli.io import write_csv, write_json

    directory = Path(directory or result.directory)
    # bench.json lies in the run folder it describes: its own path is left out, it goes stale
    # when the folder is moved (every run is built beside its final place and moved there)
    stored = {k: v for k, v in result.as_dict().items() if k != "directory"}
    files = [write_json(directory / "bench.json", stored, stamp=False)]
    if result.series is not None:
        files.append(write_csv(directory / "heap_series.csv", result.series))
    if result.profile is not None:
        files.append(write_csv(directory / "heap_profile.csv", result.profile))
    return files
