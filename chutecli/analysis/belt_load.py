"""The load on the receiving belt from a DEM run: where it lies across the belt, how fast, what spills.

Over the steady window, from the particle dumps:

* **On the belt**: particles whose centre is within the belt's length and width and less than
  ``LAYER_DIAMETERS`` parcel diameters above its surface (the belt is read from the run's own
  ``meshes/receiving_belt.stl``: a flat strip, inclined or not).
* **Along the belt**, in bins of ``BIN_M``: the mass on the belt, its centroid across the belt
  (``y`` from the belt's centre line, + to the left of travel), its spread (mass-weighted standard deviation of y) and its
  mean speed along the belt.
* **Landing** is the bin where the mass on the belt, summed from its upstream end, reaches
  ``LANDING_SHARE`` of the whole (so that a few strays upstream do not count); the load
  has **settled** from the first bin past it after which every bin moves within
  ``SETTLE_SHARE`` of the belt speed; the **distance to settle** is between the two.
* **Centring**: the mass-weighted mean y of everything on the belt from the landing on, with
  the standard error spread / √N, N the number of distinct particles seen there (a particle
  keeps its place across the belt from frame to frame, so the frames are not independent
  samples: their own scatter understated the error tenfold on a test run).
* **Spill**: particles seen beside the belt (W/2 < |y| ≤ W) below ``LAYER_DIAMETERS`` diameters
  above its surface, counted once each, as a share of the mass fed in the window.  A lower
  bound: a particle falling fast past the edge can leave the domain between two dumps; the
  mass balance's lost share (particles that left the domain outside the sink) bounds it from
  above.  With skirt boards (the run's ``meshes/skirts.stl``), a particle on the belt outside
  them (|y| > spacing/2, within their length) has escaped the skirts (under the gap or over
  the top) and counts as spilt too: ``off_belt_share`` and ``outside_skirts_share`` are the two
  parts, ``spill_share`` the particles in either, once each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import pandas as pd

from chutecli.dem.dumps import DumpFrame
from chutecli.geometry.mesh import read_stl

#: Particles with their centre this many parcel diameters above the belt's surface, or less, are on it.
LAYER_DIAMETERS = 3.0
#: Bin length along the belt [m].
BIN_M = 0.05
#: The load has landed at the bin where this share of the mass on the belt lies upstream.
LANDING_SHARE = 0.1
#: The load has settled where it moves within this share of the belt speed (and stays so downstream).
SETTLE_SHARE = 0.05
#: Columns of ``belt_load.csv``.
BELT_COLUMNS = ("s_m", "x_m", "mass_kg", "centroid_y_m", "spread_y_m", "speed_along_mps", "samples")


@dataclass(frozen=True)
class BeltFrame:
    """The receiving belt's surface: a start point, the direction of travel, the up normal, its width."""

    origin_m: np.ndarray
    along: np.ndarray
    normal: np.ndarray
    length_m: float
    width_m: float
    speed_mps: float
    #: y of the belt's centre line [m].
    centre_y_m: float = 0.0
    #: Skirt boards: half their clear spacing [m] and their extent along the belt (s from, s to) [m]; None without.
    skirt_half_spacing_m: Optional[float] = None
    skirt_s_m: Optional[tuple[float, float]] = None

    @classmethod
    def from_stl(cls, path: str | Path, speed_mps: float, skirts: str | Path | None = None) -> "BeltFrame":
        """The belt from its STL strip (``chutecli.geometry.transfer``: extruded across y, normals up), and
        the skirt boards from theirs when ``skirts`` names one (two boards at y = ±spacing/2)."""
        tri = read_stl(path).triangles.reshape(-1, 3)
        x_lo, x_hi = tri[:, 0].min(), tri[:, 0].max()
        start = tri[np.isclose(tri[:, 0], x_lo)].mean(axis=0)
        end = tri[np.isclose(tri[:, 0], x_hi)].mean(axis=0)
        along = (end - start) / np.linalg.norm(end - start)
        normal = np.array([-along[2], 0.0, along[0]])
        centre_y = float(0.5 * (tri[:, 1].min() + tri[:, 1].max()))
        half, extent = None, None
        if skirts is not None:
            boards = read_stl(skirts).triangles.reshape(-1, 3)
            half = float(np.abs(boards[:, 1] - centre_y).min())
            s = (boards - start) @ along
            extent = (float(s.min()), float(s.max()))
        return cls(start, along, normal, float(np.linalg.norm(end - start)), float(np.ptp(tri[:, 1])), float(speed_mps),
                   centre_y, half, extent)


@dataclass
class BeltLoad:
    """The receiving belt's load over a steady window."""

    profile: pd.DataFrame
    centroid_offset_m: float
    centroid_offset_se_m: float
    spread_m: float
    landing_s_m: Optional[float]
    settle_distance_m: Optional[float]
    settled_speed_mps: Optional[float]
    belt_speed_mps: float
    spill_kg: float
    spill_share: Optional[float]
    frames: int
    #: Distinct particles seen on the belt from the landing on.
    particles: int = 0
    #: The two parts of the spill: beside the belt, and on it outside the skirt boards (None without skirts).
    off_belt_share: Optional[float] = None
    outside_skirts_share: Optional[float] = None
    skirts: bool = False

    def summary(self) -> dict:
        return {
            "centroid_offset_m": self.centroid_offset_m, "centroid_offset_se_m": self.centroid_offset_se_m,
            "spread_m": self.spread_m, "landing_s_m": self.landing_s_m, "settle_distance_m": self.settle_distance_m,
            "settled_speed_mps": self.settled_speed_mps, "belt_speed_mps": self.belt_speed_mps,
            "spill_kg": self.spill_kg, "spill_share": self.spill_share, "off_belt_share": self.off_belt_share,
            "outside_skirts_share": self.outside_skirts_share, "skirts": self.skirts,
            "frames": self.frames, "particles": self.particles,
            "notes": "centroid y + to the left of travel; spill is a lower bound (particles seen beside the belt, "
                     "or on it outside the skirt boards)",
        }


def belt_load(frames: Iterable[DumpFrame], belt: BeltFrame, parcel_diameter_m: float,
              fed_kg: Optional[float] = None) -> BeltLoad:
    """Reduce the frames of a steady window to the belt's load (see the module notes).

    Parameters
    ----------
    frames : dump frames with ``id``, ``x``, ``y``, ``z``, ``vx``, ``vz``, ``mass``
    belt : the belt's surface and speed
    parcel_diameter_m : diameter of the simulated spheres [m] (sets the layer's depth)
    fed_kg : mass fed over the window [kg], for the spill share (None: no share)
    """
    n_bins = max(1, int(math.ceil(belt.length_m / BIN_M)))
    mass = np.zeros(n_bins)
    my, myy, mv, count = np.zeros(n_bins), np.zeros(n_bins), np.zeros(n_bins), np.zeros(n_bins, dtype=int)
    seen, off_belt, outside_skirts = {}, {}, {}
    n_frames = 0
    for f in frames:
        n_frames += 1
        p = np.column_stack([f["x"], f["y"], f["z"]]) - belt.origin_m
        s = p @ belt.along
        h = p @ belt.normal
        y = f["y"] - belt.centre_y_m
        v_along = f["vx"] * belt.along[0] + f["vz"] * belt.along[2]
        low = (h < LAYER_DIAMETERS * parcel_diameter_m) & (s >= 0) & (s < belt.length_m)
        on = low & (h > -0.5 * parcel_diameter_m) & (np.abs(y) <= belt.width_m / 2)
        # beside the belt: within half a belt width of its edges (farther is not this belt's material)
        beside = low & (np.abs(y) > belt.width_m / 2) & (np.abs(y) <= belt.width_m)
        for i, m in zip(f["id"][beside], f["mass"][beside]):
            off_belt[int(i)] = float(m)
        if belt.skirt_half_spacing_m is not None:
            s0, s1 = belt.skirt_s_m
            escaped = on & (np.abs(y) > belt.skirt_half_spacing_m) & (s >= s0) & (s <= s1)
            for i, m in zip(f["id"][escaped], f["mass"][escaped]):
                outside_skirts[int(i)] = float(m)
        k = np.minimum((s[on] / BIN_M).astype(int), n_bins - 1)
        m_on = f["mass"][on]
        np.add.at(mass, k, m_on)
        np.add.at(my, k, m_on * y[on])
        np.add.at(myy, k, m_on * y[on] ** 2)
        np.add.at(mv, k, m_on * v_along[on])
        np.add.at(count, k, 1)
        for i, b in zip(f["id"][on], k):
            seen.setdefault(int(i), int(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        centroid = my / mass
        spread = np.sqrt(np.maximum(myy / mass - centroid**2, 0.0))
        speed = mv / mass
    s_mid = (np.arange(n_bins) + 0.5) * BIN_M
    profile = pd.DataFrame({"s_m": s_mid, "x_m": belt.origin_m[0] + s_mid * belt.along[0],
                            "mass_kg": mass / max(n_frames, 1), "centroid_y_m": centroid, "spread_y_m": spread,
                            "speed_along_mps": speed, "samples": count})[list(BELT_COLUMNS)]
    landing = _landing_bin(mass)
    settled = _settled_bin(speed, mass, landing, belt.speed_mps)
    if landing is None:
        offset = se = spread_all = math.nan
    else:
        keep = slice(landing, None)
        total = mass[keep].sum()
        offset = float(my[keep].sum() / total)
        spread_all = float(math.sqrt(max(myy[keep].sum() / total - offset**2, 0.0)))
        distinct = sum(1 for b in seen.values() if b >= landing)
        se = spread_all / math.sqrt(distinct) if distinct > 1 else math.nan
    spill_kg = float(sum({**outside_skirts, **off_belt}.values()))

    def share(kg: float) -> Optional[float]:
        return kg / fed_kg if fed_kg else None

    skirted = belt.skirt_half_spacing_m is not None
    return BeltLoad(
        profile=profile, centroid_offset_m=offset, centroid_offset_se_m=se, spread_m=spread_all,
        landing_s_m=float(s_mid[landing]) if landing is not None else None,
        settle_distance_m=float(s_mid[settled] - s_mid[landing]) if settled is not None and landing is not None else None,
        settled_speed_mps=float(speed[settled]) if settled is not None else None,
        belt_speed_mps=belt.speed_mps, spill_kg=spill_kg,
        spill_share=share(spill_kg), frames=n_frames,
        particles=sum(1 for b in seen.values() if landing is not None and b >= landing),
        off_belt_share=share(float(sum(off_belt.values()))),
        outside_skirts_share=share(float(sum(outside_skirts.values()))) if skirted else None, skirts=skirted)


def _landing_bin(mass: np.ndarray) -> Optional[int]:
    if not mass.sum() > 0:
        return None
    return int(np.flatnonzero(np.cumsum(mass) >= LANDING_SHARE * mass.sum())[0])


def _settled_bin(speed: np.ndarray, mass: np.ndarray, landing: Optional[int], belt_speed: float) -> Optional[int]:
    """First bin from the landing on after which every loaded bin moves within SETTLE_SHARE of the belt."""
    if landing is None:
        return None
    tolerance = SETTLE_SHARE * max(belt_speed, 0.1)
    loaded = mass > 0
    off = [i for i in range(landing, len(speed)) if loaded[i] and not abs(speed[i] - belt_speed) <= tolerance]
    first = (off[-1] + 1) if off else landing
    later = [i for i in range(first, len(speed)) if loaded[i]]
    return later[0] if later else None
