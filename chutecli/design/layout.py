"""Operating points of a design's envelope, and hood and spoon placed from a few numbers.

The search does not move centres blindly (most centres put the arc where no stream
meets it).  It places each surface on a stream it has computed: a point of the stream
(reached after ``t_s`` seconds of free flight), the angle the surface meets it at
(``alpha``) and the radius fix the arc's centre, so that the nominal operating point meets
the surface exactly there at that angle.  The other operating points meet it elsewhere;
their impacts are what the rules read.

Conventions (chutecli.geometry.arcs): a hood point is c + R(cos θ, sin θ), a spoon point
c + R(-cos θ, -sin θ), both flow along (sin θ, -cos θ).  A stream of direction φ (below
the horizontal: negative) meeting a surface at incidence α from inside its circle meets
the hood at θ = φ + 90 - α and the spoon at θ = φ + 90 + α.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from chutecli.geometry.arcs import arc_theta, first_impact
from chutecli.predict.transfer import Path2D
from chutecli.spec.model import Case, Converging, Hood, Spoon

#: Arc kept beyond the highest (hood) or lowest (spoon) centroid impact of the envelope [deg]:
#: the burden is thicker than its centroid line; 10 deg of a 1 m arc is 175 mm.
START_MARGIN_DEG = 10.0
#: Arc-angle limits of the case file (model.ArcAngle).
ARC_ANGLE_RANGE = (-10.0, 180.0)


@dataclass(frozen=True)
class OperatingPoint:
    belt_speed_mps: float
    feed_rate_tph: float
    receiving_speed_mps: float

    @property
    def label(self) -> str:
        return f"{self.belt_speed_mps:g} m/s, {self.feed_rate_tph:g} t/h"


def operating_points(case: Case) -> list[OperatingPoint]:
    """Every belt speed with every feed rate of ``design.envelope`` (the corners and what lies between)."""
    env = case.design.envelope
    fixed = case.receiving_conveyor.belt_speed_mps
    return [OperatingPoint(v, q, v if env.receiving_follows_feed else fixed)
            for v, q in itertools.product(sorted(set(env.belt_speeds_mps)), sorted(set(env.feed_rates_tph)))]


def nominal_point(case: Case) -> OperatingPoint:
    """The middle of the envelope, where each surface is placed on the stream."""
    env = case.design.envelope
    v = float(np.mean([min(env.belt_speeds_mps), max(env.belt_speeds_mps)]))
    q = float(np.mean([min(env.feed_rates_tph), max(env.feed_rates_tph)]))
    return OperatingPoint(v, q, v if env.receiving_follows_feed else case.receiving_conveyor.belt_speed_mps)


def case_at(case: Case, point: OperatingPoint, **parts) -> Case:
    """The case at one operating point, with ``parts`` (hood, spoon, receiving_conveyor) replaced.

    Measured entries belong to one operating point, so they are dropped: every impact is computed.
    """
    update = {
        "feed_conveyor": case.feed_conveyor.model_copy(update={"belt_speed_mps": point.belt_speed_mps,
                                                               "feed_rate_tph": point.feed_rate_tph}),
        "receiving_conveyor": case.receiving_conveyor.model_copy(update={"belt_speed_mps": point.receiving_speed_mps}),
        "chute_flow": case.chute_flow.model_copy(update={"hood_entry": None, "spoon_entry": None}),
    }
    update.update(parts)
    out = case.model_copy(update=update)
    out._source = case.source
    return out


def point_on(path: Path2D, t_s: float, dt_s: float) -> tuple[float, float, float, float]:
    """State (x, z, vx, vz) of a sampled path ``t_s`` seconds after its start."""
    i = min(int(t_s / dt_s), path.x_m.size - 2)
    return path.state(i, min(t_s / dt_s - i, 1.0))


def _centre(x: float, z: float, theta_deg: float, radius_m: float, sign: float) -> tuple[float, float]:
    t = math.radians(theta_deg)
    return (x - sign * radius_m * math.cos(t), z - sign * radius_m * math.sin(t))


def hood_on(state, alpha_deg: float, radius_m: float, theta_end_deg: float, width_m: float, liner: str) -> Hood:
    """A hood met by a stream in ``state`` (x, z, vx, vz) at incidence ``alpha_deg``; its start is provisional."""
    x, z, vx, vz = state
    theta = math.degrees(math.atan2(vz, vx)) + 90.0 - alpha_deg
    theta = float(np.clip(theta, theta_end_deg + 2.0, ARC_ANGLE_RANGE[1] - 1.0))
    return Hood(centre_m=_centre(x, z, theta, radius_m, 1.0), radius_m=float(radius_m),
                theta_start_deg=round(min(theta + START_MARGIN_DEG, ARC_ANGLE_RANGE[1]), 2),
                theta_end_deg=theta_end_deg, width_m=width_m, liner=liner)


def spoon_on(state, alpha_deg: float, radius_m: float, span_deg: float, width_m: float, liner: str,
             exit_straight_m: float = 0.0, belt_inclination_deg: float = 0.0,
             converging: Optional[tuple[float, float]] = None) -> Spoon:
    """A spoon met by a stream in ``state`` at incidence ``alpha_deg``, ``span_deg`` of arc after the impact.

    ``converging``: (share of the arc where a linear taper starts, exit width [m]).
    The arc ends at the latest where its direction is the receiving belt's (θ = 90 deg plus the
    belt's inclination): a spoon that throws the stream upwards only drops it from higher up.
    """
    x, z, vx, vz = state
    theta = math.degrees(math.atan2(vz, vx)) + 90.0 + alpha_deg
    last = 90.0 + belt_inclination_deg
    theta = float(np.clip(theta, ARC_ANGLE_RANGE[0] + 1.0, last - 2.0))
    end = min(theta + span_deg, last)
    start = round(max(theta - START_MARGIN_DEG, ARC_ANGLE_RANGE[0]), 2)
    end = round(end, 2)
    taper = None
    if converging is not None:  # (share of the arc where it starts, exit width)
        taper = Converging(from_theta_deg=start + converging[0] * (end - start), exit_width_m=converging[1])
    return Spoon(centre_m=_centre(x, z, theta, radius_m, -1.0), radius_m=float(radius_m), theta_start_deg=start,
                 theta_end_deg=end, width_m=width_m, liner=liner, exit_straight_m=float(exit_straight_m),
                 converging=taper)


def _circle_crossings(kind: str, centre, radius_m: float, path: Path2D) -> tuple[Optional[float], Optional[float]]:
    """θ of a path's first outward crossing of a circle, and of the inward crossing just before it (or None)."""
    d = np.hypot(path.x_m - centre[0], path.z_m - centre[1]) - radius_m
    entered = None
    for i in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:])):
        f = float(d[i] / (d[i] - d[i + 1]))
        theta = float(arc_theta(kind, centre, path.x_m[i] + f * (path.x_m[i + 1] - path.x_m[i]),
                                path.z_m[i] + f * (path.z_m[i + 1] - path.z_m[i])))
        if d[i] < 0 <= d[i + 1]:
            return theta, entered
        entered = theta
    return None, entered


def widen_to_catch(kind: str, arc, paths: list[Path2D]):
    """The arc with its start moved so that every path's centroid meets it ``START_MARGIN_DEG`` inside,
    but never so far back that a stream would strike the back of it where it enters the circle.

    Returns the arc, or None when some path cannot meet it from inside (checked with
    :func:`~chutecli.geometry.arcs.first_impact` on the arc returned).
    """
    lo, hi = ARC_ANGLE_RANGE
    impacts, entries = [], []
    for path in paths:
        theta, entered = _circle_crossings(kind, arc.centre_m, arc.radius_m, path)
        if theta is None:
            return None
        impacts.append(theta)
        if entered is not None:
            entries.append(entered)
    if kind == "hood":
        start = min(max(impacts) + START_MARGIN_DEG, hi, min(entries, default=hi + 1.0) - 0.5)
        ok = start - arc.theta_end_deg >= 2.0 and start > max(impacts)
    else:
        start = max(min(impacts) - START_MARGIN_DEG, lo, max(entries, default=lo - 1.0) + 0.5)
        ok = arc.theta_end_deg - start >= 2.0 and start < min(impacts)
    if not ok:
        return None
    update = {"theta_start_deg": float(start)}
    taper = getattr(arc, "converging", None)
    if taper is not None:  # the taper keeps its share of the arc as the start moves
        share = (taper.from_theta_deg - arc.theta_start_deg) / (arc.theta_end_deg - arc.theta_start_deg)
        update["converging"] = taper.model_copy(
            update={"from_theta_deg": float(start + share * (arc.theta_end_deg - start))})
    out = arc.model_copy(update=update)
    span = (out.theta_start_deg, out.theta_end_deg)
    if not all(first_impact(kind, out.centre_m, out.radius_m, span, p.x_m, p.z_m).found for p in paths):
        return None
    return out


def arc_length_m(arc) -> float:
    """Length of an arc's surface, its straight exit included [m]."""
    if arc is None:
        return 0.0
    return arc.radius_m * math.radians(abs(arc.theta_start_deg - arc.theta_end_deg)) + arc.exit_straight_m
