"""The design rules of ``chute design``, each a margin read off one Roberts prediction.

A rule turns a :class:`~chutecli.predict.transfer.TransferFlow` (one operating point)
into a value, its limit and a normalised margin (positive: kept, negative: broken, in
units of the limit's own scale), so that the optimiser can trade them and the report can
say by how much a rule is missed.  The worst case over the envelope counts: the margin
of a design is the smallest margin over its operating points.  Sources of each rule are
in docs/design.md; :data:`RULES` is the registry the search, the tables and the docs use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from chutecli.constants import G
from chutecli.predict.transfer import Guidelines, TransferFlow, ZoneFlow, landing_angle_deg
from chutecli.spec.model import Case


@dataclass(frozen=True)
class Reading:
    """A rule read at one operating point: its value, the limit, and the normalised margin."""

    rule: str
    value: float
    limit: float
    margin: float  # >= 0 kept; < 0 broken, in units of the rule's scale
    note: str = ""  # a geometry rule's where: which surfaces

    @property
    def ok(self) -> bool:
        return self.margin >= 0


@dataclass(frozen=True)
class Rule:
    """One design rule: what it bounds, its sense, its source, and how it is read."""

    name: str
    zone: str  # "hood", "spoon" or "belt"
    what: str
    sense: str  # "<=" or ">="
    unit: str
    source: str
    read: Callable[[TransferFlow, Guidelines], Optional[tuple[float, float, float]]]  # value, limit, scale


def _zone(flow: TransferFlow, name: str) -> Optional[ZoneFlow]:
    return getattr(flow, name)


def _impact(name: str):
    def read(flow, rules):
        zone = _zone(flow, name)
        if zone is None or zone.entry_source != "computed":
            return None
        return zone.incidence_deg, rules.impact_angle_deg, rules.impact_angle_deg
    return read


def _thin(name: str):
    def read(flow, rules):
        zone = _zone(flow, name)
        if zone is None:
            return None
        return zone.max_depth_ratio, rules.depth_over_width, rules.depth_over_width
    return read


def normal_reaction_g(kind: str, radius_m: float, theta_deg: np.ndarray, v_mps: np.ndarray) -> np.ndarray:
    """Wall reaction per unit mass over g [-] of a stream at speed v on an arc (negative: no contact).

    Hood (stream under the surface): v^2/(gR) - sin θ; spoon (stream on it): v^2/(gR) + sin θ
    (the radial balance behind Roberts' eqs. 2 and 3 with the wall's reaction N >= 0).
    """
    sign = -1.0 if kind == "hood" else 1.0
    return np.asarray(v_mps) ** 2 / (G * radius_m) + sign * np.sin(np.radians(theta_deg))


def _contact(name: str):
    def read(flow, rules):
        zone = _zone(flow, name)
        if zone is None:
            return None
        arc = getattr(flow.case, name)
        riding = zone.on_surface(zone.theta_deg) & np.isfinite(zone.v_mps)
        reaction = normal_reaction_g(name, arc.radius_m, zone.theta_deg[riding], zone.v_mps[riding])
        value = float(np.min(reaction)) if reaction.size else -1.0
        flown = sum(abs(b - a) for a, b in zone.airborne_deg)
        if zone.ended == "left_surface":
            flown += abs(arc.theta_end_deg - zone.exit_theta_deg)
        if flown > 0:  # a flight's take-off has zero reaction: say how much of the arc it skips
            value = min(value, -flown / 90.0)
        return value, 0.0, 1.0
    return read


def _stall(name: str):
    def read(flow, rules):
        zone = _zone(flow, name)
        if zone is None:
            return None
        arc = getattr(flow.case, name)
        if zone.ended == "stalled":
            span = abs(arc.theta_end_deg - zone.entry_theta_deg) or 1.0
            return -abs(arc.theta_end_deg - zone.exit_theta_deg) / span, 0.0, 1.0
        return float(np.nanmin(zone.v_mps)), 0.0, 1.0
    return read


def _bounce(flow, rules):
    zone = flow.spoon
    if zone is None or zone.entry_source != "computed":
        return None
    vn = zone.impact_speed_mps * math.sin(math.radians(zone.incidence_deg))
    height = (flow.case.material.restitution * vn) ** 2 / (2 * G)
    return height / flow.case.material.mean_diameter_m, rules.bounce_diameters, rules.bounce_diameters


def _belt_speed(flow, rules):
    rc = flow.case.receiving_conveyor
    if rc is None or not math.isfinite(flow.landing_speed_along_belt_mps) or rc.belt_speed_mps <= 0:
        return None
    return abs(flow.landing_speed_along_belt_mps / rc.belt_speed_mps - 1.0), rules.belt_speed_band, rules.belt_speed_band


def _landing(flow, rules):
    angle = landing_angle_deg(flow)
    if not math.isfinite(angle) or rules.landing_angle_deg is None:
        return None
    return angle, rules.landing_angle_deg, rules.landing_angle_deg


_ROBERTS = "Roberts (2003) as used by Hastie, Grima & Wypych (2008), section 6.2"
RULES: dict[str, Rule] = {r.name: r for r in (
    Rule("hood_impact_angle", "hood", "angle between the discharged stream and the hood at impact", "<=", "deg",
         "chute's guideline (docs/design.md): the paper's section 6.1 keeps 'the angle of incidence ... small'",
         _impact("hood")),
    Rule("spoon_impact_angle", "spoon", "angle between the falling stream and the spoon at impact", "<=", "deg",
         "the paper, section 6.1 and Figure 17(b): a large incidence slows the stream and makes it bounce",
         _impact("spoon")),
    Rule("spoon_bounce", "spoon", "rebound height off the spoon", "<=", "particle diameters",
         "the paper, Figure 17(b) (position B); restitution from Table 1's bench test", _bounce),
    Rule("hood_thin_stream", "hood", "stream depth over its width", "<=", "-",
         f"{_ROBERTS}: eq. 1 assumes a thin stream", _thin("hood")),
    Rule("spoon_thin_stream", "spoon", "stream depth over its width", "<=", "-",
         f"{_ROBERTS}: eq. 1 assumes a thin stream", _thin("spoon")),
    Rule("hood_contact", "hood", "wall reaction over g along the hood (the stream rides it)", ">=", "g",
         "methods.md: Roberts' hood flow holds while v^2 >= g R sin θ", _contact("hood")),
    Rule("spoon_contact", "spoon", "wall reaction over g along the spoon, to its exit", ">=", "g",
         "methods.md: Roberts' spoon flow, contact kept", _contact("spoon")),
    Rule("hood_stall", "hood", "least speed on the hood", ">=", "m/s", "the paper, section 1: stagnation, blockage",
         _stall("hood")),
    Rule("spoon_stall", "spoon", "least speed on the spoon", ">=", "m/s",
         "the paper, section 6.1: position B builds up at the spoon exit", _stall("spoon")),
    Rule("exit_vs_belt_speed", "belt", "|speed along the receiving belt / belt speed - 1|", "<=", "-",
         "the paper, section 1 (exit velocity 'closely matches the speed of the receiving conveyor'); CEMA (2005)",
         _belt_speed),
    Rule("landing_angle", "belt", "angle between the landing stream and the receiving belt", "<=", "deg",
         "CEMA (2005): load in the direction of belt travel; the limit is chute's guideline", _landing),
)}


def read_rules(flow: TransferFlow, names: Optional[list[str]] = None) -> list[Reading]:
    """Every applicable rule of :data:`RULES` (or the named ones) read at one operating point."""
    rules = Guidelines.of(flow.case)
    out = []
    for name in names or RULES:
        rule = RULES[name]
        got = rule.read(flow, rules)
        if got is None:
            continue
        value, limit, scale = got
        if not math.isfinite(value):
            margin = -1.0
        else:
            margin = (limit - value) / scale if rule.sense == "<=" else (value - limit) / scale
        out.append(Reading(name, float(value), float(limit), float(margin)))
    return out


def fits_space(case: Case) -> Reading:
    """How far hood and spoon stay inside the design's box [m] (negative: the largest excursion).

    The spoon's exit must also stay above the receiving belt's surface.
    """
    space = case.design.space
    z_floor = max(space.z_min_m, case.receiving_conveyor.surface_z_m) if case.receiving_conveyor else space.z_min_m
    worst = math.inf
    for kind in ("hood", "spoon"):
        arc = getattr(case, kind)
        if arc is None:
            continue
        theta = np.linspace(arc.theta_start_deg, arc.theta_end_deg, 61)
        pts = np.array([arc.point(t) for t in theta] + [arc.exit_point()])
        floor = z_floor if kind == "spoon" else space.z_min_m
        inside = np.minimum.reduce([pts[:, 0] - space.x_min_m, space.x_max_m - pts[:, 0],
                                    pts[:, 1] - floor, space.z_max_m - pts[:, 1]])
        worst = min(worst, float(inside.min()))
    return Reading("fits_space", worst, 0.0, worst / 0.1)  # scale: 100 mm


def clears_burden(case: Case, burden_height_m: float) -> Reading:
    """How far the hood stays clear of the pulley and the burden on it [m] (negative: it cuts into them).

    The hood's start reaches back over the pulley to catch the upper stream; it must stay outside the
    circle of the belt's radius plus the envelope's deepest burden (``burden_height_m``), so it neither
    scrapes the burden nor the belt on the pulley.
    """
    if case.hood is None:
        return Reading("clears_burden", math.inf, 0.0, math.inf)
    arc = case.hood
    theta = np.linspace(arc.theta_start_deg, arc.theta_end_deg, 121)
    pts = np.array([arc.point(t) for t in theta])
    clearance = float(np.min(np.hypot(pts[:, 0], pts[:, 1]))) - (case.feed_conveyor.belt_radius_m + burden_height_m)
    least = min_clearance_m(case)
    return Reading("clears_burden", clearance, least, (clearance - least) / 0.05)  # scale: 50 mm


def min_clearance_m(case: Case) -> float:
    """The least gap a design keeps between parts [m]: ``design.rules.min_clearance_m``, or one particle diameter."""
    given = case.design.rules.min_clearance_m if case.design is not None else None
    return float(given) if given is not None else float(case.material.mean_diameter_m)


def surface_polyline(arc, n: int = 61) -> np.ndarray:
    """Points (x, z) [m] along a hood's or spoon's liner from its start to its exit, straight run included."""
    theta = np.linspace(arc.theta_start_deg, arc.theta_end_deg, n)
    return np.array([arc.point(t) for t in theta] + ([arc.exit_point()] if arc.exit_straight_m > 0 else []))


def _segment_distances(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from each point p (n, 2) to each segment a-b (m, 2): an (n, m) array."""
    ab = b - a
    length2 = np.maximum(np.sum(ab * ab, axis=1), 1e-30)
    t = np.clip(np.einsum("nmk,mk->nm", p[:, None, :] - a[None, :, :], ab) / length2, 0.0, 1.0)
    nearest = a[None, :, :] + t[..., None] * ab[None, :, :]
    return np.hypot(*(p[:, None, :] - nearest).transpose(2, 0, 1))


def _crossings(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Where polyline u crosses polyline v, as distances along u from its start [m] (empty: no crossing)."""
    a, b = u[:-1], u[1:]
    c, d = v[:-1], v[1:]
    r, s = b - a, d - c
    denom = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]
    qp = c[None, :, :] - a[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[None, :, 1] - qp[..., 1] * s[None, :, 0]) / denom
        w = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / denom
    hit = (np.abs(denom) > 1e-15) & (t >= 0) & (t <= 1) & (w >= 0) & (w <= 1)
    i, _ = np.nonzero(hit)
    seg = np.hypot(*r.T)
    start = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    return start[i] + t[hit] * seg[i]


def polyline_clearance(u: np.ndarray, v: np.ndarray, v_trimmable: bool = True) -> float:
    """Signed clearance between two polylines [m].

    Apart: their least distance.  Crossing: minus the length of surface that would have to be
    cut off to part them (from the nearer end of a surface to its farthest crossing), the
    shorter of the two cuts; a fixed part (``v_trimmable=False``: a belt) is never cut.
    """
    along_u = _crossings(u, v)
    if along_u.size:
        def cut(points: np.ndarray, at: np.ndarray) -> float:
            total = float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
            return min(float(at.max()), total - float(at.min()))
        cuts = [cut(u, along_u)] + ([cut(v, _crossings(v, u))] if v_trimmable else [])
        return -min(cuts)
    return float(min(_segment_distances(u, v[:-1], v[1:]).min(), _segment_distances(v, u[:-1], u[1:]).min()))


#: Length of the belts' straight runs the surfaces are checked against [m]: longer than any design space.
BELT_RUN_M = 50.0


def equipment_lines(case: Case) -> dict[str, np.ndarray]:
    """The belts as polylines (x, z) [m]: the feed belt's carrying and return runs behind the pulley
    (tangent to its belt radius, at the belt's inclination) and the receiving belt's surface
    (through ``surface_z_m`` at the spoon's exit, as the DEM model lays it, at its inclination)."""
    fc = case.feed_conveyor
    beta = math.radians(fc.inclination_deg)
    along = np.array([math.cos(beta), math.sin(beta)])
    up = np.array([-math.sin(beta), math.cos(beta)])
    rb = fc.belt_radius_m
    lines = {"the feed belt": np.array([rb * up, rb * up - BELT_RUN_M * along]),
             "the feed belt's return run": np.array([-rb * up, -rb * up - BELT_RUN_M * along])}
    rc = case.receiving_conveyor
    if rc is not None:
        last = case.spoon if case.spoon is not None else case.hood
        x0 = last.exit_point()[0] if last is not None else 0.0
        alpha = math.radians(rc.inclination_deg)
        d = np.array([math.cos(alpha), math.sin(alpha)])
        pivot = np.array([x0, rc.surface_z_m])
        lines["the receiving belt"] = np.array([pivot - BELT_RUN_M * d, pivot + BELT_RUN_M * d])
    return lines


def surfaces_clear(case: Case) -> Reading:
    """How far hood and spoon (their straight runs included) stay clear of each other, the head pulley
    and the belts [m] (negative: they cross, by the length of surface that would have to go).

    Pairs: hood with spoon; each surface with the feed belt's carrying and return runs and the
    receiving belt; the spoon with the pulley's belt circle (the hood's clearance over the pulley
    and its burden is :func:`clears_burden`).  The smallest clearance counts; ``note`` names its pair.
    """
    surfaces = {kind: surface_polyline(getattr(case, kind)) for kind in ("hood", "spoon")
                if getattr(case, kind) is not None}
    pairs: list[tuple[float, str]] = []
    if len(surfaces) == 2:
        pairs.append((polyline_clearance(surfaces["hood"], surfaces["spoon"]), "between the hood and the spoon"))
    for name, line in equipment_lines(case).items():
        for kind, pts in surfaces.items():
            pairs.append((polyline_clearance(pts, line, v_trimmable=False), f"between the {kind} and {name}"))
    if "spoon" in surfaces:
        r = np.hypot(surfaces["spoon"][:, 0], surfaces["spoon"][:, 1])
        pairs.append((float(r.min()) - case.feed_conveyor.belt_radius_m, "between the spoon and the head pulley"))
    if not pairs:
        return Reading("surfaces_clear", math.inf, 0.0, math.inf)
    value, note = min(pairs)
    least = min_clearance_m(case)
    return Reading("surfaces_clear", value, least, (value - least) / 0.05, note)  # scale: 50 mm


#: Besides :data:`RULES`: the box, and a stream that reaches every surface and the belt at all.
GEOMETRY_RULES = {
    "surfaces_clear": "hood, spoon and their straight runs clear of each other, the head pulley and the belts [m]; "
                      "chute's",
    "clears_burden": "the hood stays outside the pulley's belt and the envelope's deepest burden on it by at least "
                     "design.rules.min_clearance_m (default: one particle diameter) [m]; chute's",
    "fits_space": "hood and spoon inside design.space, the spoon's exit above the receiving belt [m]; the designer's",
    "stream_path": "the stream meets the hood, the spoon and the belt (chute flow computes every zone)",
}
