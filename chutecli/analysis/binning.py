"""Reduce particle positions and velocities to velocity-by-angle tables.

One code path serves rig recordings (raw tracks from high-speed video) and DEM dumps,
so the two are binned identically: the paper's 5 deg increments, each bin centred on
a multiple of its width (the 45 deg bin holds 42.5 <= θ < 47.5).
"""

from __future__ import annotations

import numpy as np

from chutecli.geometry.arcs import arc_theta as arc_angle_deg
from chutecli.tables import Tracks, VelocityTable

#: The paper tracked particles "at five degree increments".
BIN_WIDTH_DEG = 5.0


def bin_index(theta_deg, bin_width_deg: float = BIN_WIDTH_DEG) -> np.ndarray:
    """The bin each angle [deg] falls in: bin i is centred on i x ``bin_width_deg`` [deg] and holds
    (i - 1/2) w <= θ < (i + 1/2) w (the 45 deg bin of 5 deg holds 42.5 <= θ < 47.5)."""
    return np.floor(np.asarray(theta_deg, dtype=float) / bin_width_deg + 0.5).astype(np.int64)


class SpeedBins:
    """Speeds by angular bin, accumulated batch by batch (a DEM run frame by frame).

    Per bin it holds the count, mean, sum of squared deviations from the mean, min and
    max, merged with Chan, Golub & LeVeque's (1979) pairwise update, so a run's table
    needs no more memory than its bins whatever the number of samples.  The table of
    any split into batches equals the table of all samples at once, to rounding.

    Parameters
    ----------
    bin_width_deg : bin width [deg]; bins are centred on its multiples (the 45 deg bin
        holds 42.5 <= θ < 47.5)
    """

    def __init__(self, bin_width_deg: float = BIN_WIDTH_DEG) -> None:
        self.bin_width_deg = float(bin_width_deg)
        self._index = np.array([], dtype=np.int64)
        self._n = np.array([], dtype=float)
        self._mean = np.array([], dtype=float)
        self._m2 = np.array([], dtype=float)
        self._min = np.array([], dtype=float)
        self._max = np.array([], dtype=float)

    def add(self, theta_deg, speed_mps) -> "SpeedBins":
        """Add samples: angular positions [deg] and speeds [m/s]; non-finite pairs are dropped."""
        theta = np.asarray(theta_deg, dtype=float).ravel()
        speed = np.asarray(speed_mps, dtype=float).ravel()
        if theta.shape != speed.shape:
            raise ValueError("theta_deg and speed_mps must have the same length")
        keep = np.isfinite(theta) & np.isfinite(speed)
        theta, speed = theta[keep], speed[keep]
        if not speed.size:
            return self
        index, inverse = np.unique(bin_index(theta, self.bin_width_deg), return_inverse=True)
        n = np.bincount(inverse).astype(float)
        mean = np.bincount(inverse, speed) / n
        m2 = np.bincount(inverse, (speed - mean[inverse]) ** 2)
        low = np.full(index.size, np.inf)
        high = np.full(index.size, -np.inf)
        np.minimum.at(low, inverse, speed)
        np.maximum.at(high, inverse, speed)
        self._merge(index, n, mean, m2, low, high)
        return self

    @property
    def n_samples(self) -> int:
        """Samples added so far (in every bin, inside a table's range or not)."""
        return int(self._n.sum())

    def _merge(self, index, n, mean, m2, low, high) -> None:
        union = np.union1d(self._index, index)
        old, new = np.searchsorted(union, self._index), np.searchsorted(union, index)
        n_a, mean_a, m2_a = (np.zeros(union.size) for _ in range(3))
        low_a, high_a = np.full(union.size, np.inf), np.full(union.size, -np.inf)
        n_a[old], mean_a[old], m2_a[old], low_a[old], high_a[old] = self._n, self._mean, self._m2, self._min, self._max
        n_b, mean_b, m2_b = (np.zeros(union.size) for _ in range(3))
        n_b[new], mean_b[new], m2_b[new] = n, mean, m2
        total = n_a + n_b
        delta = mean_b - mean_a
        self._mean = mean_a + delta * n_b / total
        self._m2 = m2_a + m2_b + delta ** 2 * n_a * n_b / total
        low_a[new], high_a[new] = np.minimum(low_a[new], low), np.maximum(high_a[new], high)
        self._index, self._n, self._min, self._max = union, total, low_a, high_a

    def table(self, zone: str, *, theta_range_deg: tuple[float, float] | None = None,
              source: str = "") -> VelocityTable:
        """The velocity table in flow order (the hood runs towards decreasing θ, the spoon towards
        increasing θ); ``theta_range_deg`` keeps only bins whose centre lies in that closed range."""
        centres = self._index * self.bin_width_deg
        keep = np.ones(centres.size, dtype=bool)
        if theta_range_deg is not None:
            lo, hi = sorted(theta_range_deg)
            keep = (centres >= lo - 1e-9) & (centres <= hi + 1e-9)
        order = np.argsort(-centres[keep] if zone == "hood" else centres[keep], kind="stable")
        n = self._n[keep][order]
        with np.errstate(invalid="ignore", divide="ignore"):
            std = np.where(n > 1, np.sqrt(self._m2[keep][order] / (n - 1)), np.nan)
        return VelocityTable(zone, centres[keep][order], self._mean[keep][order], self._min[keep][order],
                             self._max[keep][order], std, n, source=source)


def bin_speeds(
    zone: str,
    theta_deg,
    speed_mps,
    *,
    bin_width_deg: float = BIN_WIDTH_DEG,
    theta_range_deg: tuple[float, float] | None = None,
    source: str = "",
) -> VelocityTable:
    """Group speeds by angular bin: mean, min, max, sample standard deviation, count.

    Parameters
    ----------
    zone : ``"hood"`` or ``"spoon"``
    theta_deg : angular position of each sample [deg]
    speed_mps : speed of each sample [m/s]
    bin_width_deg : bin width [deg]; bins are centred on its multiples
    theta_range_deg : keep only bins whose centre lies in this closed range
    """
    return SpeedBins(bin_width_deg).add(theta_deg, speed_mps).table(zone, theta_range_deg=theta_range_deg,
                                                                     source=source)


def track_velocities(tracks: Tracks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions and speeds along each track by central differences in time.

    Returns
    -------
    x_m, z_m, speed_mps : at every interior point of every track with at least three
        points (end points have only one-sided differences, which the video's frame
        timing makes noisier, so they are dropped)
    """
    xs, zs, vs = [], [], []
    order = np.lexsort((tracks.t_s, tracks.track_id))
    tid, t, x, z = (a[order] for a in (tracks.track_id, tracks.t_s, tracks.x_m, tracks.z_m))
    starts = np.flatnonzero(np.r_[True, tid[1:] != tid[:-1]])
    ends = np.r_[starts[1:], tid.size]
    for s, e in zip(starts, ends):
        if e - s < 3:
            continue
        tt, xx, zz = t[s:e], x[s:e], z[s:e]
        if np.any(np.diff(tt) <= 0):
            raise ValueError(f"track {tid[s]:g} has repeated or unordered times")
        dt = tt[2:] - tt[:-2]
        vx = (xx[2:] - xx[:-2]) / dt
        vz = (zz[2:] - zz[:-2]) / dt
        xs.append(xx[1:-1])
        zs.append(zz[1:-1])
        vs.append(np.hypot(vx, vz))
    if not xs:
        empty = np.array([], dtype=float)
        return empty, empty, empty
    return np.concatenate(xs), np.concatenate(zs), np.concatenate(vs)


def bin_tracks(zone: str, centre_m: tuple[float, float], tracks: Tracks, **kwargs) -> VelocityTable:
    """Velocity-by-angle table of raw tracks on a hood or spoon arc."""
    x, z, v = track_velocities(tracks)
    theta = arc_angle_deg(zone, centre_m, x, z)
    return bin_speeds(zone, theta, v, source=tracks.source, **kwargs)
