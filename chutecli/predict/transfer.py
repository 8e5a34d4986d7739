"""Roberts' chute-flow model applied to a whole transfer described by a case.

The stream is followed from the head pulley to the receiving belt: discharge (the
burden centroid's path by the case's trajectory method), impact on the hood, flow
round the hood (eq. 2 with μ_E of eq. 1 evaluated along the flow), free fall from the
hood exit, impact on the spoon, flow through the spoon (eq. 3, converging section
included), free fall onto the receiving belt.  Either impact may be replaced by a
measured one (``chute_flow.hood_entry`` / ``spoon_entry``), as the paper did.

This module is the glue between the case file and the pure physics in
:mod:`chutecli.physics`; it adds no physics of its own beyond choosing which state
feeds which model.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import pandas as pd

from chutecli.constants import G
from chutecli.errors import CaseError
from chutecli.geometry.arcs import arc_point, first_impact, flow_direction
from chutecli.physics import chute_flow as cf
from chutecli.physics.flight import fly_states
from chutecli.physics.liner_loads import impact_normal_force_n, impact_pressure_pa, settled_load_depth_m
from chutecli.predict.trajectory import material_terminal_velocity, stream_launch, stream_width, study_trajectories
from chutecli.spec.model import Case

#: Time step of the sampled free-fall paths [s]: 0.2 ms moves a 5 m/s stream 1 mm,
#: a fifth of a pellet, so impact points are located well inside a particle diameter.
FLIGHT_DT_S = 2e-4
#: Longest free fall followed [s] (a 12 m drop).
FLIGHT_T_MAX_S = 1.6

# Design guidelines of this tool (stated so a reader can disagree with them).
IMPACT_ANGLE_GUIDELINE_DEG = 20.0  # beyond this an impact loses much speed and may bounce
THIN_STREAM_GUIDELINE = 0.25  # depth over width: Roberts' thin-stream assumption
BELT_SPEED_TOLERANCE = 0.10  # exit velocity along the receiving belt within ±10 % of belt speed
# A particle rebounding higher than this many diameters leaves the stream; at the
# paper's pellets this flags the spoon of its Figure 17(b) (3 m/s, position B).
BOUNCE_GUIDELINE_DIAMETERS = 10.0


@dataclass(frozen=True)
class Path2D:
    """A sampled free-flight path with its velocities."""

    x_m: np.ndarray
    z_m: np.ndarray
    vx_mps: np.ndarray
    vz_mps: np.ndarray

    def state(self, index: int, fraction: float = 0.0) -> tuple[float, float, float, float]:
        j = min(index + 1, self.x_m.size - 1)
        lerp = lambda a: float(a[index] + fraction * (a[j] - a[index]))  # noqa: E731
        return lerp(self.x_m), lerp(self.z_m), lerp(self.vx_mps), lerp(self.vz_mps)

    def upto(self, index: int, fraction: float = 0.0) -> "Path2D":
        x, z, vx, vz = self.state(index, fraction)
        return Path2D(
            np.r_[self.x_m[: index + 1], x],
            np.r_[self.z_m[: index + 1], z],
            np.r_[self.vx_mps[: index + 1], vx],
            np.r_[self.vz_mps[: index + 1], vz],
        )


def free_flight(x0: float, z0: float, vx0: float, vz0: float, terminal_velocity_mps: Optional[float]) -> Path2D:
    """Sample a free-flight path (vacuum or quadratic drag) with its velocities."""
    n = int(FLIGHT_T_MAX_S / FLIGHT_DT_S) + 1
    t = np.linspace(0.0, FLIGHT_T_MAX_S, n)
    x, z, vx, vz = fly_states(x0, z0, vx0, vz0, t, terminal_velocity_mps=terminal_velocity_mps)
    return Path2D(x[0], z[0], vx[0], vz[0])


#: Angles this close [deg] to an end of the flow or of a flight count as on the surface:
#: far below the 0.5 deg sampling, far above the integrator's rounding.
_ANGLE_SLACK_DEG = 1e-9


@dataclass(frozen=True)
class ZoneFlow:
    """The stream on one surface (hood or spoon)."""

    zone: str
    theta_deg: np.ndarray
    v_mps: np.ndarray
    depth_m: np.ndarray
    mu_e: np.ndarray
    entry_theta_deg: float
    entry_speed_mps: float
    entry_source: str  # "measured" (case file) or "computed" (trajectory / free fall)
    impact_speed_mps: float  # speed just before the impact (NaN when measured)
    incidence_deg: float  # angle between the incoming stream and the surface (NaN when measured)
    exit_theta_deg: float
    exit_speed_mps: float
    exit_direction_deg: float  # below the horizontal
    ended: str  # "exit", "left_surface" or "stalled"
    width_m: float
    straight_exit_speed_mps: float = math.nan
    #: (from, to) angles [deg] over which the stream flew clear of the surface.
    airborne_deg: tuple = ()
    #: Wall reaction per unit mass N/m [m/s²] at each sample (v²/R and the weight's normal part).
    normal_accel_mps2: np.ndarray = field(default_factory=lambda: np.array([]))
    #: The stream's impact angle to the surface [deg] from the computed trajectory, also when the entry is measured.
    trajectory_incidence_deg: float = math.nan

    def normal_pressure_pa(self, bulk_density_kgm3: float) -> np.ndarray:
        """Roberts' normal pressure on the liner at each sample [Pa]: ρ_b H N/m = (ṁ / (B v)) (v²/R + g_n)
        (:func:`chutecli.physics.liner_loads.arc_normal_pressure_pa` with H = ṁ / (ρ_b B v)); 0 where the stream flies."""
        return np.maximum(bulk_density_kgm3 * self.depth_m * self.normal_accel_mps2, 0.0)

    def on_surface(self, theta_deg: np.ndarray) -> np.ndarray:
        """True where the stream rides the surface: between entry and exit, outside every flight."""
        theta = np.asarray(theta_deg, dtype=float)
        lo, hi = sorted((self.entry_theta_deg, self.exit_theta_deg))
        riding = (theta >= lo - _ANGLE_SLACK_DEG) & (theta <= hi + _ANGLE_SLACK_DEG)
        for start, end in self.airborne_deg:
            a, b = sorted((start, end))
            # the take-off and landing angles themselves are on the surface
            riding &= ~((theta > a + _ANGLE_SLACK_DEG) & (theta < b - _ANGLE_SLACK_DEG))
        return riding

    def at(self, theta_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Speed [m/s] and depth [m] at the given angles [deg]; NaN where the stream is not on the surface."""
        theta = np.asarray(theta_deg, dtype=float)
        order = np.argsort(self.theta_deg, kind="stable")
        th, v, h = self.theta_deg[order], self.v_mps[order], self.depth_m[order]
        riding = self.on_surface(theta)
        return (np.where(riding, np.interp(theta, th, v), np.nan),
                np.where(riding, np.interp(theta, th, h), np.nan))

    def curve(self, values: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(θ, values) in flow order with a NaN between samples a flight separates, for drawing.

        ``values`` defaults to the speed; a plotted line then breaks where the stream flies.
        """
        values = self.v_mps if values is None else np.asarray(values, dtype=float)
        middle = 0.5 * (self.theta_deg[1:] + self.theta_deg[:-1])
        flight = ~self.on_surface(middle)
        cut = np.flatnonzero(flight) + 1
        return np.insert(self.theta_deg, cut, np.nan), np.insert(values, cut, np.nan)

    @property
    def max_depth_ratio(self) -> float:
        ok = np.isfinite(self.depth_m)
        return float(np.max(self.depth_m[ok] / self.width_m)) if ok.any() else math.nan

    def summary(self) -> dict:
        return {
            "entry_theta_deg": self.entry_theta_deg,
            "entry_speed_mps": self.entry_speed_mps,
            "entry_source": self.entry_source,
            "impact_speed_mps": self.impact_speed_mps,
            "impact_angle_deg": self.incidence_deg,
            "exit_theta_deg": self.exit_theta_deg,
            "exit_speed_mps": self.exit_speed_mps,
            "exit_direction_below_horizontal_deg": self.exit_direction_deg,
            "straight_exit_speed_mps": self.straight_exit_speed_mps,
            "ended": self.ended,
            "airborne_deg": [list(a) for a in self.airborne_deg],
            "mu_e_min": float(np.nanmin(self.mu_e)),
            "mu_e_max": float(np.nanmax(self.mu_e)),
            "stream_width_m": self.width_m,
            "max_depth_m": float(np.nanmax(self.depth_m)),
            "max_depth_over_width": self.max_depth_ratio,
        }


@dataclass(frozen=True)
class Check:
    """A design check: a value against a guideline."""

    name: str
    value: float
    limit: str
    ok: bool
    message: str

    def as_dict(self) -> dict:
        return {"name": self.name, "value": self.value, "limit": self.limit, "ok": self.ok, "message": self.message}


@dataclass
class TransferFlow:
    """Everything Roberts' model says about one case."""

    case: Case
    discharge: Path2D
    hood: Optional[ZoneFlow] = None
    free_fall: Optional[Path2D] = None
    spoon: Optional[ZoneFlow] = None
    landing: Optional[Path2D] = None
    landing_speed_along_belt_mps: float = math.nan
    checks: list[Check] = field(default_factory=list)

    @property
    def zones(self) -> list[ZoneFlow]:
        return [z for z in (self.hood, self.spoon) if z is not None]

    def table(self, extra_theta_deg: dict[str, np.ndarray] | None = None) -> pd.DataFrame:
        """Speed and depth per zone at every whole degree, at the ends of the flow and of each
        flight, and at the given extra angles; NaN where the stream flies clear of the surface."""
        frames = []
        for zone in self.zones:
            lo, hi = sorted((zone.entry_theta_deg, zone.exit_theta_deg))
            grid = np.arange(math.ceil(lo), math.floor(hi) + 1, 1.0)
            extra = np.asarray((extra_theta_deg or {}).get(zone.zone, []), dtype=float)
            ends = [zone.entry_theta_deg, zone.exit_theta_deg, *(a for flight in zone.airborne_deg for a in flight)]
            thetas = np.unique(np.r_[grid, extra[(extra >= lo) & (extra <= hi)], ends])
            v, depth = zone.at(thetas)
            frame = pd.DataFrame({"zone": zone.zone, "theta_deg": thetas, "v_mps": v, "depth_m": depth})
            frames.append(frame.iloc[::-1] if zone.zone == "hood" else frame)
        if not frames:
            return pd.DataFrame(columns=["zone", "theta_deg", "v_mps", "depth_m"])
        return pd.concat(frames, ignore_index=True)

    def summary(self) -> dict:
        out: dict = {"case": self.case.name, "zones": {}}
        for zone in self.zones:
            out["zones"][zone.zone] = zone.summary()
        if self.landing is not None:
            out["zones"]["receiving_conveyor"] = {
                "landing_x_m": float(self.landing.x_m[-1]),
                "landing_speed_mps": float(math.hypot(self.landing.vx_mps[-1], self.landing.vz_mps[-1])),
                "landing_speed_along_belt_mps": self.landing_speed_along_belt_mps,
            }
        out["liner_loads"] = self.liner_loads()
        out["checks"] = [c.as_dict() for c in self.checks]
        return out

    def liner_loads(self) -> dict:
        """Per zone, the analytic liner loads (:mod:`chutecli.physics.liner_loads`): the impact pressure of
        the stream where it meets the surface (momentum flux over the footprint, no rebound) and the
        peak of Roberts' normal pressure along the arc, with where they are."""
        rho_b = self.case.material.bulk_density_kgm3
        mdot = self.case.feed_conveyor.mass_flow_kgs
        out = {}
        for zone in self.zones:
            entry = {}
            speed = zone.impact_speed_mps if math.isfinite(zone.impact_speed_mps) else zone.entry_speed_mps
            angle = zone.incidence_deg if math.isfinite(zone.incidence_deg) else zone.trajectory_incidence_deg
            if math.isfinite(angle) and 0 < angle <= 90 and speed > 0:
                force = impact_normal_force_n(mdot, speed, angle)
                entry.update(impact_theta_deg=zone.entry_theta_deg, impact_speed_mps=speed, impact_angle_deg=angle,
                             impact_normal_force_n=force,
                             impact_pressure_pa=impact_pressure_pa(force, mdot / (rho_b * speed), angle))
            if zone.normal_accel_mps2.size == zone.theta_deg.size and zone.theta_deg.size:
                p = zone.normal_pressure_pa(rho_b)
                i = int(np.nanargmax(p))
                entry.update(peak_arc_pressure_pa=float(p[i]), peak_arc_theta_deg=float(zone.theta_deg[i]))
            out[zone.zone] = entry
        return out

    def describe(self) -> list[str]:
        lines = [f"{self.case.name}: Roberts chute flow"]
        for z in self.zones:
            src = "measured" if z.entry_source == "measured" else f"computed, impact {z.incidence_deg:.1f} deg"
            lines.append(
                f"  {z.zone}: enters at {z.entry_theta_deg:.1f} deg with {z.entry_speed_mps:.3f} m/s ({src}); "
                f"{'exits' if z.ended == 'exit' else z.ended.replace('_', ' ')} at {z.exit_theta_deg:.1f} deg "
                f"with {z.exit_speed_mps:.3f} m/s"
            )
        for c in self.checks:
            lines.append(f"  check {c.name}: {'ok' if c.ok else 'WARNING'} - {c.message}")
        return lines


def _mu_at(case: Case, liner: str, speed_mps: float, width_m: float) -> float:
    if case.chute_flow.equivalent_friction is not None:
        return case.chute_flow.equivalent_friction
    depth = cf.stream_depth(case.feed_conveyor.mass_flow_kgs, case.material.bulk_density_kgm3, width_m, speed_mps)
    return float(cf.equivalent_friction(case.liner(liner).wall_friction, case.chute_flow.k_v, depth, width_m))


def _drag(case: Case) -> Optional[float]:
    return material_terminal_velocity(case) if case.chute_flow.air_drag else None


def _impact_on(case: Case, kind: str, path: Path2D) -> tuple[float, float, float, float, Path2D]:
    """Impact of a free path on the case's hood or spoon: (θ, speed after, speed before, incidence, path)."""
    arc = getattr(case, kind)
    hit = first_impact(kind, arc.centre_m, arc.radius_m, (arc.theta_start_deg, arc.theta_end_deg), path.x_m, path.z_m)
    if not hit.found:
        raise CaseError(
            case.source or "<case>",
            kind,
            f"{hit.reason}: the stream cannot reach the {kind}; {arc_suggestion(kind, arc, path)}",
        )
    _, _, vx, vz = path.state(hit.index, hit.fraction)
    tx, tz = flow_direction(hit.theta_deg)
    width = min(stream_width(case), arc.width_m)
    mu = _mu_at(case, arc.liner, math.hypot(vx, vz), width)
    after, incidence = cf.impact_speed((vx, vz), (float(tx), float(tz)), mu, case.chute_flow.impact_loss_factor)
    if after <= cf.STALL_SPEED_MPS:  # what Roberts' flow can start from
        raise CaseError(
            case.source or "<case>",
            kind,
            f"the stream meets the {kind} at {incidence:.0f} deg to its surface and keeps no speed along it "
            f"({after:.2g} m/s): it stalls at the impact",
        )
    return hit.theta_deg, float(after), math.hypot(vx, vz), float(incidence), path.upto(hit.index, hit.fraction)


#: Where a suggested arc puts the stream's impact: this far past its start [deg] (the rig's
#: spoons were placed 8 deg past Table 4's start angle, so the whole stream lands on them).
SUGGESTED_IMPACT_PAST_START_DEG = 8.0


def _incidence_deg(kind: str, theta_deg: float, vx: float, vz: float) -> float:
    tx, tz = flow_direction(theta_deg)
    speed = math.hypot(vx, vz) or 1.0
    return math.degrees(math.acos(max(-1.0, min(1.0, (vx * float(tx) + vz * float(tz)) / speed))))


def arc_suggestion(kind: str, arc, path: Path2D) -> str:
    """Where the arc would have to be for ``path`` to meet it: the span that catches the stream where it
    crosses the arc's circle, and a centre that puts the impact just past the arc's start.

    Each suggestion is checked (the stream meets the suggested arc first, from inside).
    """
    lo, hi = sorted((arc.theta_start_deg, arc.theta_end_deg))
    parts = []
    circle = first_impact(kind, arc.centre_m, arc.radius_m, (-10.0, 180.0), path.x_m, path.z_m)
    if circle.found:
        theta = circle.theta_deg
        _, _, vx, vz = path.state(circle.index, circle.fraction)
        # the stream must have arc ahead of it: a hood runs to lower θ, a spoon to higher
        span = (min(theta + 5.0, 180.0), min(arc.theta_end_deg, theta - 5.0)) if kind == "hood" else \
            (max(theta - 5.0, -10.0), max(arc.theta_end_deg, theta + 5.0))
        parts.append(f"an arc from {span[0]:.1f} to {span[1]:.1f} deg would catch it at θ = {theta:.1f} deg, "
                     f"{_incidence_deg(kind, theta, vx, vz):.1f} deg to its surface ({kind}.theta_start_deg, "
                     f"{kind}.theta_end_deg)")
    target = arc.theta_start_deg + (-1 if kind == "hood" else 1) * SUGGESTED_IMPACT_PAST_START_DEG
    tx, tz = arc_point(kind, arc.centre_m, arc.radius_m, target)
    nearest = int(np.argmin(np.hypot(path.x_m - tx, path.z_m - tz)))
    centre = (round(arc.centre_m[0] + float(path.x_m[nearest] - tx), 3),
              round(arc.centre_m[1] + float(path.z_m[nearest] - tz), 3))
    moved = first_impact(kind, centre, arc.radius_m, (lo, hi), path.x_m, path.z_m)
    if moved.found:
        _, _, vx, vz = path.state(moved.index, moved.fraction)
        parts.append(f"{kind}.centre_m: [{centre[0]:g}, {centre[1]:g}] would meet it at θ = {moved.theta_deg:.1f} deg, "
                     f"{_incidence_deg(kind, moved.theta_deg, vx, vz):.1f} deg to its surface")
    parts.append(f"give chute_flow.{kind}_entry, or let chute design place it")
    return "move it: " + "; or ".join(parts)


def _width_function(case: Case, kind: str):
    arc = getattr(case, kind)
    b_stream = stream_width(case)
    conv = getattr(arc, "converging", None)
    if conv is None:
        return min(b_stream, arc.width_m)

    def width(theta_deg):
        chute = cf.converging_width(theta_deg, arc.width_m, conv.from_theta_deg, conv.exit_width_m, arc.theta_end_deg)
        return np.minimum(b_stream, chute)

    return width


#: A stream that leaves its surface and meets it again is followed for at most this
#: many flights; more means the model has stopped describing a stream.
MAX_REATTACHMENTS = 50


def _flow_on(case: Case, kind: str, theta0: float, v0: float, source: str, v_before: float, incidence: float,
             extra_theta: np.ndarray) -> ZoneFlow:
    """Roberts' flow on one arc, following the stream off and back onto the surface.

    Where the wall reaction vanishes (on a hood: v^2 < gR sin θ) the stream no longer
    rides the surface: it flies freely, meets the arc again further on (the impact
    rule applies) and flows on.  The paper's hood entry (2.15 m/s at 47 deg on a
    0.66 m hood) is such a case: the stream is 2 % short of contact at impact.
    """
    arc = getattr(case, kind)
    width = _width_function(case, kind)
    wall = case.liner(arc.liner).wall_friction
    drag = _drag(case)
    pieces = []
    airborne: list[tuple[float, float]] = []
    theta_in, v_in = theta0, v0
    for _ in range(MAX_REATTACHMENTS):
        res = cf.arc_flow(
            kind, arc.radius_m, theta_in, arc.theta_end_deg, v_in, wall, case.chute_flow.k_v,
            case.feed_conveyor.mass_flow_kgs, case.material.bulk_density_kgm3, width,
            equivalent_friction=case.chute_flow.equivalent_friction, terminal_velocity_mps=drag,
            theta_eval_deg=extra_theta, adhesive_stress_pa=case.material.adhesive_stress_pa,
        )
        pieces.append(res)
        if res.ended != "left_surface":
            break
        x, z = arc_point(kind, arc.centre_m, arc.radius_m, res.end_theta_deg)
        tx, tz = flow_direction(res.end_theta_deg)
        path = free_flight(float(x), float(z), res.end_speed_mps * float(tx), res.end_speed_mps * float(tz), drag)
        # Only the arc still ahead of the stream can catch it again.
        ahead = (res.end_theta_deg, arc.theta_end_deg)
        hit = first_impact(kind, arc.centre_m, arc.radius_m, ahead, path.x_m[1:], path.z_m[1:])
        if not hit.found:
            break
        _, _, vx, vz = path.state(hit.index + 1, hit.fraction)
        ftx, ftz = flow_direction(hit.theta_deg)
        mu = _mu_at(case, arc.liner, math.hypot(vx, vz), float(width(hit.theta_deg)) if callable(width) else width)
        after, _ = cf.impact_speed((vx, vz), (float(ftx), float(ftz)), mu, case.chute_flow.impact_loss_factor)
        airborne.append((float(res.end_theta_deg), float(hit.theta_deg)))
        if after <= cf.STALL_SPEED_MPS:
            break
        theta_in, v_in = hit.theta_deg, float(after)
    last = pieces[-1]
    # samples of every piece on the surface, in flow order; ZoneFlow.airborne_deg says where it flew
    cat = lambda name: np.concatenate([getattr(p, name) for p in pieces])  # noqa: E731
    exit_theta = float(last.end_theta_deg)
    exit_speed = float(last.end_speed_mps)
    b_exit = float(width(exit_theta)) if callable(width) else float(width)
    straight = math.nan
    if last.ended == "exit" and arc.exit_straight_m > 0:
        sf = cf.straight_flow(
            arc.exit_straight_m, 90.0 - arc.theta_end_deg, exit_speed, wall, case.chute_flow.k_v,
            case.feed_conveyor.mass_flow_kgs, case.material.bulk_density_kgm3, b_exit,
            equivalent_friction=case.chute_flow.equivalent_friction, terminal_velocity_mps=drag,
        )
        straight = float(sf.end_speed_mps)
    return ZoneFlow(
        zone=kind,
        theta_deg=cat("theta_deg"),
        v_mps=cat("v_mps"),
        depth_m=cat("depth_m"),
        mu_e=cat("mu_e"),
        entry_theta_deg=float(theta0),
        entry_speed_mps=float(v0),
        entry_source=source,
        impact_speed_mps=v_before,
        incidence_deg=incidence,
        exit_theta_deg=exit_theta,
        exit_speed_mps=exit_speed,
        exit_direction_deg=90.0 - exit_theta,
        ended=last.ended,
        width_m=float(np.nanmin(cat("width_m"))),
        straight_exit_speed_mps=straight,
        airborne_deg=tuple(airborne),
        normal_accel_mps2=cat("normal_accel_mps2"),
    )


def exit_state(case: Case, zone: ZoneFlow) -> tuple[float, float, float, float]:
    """Position and velocity where the stream leaves a surface (its exit or earlier)."""
    arc = getattr(case, zone.zone)
    x, z = arc_point(zone.zone, arc.centre_m, arc.radius_m, zone.exit_theta_deg)
    tx, tz = flow_direction(zone.exit_theta_deg)
    speed = zone.exit_speed_mps
    x, z = float(x), float(z)
    if zone.ended == "exit" and arc.exit_straight_m > 0 and math.isfinite(zone.straight_exit_speed_mps):
        x, z = x + float(tx) * arc.exit_straight_m, z + float(tz) * arc.exit_straight_m
        speed = zone.straight_exit_speed_mps
    return x, z, speed * float(tx), speed * float(tz)


def _recorded_angles(recordings, zone: str) -> np.ndarray:
    out = [r.data.theta_deg for r in (recordings or []) if r.zone == zone and hasattr(r.data, "theta_deg")]
    return np.unique(np.concatenate(out)) if out else np.array([], dtype=float)


def check_reachable(case: Case) -> None:
    """Raise :class:`CaseError` if the discharged stream cannot reach the first surface.

    The quick check of a variant (sweeps); :func:`check_runnable` follows the whole chain.
    """
    if case.hood is None and case.spoon is None:
        return
    first = "hood" if case.hood is not None else "spoon"
    if getattr(case.chute_flow, f"{first}_entry") is not None:
        return
    x0, z0, vx0, vz0 = stream_launch(case)
    _impact_on(case, first, free_flight(x0, z0, vx0, vz0, _drag(case)))


def check_runnable(case: Case) -> None:
    """Raise :class:`CaseError` for what the models refuse, so ``chute check`` refuses it too.

    The loader checks everything that needs no physics; this runs what ``flow`` and
    ``trajectory`` compute (about 0.1 s): the discharge by every method of the case, the
    first impact, the flow through hood and spoon and the fall onto the receiving belt.
    A case it passes runs through every command.
    """
    study_trajectories(case)
    if case.hood is not None or case.spoon is not None:
        predict_flow(case)


def predict_flow(case: Case, recordings=None, upstream: Optional[TransferFlow] = None) -> TransferFlow:
    """Follow the stream through the whole transfer with Roberts' model.

    ``upstream``: an earlier prediction of a case with the same material, feed and hood;
    its discharge and hood flow are taken as they are and only spoon and landing are
    computed (the spoon search of ``chute design`` varies the spoon alone).
    """
    if case.hood is None and case.spoon is None:
        raise CaseError(case.source or "<case>", "hood", "the case has neither hood nor spoon: nothing to flow through")
    drag = _drag(case)
    x0, z0, vx0, vz0 = stream_launch(case)
    if upstream is not None and upstream.hood is not None and case.hood is not None:
        result = TransferFlow(case=case, discharge=upstream.discharge, hood=upstream.hood)
        return _from_hood(case, result, exit_state(case, result.hood), (x0, z0, vx0, vz0), drag, recordings)
    discharge = free_flight(x0, z0, vx0, vz0, drag)
    result = TransferFlow(case=case, discharge=discharge)
    previous: Optional[tuple[float, float, float, float]] = None

    if case.hood is not None:
        entry = case.chute_flow.hood_entry
        if entry is not None:
            theta0, v0, source, before, incidence = entry.theta_deg, entry.speed_mps, "measured", math.nan, math.nan
            computed_incidence = math.nan
            try:
                _, _, _, computed_incidence, result.discharge = _impact_on(case, "hood", discharge)
            except CaseError:
                pass  # a measured entry needs no computed impact
        else:
            theta0, v0, before, incidence, result.discharge = _impact_on(case, "hood", discharge)
            source = "computed"
        result.hood = _flow_on(case, "hood", theta0, v0, source, before, incidence, _recorded_angles(recordings, "hood"))
        if entry is not None:
            result.hood = dataclasses.replace(result.hood, trajectory_incidence_deg=computed_incidence)
        previous = exit_state(case, result.hood)
    return _from_hood(case, result, previous, (x0, z0, vx0, vz0), drag, recordings)


def _from_hood(case: Case, result: TransferFlow, previous, launch, drag, recordings) -> TransferFlow:
    """The rest of :func:`predict_flow` after the hood: spoon, landing, checks."""
    if case.spoon is not None:
        entry = case.chute_flow.spoon_entry
        start = previous if previous is not None else launch
        fall = free_flight(*start, drag)
        if entry is not None:
            theta0, v0, source, before, incidence = entry.theta_deg, entry.speed_mps, "measured", math.nan, math.nan
            computed_incidence = math.nan
            try:
                _, _, _, computed_incidence, fall = _impact_on(case, "spoon", fall)
            except CaseError:
                pass  # a measured entry needs no computed impact
        else:
            theta0, after, before, incidence, fall = _impact_on(case, "spoon", fall)
            v0, source = after, "computed"
        if previous is not None:
            result.free_fall = fall
        else:
            result.discharge = fall
        result.spoon = _flow_on(case, "spoon", theta0, v0, source, before, incidence, _recorded_angles(recordings, "spoon"))
        if entry is not None:
            result.spoon = dataclasses.replace(result.spoon, trajectory_incidence_deg=computed_incidence)
        previous = exit_state(case, result.spoon)

    if case.receiving_conveyor is not None and previous is not None:
        fall = free_flight(*previous, drag)
        below = np.flatnonzero(fall.z_m <= case.receiving_conveyor.surface_z_m)
        if not below.size:
            raise CaseError(case.source or "<case>", "receiving_conveyor.surface_z_m",
                            f"the stream does not come down to the receiving belt within {FLIGHT_T_MAX_S:g} s of free fall")
        if below[0] > 0:
            i = below[0] - 1
            f = (fall.z_m[i] - case.receiving_conveyor.surface_z_m) / (fall.z_m[i] - fall.z_m[i + 1])
            result.landing = fall.upto(i, f)
        else:  # the surface's exit is at or below the belt's level (the loader refuses that)
            result.landing = Path2D(*(np.array([v]) for v in previous))
        inc = math.radians(case.receiving_conveyor.inclination_deg)
        result.landing_speed_along_belt_mps = float(
            result.landing.vx_mps[-1] * math.cos(inc) + result.landing.vz_mps[-1] * math.sin(inc)
        )
    result.checks = design_checks(result)
    return result


@dataclass(frozen=True)
class Guidelines:
    """The limits of :func:`design_checks`: this tool's defaults, or a case's ``design.rules``."""

    impact_angle_deg: float = IMPACT_ANGLE_GUIDELINE_DEG
    depth_over_width: float = THIN_STREAM_GUIDELINE
    belt_speed_band: float = BELT_SPEED_TOLERANCE
    bounce_diameters: float = BOUNCE_GUIDELINE_DIAMETERS
    #: Largest landing angle to the receiving belt [deg]; checked only when a case states it (design.rules).
    landing_angle_deg: Optional[float] = None

    @classmethod
    def of(cls, case: Case) -> "Guidelines":
        if case.design is None:
            return cls()
        r = case.design.rules
        return cls(r.max_impact_angle_deg, r.max_depth_over_width, r.belt_speed_band, r.max_bounce_diameters,
                   r.max_landing_angle_deg)


def landing_angle_deg(result: TransferFlow) -> float:
    """Angle between the landing stream and the receiving belt's surface [deg] (NaN without a landing)."""
    if result.landing is None or result.case.receiving_conveyor is None:
        return math.nan
    inc = math.radians(result.case.receiving_conveyor.inclination_deg)
    vx, vz = float(result.landing.vx_mps[-1]), float(result.landing.vz_mps[-1])
    along = vx * math.cos(inc) + vz * math.sin(inc)
    across = -vx * math.sin(inc) + vz * math.cos(inc)  # negative: towards the belt
    return math.degrees(math.atan2(-across, along))


def design_checks(result: TransferFlow) -> list[Check]:
    """The checks a chute designer reads first, each against a stated guideline."""
    case = result.case
    rules = Guidelines.of(case)
    checks: list[Check] = []
    for zone in result.zones:
        if zone.entry_source == "computed":
            checks.append(Check(
                f"{zone.zone}_impact_angle", zone.incidence_deg, f"<= {rules.impact_angle_deg:g} deg",
                zone.incidence_deg <= rules.impact_angle_deg,
                f"stream meets the {zone.zone} at {zone.incidence_deg:.1f} deg to its surface",
            ))
        if zone.zone == "spoon" and zone.entry_source == "computed":
            # Normal component kept by restitution: how high a particle bounces off the
            # spoon (the paper's Figure 17(b) shows this at a large incidence).
            vn = zone.impact_speed_mps * math.sin(math.radians(zone.incidence_deg))
            rebound = case.material.restitution * vn
            height = rebound**2 / (2 * G)
            checks.append(Check(
                "spoon_bounce", rebound, f"rebound height < {rules.bounce_diameters:g} particle diameters",
                height < rules.bounce_diameters * case.material.mean_diameter_m,
                f"normal impact speed {vn:.2f} m/s rebounds at {rebound:.2f} m/s ({1000 * height:.0f} mm high)",
            ))
        ratio = zone.max_depth_ratio
        checks.append(Check(
            f"{zone.zone}_thin_stream", ratio, f"depth/width <= {rules.depth_over_width:g}",
            bool(ratio <= rules.depth_over_width),
            f"deepest stream {1000 * np.nanmax(zone.depth_m):.1f} mm over {1000 * zone.width_m:.0f} mm width",
        ))
        if zone.airborne_deg:
            spans = ", ".join(f"{a:.1f} to {b:.1f} deg" for a, b in zone.airborne_deg)
            checks.append(Check(f"{zone.zone}_contact", float(len(zone.airborne_deg)), "stream rides the surface", False,
                                f"the stream flies clear of the {zone.zone} from {spans} and meets it again"))
        if zone.ended == "stalled":
            checks.append(Check(f"{zone.zone}_stall", zone.exit_theta_deg, "no stall", False,
                                f"the stream stops on the {zone.zone} at {zone.exit_theta_deg:.1f} deg"))
        elif zone.ended == "left_surface":
            checks.append(Check(f"{zone.zone}_contact", zone.exit_theta_deg, "contact to the exit", False,
                                f"the stream leaves the {zone.zone} at {zone.exit_theta_deg:.1f} deg"))
        else:
            checks.append(Check(f"{zone.zone}_stall", zone.exit_speed_mps, "no stall", True,
                                f"the stream flows to the {zone.zone} exit"))
    if case.receiving_conveyor is not None and math.isfinite(result.landing_speed_along_belt_mps):
        vb = case.receiving_conveyor.belt_speed_mps
        v = result.landing_speed_along_belt_mps
        ok = vb > 0 and abs(v - vb) <= rules.belt_speed_band * vb
        checks.append(Check(
            "exit_vs_belt_speed", v / vb if vb > 0 else math.inf, f"within ±{100 * rules.belt_speed_band:g} % of belt speed",
            ok, f"lands at {v:.2f} m/s along the belt against a belt speed of {vb:.2f} m/s",
        ))
        if rules.landing_angle_deg is not None:
            angle = landing_angle_deg(result)
            checks.append(Check(
                "landing_angle", angle, f"<= {rules.landing_angle_deg:g} deg to the belt",
                bool(angle <= rules.landing_angle_deg),
                f"the stream lands at {angle:.1f} deg to the receiving belt",
            ))
    if case.receiving_conveyor is not None and result.landing is not None:
        checks += belt_checks(result)
    return checks


def landing_stream_width_m(result: TransferFlow) -> float:
    """Width of the stream where it leaves the last surface [m] (the burden's width without chutes)."""
    last = result.zones[-1] if result.zones else None
    if last is None:
        return float(stream_width(result.case))
    width = _width_function(result.case, last.zone)
    return float(width(last.exit_theta_deg)) if callable(width) else float(width)


def belt_checks(result: TransferFlow) -> list[Check]:
    """Where the stream lands on the receiving belt against the belt and its skirt boards.

    Without skirts, the stream's width at landing against the belt's width (spill off the
    edges).  With skirts: the stream's width against their spacing and its landing point
    inside their length (both: lands inside the skirts), the settled load's depth against
    their height (:func:`chutecli.physics.liner_loads.settled_load_depth_m`: spills over
    them) and the gap under them against the smallest particle (leaks under them).
    """
    case = result.case
    rc = case.receiving_conveyor
    width = landing_stream_width_m(result)
    x = float(result.landing.x_m[-1])
    if rc.skirts is None:
        belt = case.receiving_belt_width_m
        return [Check("spill_risk", width / belt, "stream no wider than the belt", bool(width <= belt),
                      f"the stream lands {1000 * width:.0f} mm wide on a {1000 * belt:.0f} mm belt without skirts")]
    sk = rc.skirts
    start, end = case.skirts_x_m()
    inside = start <= x <= end and width <= sk.spacing_m
    checks = [Check("landing_in_skirts", width / sk.spacing_m, "stream lands between the skirt boards",
                    bool(inside), f"the stream lands {1000 * width:.0f} mm wide at x = {x:.3f} m; the boards are "
                                  f"{1000 * sk.spacing_m:.0f} mm apart from x = {start:.3f} to {end:.3f} m")]
    if rc.belt_speed_mps > 0:
        depth = settled_load_depth_m(case.feed_conveyor.mass_flow_kgs, case.material.bulk_density_kgm3,
                                     rc.belt_speed_mps, sk.spacing_m)
        checks.append(Check("skirt_height", depth, f"settled load below the boards' {1000 * sk.height_m:.0f} mm",
                            bool(depth < sk.height_m),
                            f"the load settles {1000 * depth:.1f} mm deep between the boards at belt speed"))
    smallest = smallest_particle_diameter_m(case)
    checks.append(Check("skirt_seal", sk.gap_m / smallest, "gap under the boards below the smallest particle",
                        bool(sk.gap_m < smallest),
                        f"{1000 * sk.gap_m:.1f} mm gap under the boards against {1000 * smallest:.2f} mm particles"))
    return checks


def smallest_particle_diameter_m(case: Case) -> float:
    """The smallest particle of the material [m]: its one diameter, else its finest size fraction."""
    m = case.material
    if m.size_distribution is None:
        return float(m.particle_diameter_m)
    return float(min(f.diameter_m for f in m.size_distribution))
