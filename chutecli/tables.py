"""The tables every method produces and every comparison reads.

Recordings, the Roberts model and DEM all reduce to the same two shapes, so that
they line up bin for bin: a velocity-by-angle table per zone (the paper's Table 2
columns plus the standard deviation) and a trajectory envelope (lower and upper
limit of the free stream against x in the pulley frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # imported where a table becomes a frame: a DEM deck needs the tables' types only
    import pandas as pd

VELOCITY_COLUMNS = ("theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "v_std_mps", "n")
ENVELOPE_COLUMNS = ("x_m", "z_lower_m", "z_upper_m")
TRACK_COLUMNS = ("track_id", "t_s", "x_m", "z_m")


def _array(values) -> np.ndarray:
    return np.asarray(values, dtype=float).reshape(-1)


@dataclass(frozen=True)
class VelocityTable:
    """Speed by angular position on an arc, one row per bin (angles in degrees).

    Missing cells are NaN (the paper's Table 2 has no row for 5 deg: framework in the way).
    """

    zone: str
    theta_deg: np.ndarray
    v_avg_mps: np.ndarray
    v_min_mps: np.ndarray = field(default=None)  # type: ignore[assignment]
    v_max_mps: np.ndarray = field(default=None)  # type: ignore[assignment]
    v_std_mps: np.ndarray = field(default=None)  # type: ignore[assignment]
    n: np.ndarray = field(default=None)  # type: ignore[assignment]
    source: str = ""

    def __post_init__(self) -> None:
        size = _array(self.theta_deg).size
        for name in VELOCITY_COLUMNS:
            value = getattr(self, name)
            arr = np.full(size, np.nan) if value is None else _array(value)
            if arr.size != size:
                raise ValueError(f"column {name} has {arr.size} values, theta_deg has {size}")
            object.__setattr__(self, name, arr)

    def to_frame(self) -> "pd.DataFrame":
        import pandas as pd

        frame = pd.DataFrame({name: getattr(self, name) for name in VELOCITY_COLUMNS})
        frame.insert(0, "zone", self.zone)
        return frame

    @property
    def valid(self) -> np.ndarray:
        """Rows that carry an average speed."""
        return np.isfinite(self.v_avg_mps)


@dataclass(frozen=True)
class Envelope:
    """Lower and upper limits of the free stream against x (pulley frame)."""

    x_m: np.ndarray
    z_lower_m: np.ndarray
    z_upper_m: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        for name in ENVELOPE_COLUMNS:
            object.__setattr__(self, name, _array(getattr(self, name)))

    def to_frame(self) -> "pd.DataFrame":
        import pandas as pd

        return pd.DataFrame({name: getattr(self, name) for name in ENVELOPE_COLUMNS})


@dataclass(frozen=True)
class Tracks:
    """Raw particle tracks from high-speed video: positions of each tracked particle in time."""

    track_id: np.ndarray
    t_s: np.ndarray
    x_m: np.ndarray
    z_m: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        for name in TRACK_COLUMNS:
            object.__setattr__(self, name, _array(getattr(self, name)))
