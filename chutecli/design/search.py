"""Synthesis of hood and spoon: scipy's optimisers on chute's Roberts and trajectory models.

The search runs in the order a designer works: the hood first (it catches the
discharge and turns it down), then the spoon below it (it catches the fall and lays the
stream on the receiving belt).  Each stage places its surface on the stream of the
envelope's middle (:mod:`chutecli.design.layout`) from three or four numbers, predicts
every operating point of the envelope with :func:`chutecli.predict.transfer.predict_flow`
and reads every rule (:mod:`chutecli.design.rules`); the worst operating point counts.

The cost of a design is the weighted objective (worst impact angle over its limit,
worst belt-speed mismatch over its band, surface length) plus, when any rule is broken,
``PENALTY`` and ``PENALTY`` per unit of normalised margin broken, so a design that keeps
every rule beats one that does not (the objective's terms are each O(1)).  Differential evolution searches each stage
(global: the penalty landscape has plateaus), Nelder-Mead polishes; the Pareto table
repeats the spoon's polish with the objective's weight moved from the impact to the
belt speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.optimize import differential_evolution, minimize

from chutecli.errors import CaseError, ChuteError
from chutecli.predict.trajectory import burden, material_terminal_velocity, stream_launch, stream_launches
from chutecli.predict.transfer import FLIGHT_DT_S, TransferFlow, exit_state, free_flight, predict_flow
from chutecli.design.layout import (
    OperatingPoint,
    arc_length_m,
    case_at,
    hood_on,
    nominal_point,
    operating_points,
    point_on,
    spoon_on,
    widen_to_catch,
)
from chutecli.design.rules import GEOMETRY_RULES, RULES, Reading, clears_burden, fits_space, read_rules, surfaces_clear
from chutecli.spec.model import Case

#: Cost per unit of normalised margin broken: far above any objective term (each is O(1)).
PENALTY = 100.0
#: Cost of a design some operating point's stream cannot get through (misses a surface or the belt).
UNREACHABLE = 1000.0
#: Length that makes the size objective O(1) [m].
SIZE_SCALE_M = 1.0
#: Time of flight along the stream at which a surface may be placed [s]: from just clear of
#: the pulley (or hood exit) to a 1.2 m drop from rest.
FLIGHT_TIME_RANGE_S = (0.02, 0.5)
#: Step of the hood's end angle when chute chooses it [deg]: a fabricator's drawing, and each
#: end angle's hood flows are computed once.
HOOD_END_STEP_DEG = 0.5
#: Arc of spoon after its nominal impact [deg].
SPOON_SPAN_RANGE_DEG = (15.0, 120.0)


class DesignInfeasible(ChuteError):
    """No hood and spoon the search found keeps every rule; says which rule is missed and by how much."""

    exit_code = 2


@dataclass
class Evaluation:
    """One candidate: its surfaces, its prediction at every operating point and its rules."""

    hood: object
    spoon: object
    points: list[OperatingPoint]
    flows: list[Optional[TransferFlow]]
    readings: list[list[Reading]]
    failures: list[str]  # per point: why the stream does not get through ("" when it does)
    space: Optional[Reading] = None
    clearance: Optional[Reading] = None
    interference: Optional[Reading] = None

    @property
    def geometry(self) -> list[Reading]:
        """The geometry's readings (the same at every operating point)."""
        return [r for r in (self.space, self.clearance, self.interference) if r is not None and math.isfinite(r.value)]

    def worst(self) -> dict[str, tuple[Reading, OperatingPoint]]:
        """Each rule's smallest margin over the envelope, with the point it occurs at."""
        out: dict[str, tuple[Reading, OperatingPoint]] = {}
        for point, readings in zip(self.points, self.readings):
            for r in readings:
                if r.rule not in out or r.margin < out[r.rule][0].margin:
                    out[r.rule] = (r, point)
        for whole in self.geometry:
            out[whole.rule] = (whole, self.points[0])
        return out

    @property
    def feasible(self) -> bool:
        return not any(self.failures) and all(r.ok for r, _ in self.worst().values())

    def violation(self) -> float:
        return sum(max(0.0, -r.margin) for r, _ in self.worst().values())

    def worst_value(self, *rules: str) -> float:
        w = self.worst()
        values = [w[r][0].value for r in rules if r in w]
        return max(values) if values else 0.0

    @property
    def size_m(self) -> float:
        return arc_length_m(self.hood) + arc_length_m(self.spoon)

    def shortfalls(self) -> list[str]:
        """The rules broken, worst first, each with its value, limit, excess and operating point."""
        lines = [f"stream_path at {p.label}: {why}" for p, why in zip(self.points, self.failures) if why]
        broken = sorted((r.margin, r, p) for r, p in self.worst().values() if not r.ok)
        for _, r, p in broken:
            rule = RULES.get(r.rule)
            unit = f" {rule.unit}" if rule and rule.unit not in ("-",) else " m" if r.rule in GEOMETRY_RULES else ""
            sense = rule.sense if rule else ">="
            excess = abs(r.value - r.limit)
            lines.append(f"{r.rule} {r.value:.3g}{unit} against {sense} {r.limit:.3g}{unit} "
                         f"(missed by {excess:.3g}{unit}) {where(r.rule, p, r.note)}")
        return lines


def where(rule: str, point: OperatingPoint, note: str = "") -> str:
    """Where a rule's worst value occurs: an operating point, or the geometry (the same at every point)."""
    if rule in GEOMETRY_RULES:
        return f"for the geometry ({note})" if note else "for the geometry"
    return f"at {point.label}"


@dataclass
class ParetoRow:
    impact_weight: float
    belt_speed_weight: float
    evaluation: Evaluation

    def as_dict(self, case: Case) -> dict:
        e = self.evaluation
        impact_limit = case.design.rules.max_impact_angle_deg
        return {
            "impact_weight": self.impact_weight, "belt_speed_weight": self.belt_speed_weight,
            "worst_impact_deg": e.worst_value("hood_impact_angle", "spoon_impact_angle"),
            "impact_limit_deg": impact_limit,
            "worst_belt_speed_mismatch": e.worst_value("exit_vs_belt_speed"),
            "belt_speed_band": case.design.rules.belt_speed_band,
            "surface_length_m": e.size_m, "feasible": e.feasible,
            "hood_theta_end_deg": e.hood.theta_end_deg if e.hood is not None else None,
            "spoon_radius_m": e.spoon.radius_m, "spoon_theta_start_deg": e.spoon.theta_start_deg,
            "spoon_theta_end_deg": e.spoon.theta_end_deg,
        }


@dataclass
class DesignResult:
    """The chosen design, the search's record, and the trade-off it met."""

    case: Case  # the brief, with the designed hood and spoon
    chosen: Evaluation
    pareto: list[ParetoRow]
    given: Optional[Evaluation]  # the brief's own hood and spoon over the same envelope, if it has them
    evaluations: int
    notes: list[str] = field(default_factory=list)
    stage_x: dict = field(default_factory=dict)


class _Counter:
    def __init__(self):
        self.n = 0


def _drag(case: Case) -> Optional[float]:
    return material_terminal_velocity(case) if case.chute_flow.air_drag else None


def _path_from(state, case: Case):
    return free_flight(*state, _drag(case))


def _stream_edges_leaving(flow: TransferFlow, brief: Case) -> list:
    """The free falls of the stream's two edges from the hood's exit: its liner side and its free
    surface, the stream's depth at the exit nearer the hood's centre (the stream rides under the hood)."""
    x, z, vx, vz = exit_state(flow.case, flow.hood)
    zone = flow.hood
    depth = zone.depth_m[np.isfinite(zone.depth_m)]
    h = float(depth[-1]) if depth.size else 0.0
    t = math.radians(zone.exit_theta_deg)
    return [_path_from((x, z, vx, vz), brief), _path_from((x - h * math.cos(t), z - h * math.sin(t), vx, vz), brief)]


def _predict(case: Case, upstream: Optional[TransferFlow] = None) -> tuple[Optional[TransferFlow], str]:
    try:
        return predict_flow(case, upstream=upstream), ""
    except CaseError as exc:
        return None, exc.message


def evaluate(brief: Case, hood, spoon, points: list[OperatingPoint],
             upstream: Optional[list[Optional[TransferFlow]]] = None, rule_names: Optional[list[str]] = None,
             counter: Optional[_Counter] = None) -> Evaluation:
    """Predict ``hood`` and ``spoon`` (either may be None) at every point and read the rules."""
    flows, readings, failures = [], [], []
    receiving = {} if spoon is not None else {"receiving_conveyor": None}
    for i, p in enumerate(points):
        c = case_at(brief, p, hood=hood, spoon=spoon, **receiving)
        flow, why = _predict(c, upstream[i] if upstream else None)
        flows.append(flow)
        failures.append(why)
        readings.append(read_rules(flow, rule_names) if flow is not None else [])
    if counter is not None:
        counter.n += 1
    placed = brief.model_copy(update={"hood": hood, "spoon": spoon})
    deepest = max(burden(case_at(brief, p)).height_m for p in points)
    return Evaluation(hood, spoon, points, flows, readings, failures, fits_space(placed), clears_burden(placed, deepest),
                      surfaces_clear(placed))


def _loadable(brief: Case, arc) -> bool:
    """What the loader asks of an arc that no rule grades: side walls lower than its radius (docs/dem.md)."""
    return brief.dem.side_wall_height_m < arc.radius_m


def _cost(e: Optional[Evaluation], brief: Case, impact_w: float, belt_w: float) -> float:
    if e is None:
        return UNREACHABLE * 2
    n_fail = sum(bool(f) for f in e.failures)
    if n_fail:
        return UNREACHABLE + 100.0 * n_fail
    rules = brief.design.rules
    obj = brief.design.objective
    broken = e.violation()
    # a step as well as the slope: with the slope alone a design 1e-5 deg past a limit costs less than
    # the objective gains there, and the search settled on it (the rig's landing angle, 2026-12-16)
    cost = PENALTY * broken + (PENALTY if broken > 0 else 0.0)
    cost += impact_w * e.worst_value("hood_impact_angle", "spoon_impact_angle") / rules.max_impact_angle_deg
    cost += belt_w * e.worst_value("exit_vs_belt_speed") / rules.belt_speed_band
    cost += obj.size * e.size_m / SIZE_SCALE_M
    return float(cost)


def _search(cost: Callable[[np.ndarray], float], bounds: list[tuple[float, float]], brief: Case) -> np.ndarray:
    s = brief.design.search
    res = differential_evolution(cost, bounds, maxiter=s.generations, popsize=s.population, seed=s.seed,
                                 polish=False, tol=0.0, init="sobol" if len(bounds) > 1 else "latinhypercube")
    return _polish(cost, res.x, bounds, s.polish_per_variable * len(bounds))


def _polish(cost, x0, bounds, maxfev: int) -> np.ndarray:
    res = minimize(cost, x0, method="Nelder-Mead", bounds=bounds,
                   options={"maxfev": maxfev, "xatol": 1e-4, "fatol": 1e-4})
    return res.x if res.fun <= cost(x0) else np.asarray(x0)


def _reached(e: Optional[Evaluation], brief: Case, surface: str, stream: str) -> Evaluation:
    """The stage's best, or :class:`DesignInfeasible` when some operating point's stream misses it."""
    if e is None or any(e.failures):
        why = next((f for f in (e.failures if e else []) if f), f"no {surface} catches every {stream}")
        raise DesignInfeasible(f"{brief.source}: design.{surface}: no {surface} found that every {stream} of the "
                               f"envelope meets: {why}")
    return e


HOOD_RULES = ["hood_impact_angle", "hood_thin_stream", "hood_contact", "hood_stall"]


def design_transfer(brief: Case, say: Callable[[str], None] = lambda s: None) -> DesignResult:
    """Design hood (when ``design.hood`` is given) and spoon for ``brief`` over its envelope.

    Raises
    ------
    DesignInfeasible
        Never; the result says whether it is feasible (:meth:`Evaluation.shortfalls`), so that
        the caller can write the best compromise before refusing.
    """
    d = brief.design
    points = operating_points(brief)
    nominal = nominal_point(brief)
    counter = _Counter()
    drag = _drag(brief)
    # every surface must catch the whole stream, its upper and lower edges as well as its centroid:
    # a hood placed on the centroid alone let a fifth of a DEM stream pass behind its start (docs/design.md)
    discharges = [free_flight(*s, drag) for p in points for s in stream_launches(case_at(brief, p)).values()]
    nominal_discharge = free_flight(*stream_launch(case_at(brief, nominal)), drag)
    stage_x: dict = {}
    hood = None
    upstream: Optional[list[Optional[TransferFlow]]] = None
    falls = discharges
    nominal_fall = nominal_discharge
    if d.hood is not None:
        dh = d.hood
        bounds = [FLIGHT_TIME_RANGE_S, (0.5, min(60.0, 2 * d.rules.max_impact_angle_deg)),
                  (dh.radius_min_m, dh.radius_max_m)]
        cache: dict = {}

        def build_hood(x):
            h = hood_on(point_on(nominal_discharge, x[0], FLIGHT_DT_S), x[1], x[2], dh.theta_end_deg, dh.width_m,
                        dh.liner)
            return widen_to_catch("hood", h, discharges)

        def hood_eval(x):
            key = tuple(np.round(x, 6))
            if key not in cache:
                try:
                    h = build_hood(x)
                except ValueError:  # pydantic: an arc the model refuses (angles out of range)
                    h = None
                if h is not None and not _loadable(brief, h):
                    h = None
                cache[key] = None if h is None else evaluate(brief, h, None, points, rule_names=HOOD_RULES,
                                                             counter=counter)
            return cache[key]

        def hood_cost(x):
            e = hood_eval(x)
            if e is None:
                return UNREACHABLE * 2
            return _cost(e, brief, d.objective.impact, 0.0)

        say(f"hood: searching centre, radius and angles over {len(points)} operating points ...")
        xh = _search(hood_cost, bounds, brief)
        best = _reached(hood_eval(xh), brief, "hood", "discharge")
        hood = best.hood
        stage_x["hood"] = xh.tolist()
        upstream = best.flows

    ds = d.spoon
    bounds = [FLIGHT_TIME_RANGE_S, (0.5, min(60.0, 2 * d.rules.max_impact_angle_deg)),
              (ds.radius_min_m, ds.radius_max_m), SPOON_SPAN_RANGE_DEG]
    if ds.exit_straight_max_m > 0:
        bounds.append((0.0, ds.exit_straight_max_m))
    # the hood's end angle, when the brief leaves it to chute, is searched with the spoon: it sets
    # where and how steeply the stream falls onto the spoon, which only the spoon's rules can judge
    end_range = None
    if hood is not None and d.hood.theta_end_max_deg is not None:
        end_range = (d.hood.theta_end_deg, min(d.hood.theta_end_max_deg, hood.theta_start_deg - 2.0))
        if end_range[1] > end_range[0]:
            bounds.append(end_range)
        else:
            end_range = None
    cache_s: dict = {}
    cache_h: dict = {}
    taper = (ds.converging_from_share, ds.converging_exit_width_m) if ds.converging_exit_width_m is not None else None

    def hood_ending(end_deg: float):
        """(hood, its flows at every point, every point's fall, the nominal fall) with the hood ending at end_deg."""
        key = round(end_deg / HOOD_END_STEP_DEG) * HOOD_END_STEP_DEG
        if key not in cache_h:
            h = hood if key == hood.theta_end_deg else hood.model_copy(update={"theta_end_deg": float(key)})
            flows = [_predict(case_at(brief, p, hood=h, spoon=None, receiving_conveyor=None))[0] for p in points]
            nominal_flow, why = _predict(case_at(brief, nominal, hood=h, spoon=None, receiving_conveyor=None))
            if nominal_flow is None or any(f is None for f in flows):
                cache_h[key] = None
            else:
                edges = [path for f in flows for path in _stream_edges_leaving(f, brief)]
                cache_h[key] = (h, flows, edges, _path_from(exit_state(nominal_flow.case, nominal_flow.hood), brief))
        return cache_h[key]

    if hood is not None:
        if hood_ending(hood.theta_end_deg) is None:
            raise DesignInfeasible(f"{brief.source}: design.hood: the envelope's middle does not flow through the "
                                   f"designed hood")
        _, upstream, falls, nominal_fall = hood_ending(hood.theta_end_deg)

    def spoon_eval(x):
        key = tuple(np.round(x, 6))
        if key not in cache_s:
            h, up, fall_paths, nominal_path = hood, upstream, falls, nominal_fall
            if end_range is not None:
                ending = hood_ending(x[-1])
                if ending is None:
                    cache_s[key] = None
                    return None
                h, up, fall_paths, nominal_path = ending
            try:
                s = spoon_on(point_on(nominal_path, x[0], FLIGHT_DT_S), x[1], x[2], x[3], ds.width_m, ds.liner,
                             x[4] if ds.exit_straight_max_m > 0 else 0.0, brief.receiving_conveyor.inclination_deg,
                             taper)
                s = widen_to_catch("spoon", s, fall_paths)
            except ValueError:
                s = None
            if s is not None and not _loadable(brief, s):
                s = None
            cache_s[key] = None if s is None else evaluate(brief, h, s, points, upstream=up, counter=counter)
        return cache_s[key]

    def spoon_cost(x, impact_w=d.objective.impact, belt_w=d.objective.belt_speed):
        return _cost(spoon_eval(x), brief, impact_w, belt_w)

    say("spoon: searching centre, radius and angles ...")
    xs = _search(spoon_cost, bounds, brief)
    chosen = _reached(spoon_eval(xs), brief, "spoon", "fall")
    stage_x["spoon"] = xs.tolist()
    hood = chosen.hood

    say(f"trade-off: {d.search.pareto_points} designs from gentlest impact to closest belt speed ...")
    pareto = []
    for w in np.linspace(1.0, 0.0, d.search.pareto_points):
        total = d.objective.impact + d.objective.belt_speed or 1.0
        iw, bw = float(w) * total, float(1 - w) * total
        x = _polish(lambda v: spoon_cost(v, iw, bw), xs, bounds, max(1, round(0.6 * d.search.polish_per_variable)) * len(bounds))
        e = spoon_eval(x)
        if e is not None and not any(e.failures):
            pareto.append(ParetoRow(iw, bw, e))
    given = None
    if brief.hood is not None or brief.spoon is not None:
        given = evaluate(brief, brief.hood, brief.spoon, points)
    designed = brief.model_copy(update={"hood": hood, "spoon": chosen.spoon,
                                        "chute_flow": brief.chute_flow.model_copy(update={"hood_entry": None,
                                                                                          "spoon_entry": None})})
    designed._source = brief.source
    return DesignResult(designed, chosen, pareto, given, counter.n, stage_x=stage_x)


def dominated(rows: list[ParetoRow], case: Case) -> list[bool]:
    """Whether each row is dominated (another is no worse in impact, belt speed and size, better in one)."""
    keys = [(r.evaluation.worst_value("hood_impact_angle", "spoon_impact_angle"),
             r.evaluation.worst_value("exit_vs_belt_speed"), r.evaluation.size_m, not r.evaluation.feasible)
            for r in rows]
    out = []
    for i, a in enumerate(keys):
        out.append(any(all(b[k] <= a[k] for k in range(4)) and any(b[k] < a[k] for k in range(4))
                       for j, b in enumerate(keys) if j != i))
    return out


def infeasible_message(result: DesignResult) -> Optional[str]:
    """One line naming the rule that cannot be met and by how much, or None when every rule is kept."""
    if result.chosen.feasible:
        return None
    lines = result.chosen.shortfalls()
    more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
    return f"{result.case.source}: design: no hood and spoon found that keep every rule: {lines[0]}{more}"


__all__ = ["DesignInfeasible", "DesignResult", "Evaluation", "design_transfer", "dominated", "evaluate",
           "infeasible_message"]
