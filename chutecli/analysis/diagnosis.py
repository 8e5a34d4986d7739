"""Find where a simulation and its recordings part, name the physics left out, fit it.

The diagnosis reads **only** the case files and their recordings (plus, when given,
DEM results that were made from those same case files).  Every operating point and
every zone (trajectory envelope, hood, spoon) the recordings cover is used jointly.

1. **Error model** (:mod:`chutecli.analysis.uncertainty`): per bin the recording's
   standard error, the simulation's own and a floor for rig-to-rig scatter.
2. **Locate** (:mod:`chutecli.analysis.scan`): a scan over runs of adjacent bins in each
   zone with a family-wise p-value; plus a global chi-square test for mismatches that
   change sign from bin to bin.
3. **Candidates** (:data:`chutecli.analysis.effects.EFFECTS`): each effect's one
   parameter is fitted jointly over all operating points and zones on the analytic
   surrogates (Roberts' chute flow, the discharge test and free flight).  With a DEM
   baseline the surrogate supplies only the *change* the effect makes, added to the
   DEM's own prediction.
4. **Decide**: likelihood-ratio test (chi-bar-squared when the null is on the
   parameter's bound), BIC, the fitted value off the search bounds, and a held-out
   check (leave one zone or operating point out); then the posterior probability of
   every effect and of the null from priors set before the data
   (:mod:`chutecli.analysis.priors`), and the verdict from both
   (:mod:`chutecli.analysis.verdict`: an effect, ``none``, ``ambiguous`` with the
   measurement that would separate the rivals, or ``unexplained``).  The plausibility
   flag (the value inside the prior's central 95 %) is reported, not a veto.
5. The chosen effect's fitted model is what :mod:`chutecli.report.diagnosis` plots
   against the baseline; ``chute diagnose --confirm-dem`` re-runs DEM with it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Callable, Optional

import numpy as np
import pandas as pd
from scipy import optimize, stats

from chutecli.analysis import uncertainty as unc
from chutecli.analysis.comparison import RecordedTable, model_at, recorded_tables
from chutecli.analysis.dem_tables import DemTables
from chutecli.analysis.effects import EFFECTS, Effect
from chutecli.analysis.priors import log_evidence, posterior_probabilities, prior_for
from chutecli.analysis.verdict import Candidate, decide
from chutecli.analysis.scan import scan, window_p_value
from chutecli.errors import CaseError
from chutecli.spec.model import Case
from chutecli.spec.overrides import with_overrides
from chutecli.tables import Envelope, VelocityTable

log = logging.getLogger("chutecli")

#: Significance level of every test of the diagnosis.
ALPHA = 0.05
#: An augmented model must lower BIC by at least this much ("positive" evidence).
EVIDENCE_DBIC = -2.0
#: A fitted value within this share of the search range of an end is "at the bound".
AT_BOUND_SHARE = 0.01
#: Grid of each effect's first, coarse fit.
GRID_POINTS = 13
#: chi-square contribution of a bin the fitted model does not reach (the stream left
#: the surface or stalled before it): a 5-sigma miss.
UNCOVERED_PENALTY = 25.0
#: Critical chi-square change of a 95 % profile interval (one parameter).
INTERVAL_DCHI2 = float(stats.chi2.ppf(0.95, 1))

ZONES = ("trajectory", "hood", "spoon")


# ----------------------------------------------------------------------------- inputs
@dataclass
class OperatingPointData:
    """One case (operating point), its recordings and, optionally, its DEM result."""

    index: int
    case: Case
    recorded: list[RecordedTable]
    dem: Optional[DemTables] = None

    @property
    def label(self) -> str:
        return self.case.name

    @property
    def methods(self) -> dict:
        """zone -> how that zone was recorded (the first recording of the zone decides)."""
        out: dict = {}
        for rec in self.recorded:
            out.setdefault(rec.zone, rec.method)
        return out


def operating_points(cases: list[Case], recordings: list[list], dem: list[Optional[DemTables]]) -> list[OperatingPointData]:
    out = []
    for i, (case, recs, d) in enumerate(zip(cases, recordings, dem)):
        tables, notes = recorded_tables(case, recs)
        for note in notes:
            log.info("%s", note)
        out.append(OperatingPointData(i, case, tables, d))
    return out


# ------------------------------------------------------------------- surrogate models
def analytic_values(case: Case, requests: dict[tuple[str, str], np.ndarray],
                    methods: Optional[dict] = None) -> dict[tuple[str, str], np.ndarray]:
    """The analytic models' values at the requested positions; NaN where they do not reach.

    ``requests`` maps (zone, quantity) to positions: hood/spoon ``speed`` at angles [deg],
    trajectory ``z_lower``/``z_upper``/``z_centre``/``z_width`` at x [m].  ``methods``
    (zone -> recording method) reads the modelled stream as that zone was recorded
    (:mod:`chutecli.analysis.observe`: the expected reading); without it the model's own
    lines and speeds are returned.  A case the models cannot follow (the stream misses
    the hood) gives NaN everywhere.
    """
    from chutecli.analysis.observe import expected_tracked_speed, stream_reading

    from chutecli.predict.transfer import free_flight, predict_flow
    from chutecli.predict.trajectory import material_terminal_velocity, stream_launches

    out = {key: np.full(np.shape(pos), np.nan) for key, pos in requests.items()}
    zones = {zone for zone, _ in requests}
    # Only the part of the chain the recordings need: nothing downstream changes upstream.
    trim = {"receiving_conveyor": None}
    if "spoon" not in zones:
        trim["spoon"] = None
    case = case.model_copy(update=trim)
    try:
        if zones & {"hood", "spoon"}:
            extra = [SimpleNamespace(zone=zone, data=SimpleNamespace(theta_deg=pos))
                     for (zone, _), pos in requests.items() if zone in ("hood", "spoon")]
            flow = predict_flow(case, extra)
            for (zone, quantity), pos in requests.items():
                z = getattr(flow, zone, None) if zone in ("hood", "spoon") else None
                if z is not None:
                    out[(zone, quantity)] = model_at(z.theta_deg, z.v_mps, pos)
                    method = (methods or {}).get(zone)
                    if getattr(method, "kind", None) == "tracked_particles":
                        out[(zone, quantity)] = expected_tracked_speed(out[(zone, quantity)], method.speed_noise_mps)
        if any(zone == "trajectory" for zone, _ in requests):
            drag = material_terminal_velocity(case) if case.chute_flow.air_drag else None
            launches = stream_launches(case)
            paths = {stream: free_flight(*launches[stream], drag) for stream in ("lower", "upper")}
            for (zone, quantity), pos in requests.items():
                if zone != "trajectory":
                    continue
                lines = [model_at(paths[s].x_m, paths[s].z_m, pos) for s in ("lower", "upper")]
                out[(zone, quantity)] = stream_reading((methods or {}).get(zone), case, pos, *lines)[quantity][0]
    except (CaseError, ValueError) as exc:
        log.debug("surrogate not evaluated for %s: %s", case.name, exc)
    return out


# ----------------------------------------------------------------------- observations
def _velocity_rows(op: OperatingPointData, zone: str, table: VelocityTable) -> pd.DataFrame:
    ok = table.valid
    se, source = unc.recorded_speed_se(table.v_std_mps, table.v_min_mps, table.v_max_mps, table.n)
    frame = pd.DataFrame({
        "op": op.index, "zone": zone, "quantity": "speed", "position": table.theta_deg[ok],
        "observed": table.v_avg_mps[ok], "se_rec": se[ok], "se_rec_source": source[ok], "n": table.n[ok],
    })
    # flow order: a hood runs towards decreasing angle, a spoon towards increasing
    return frame.sort_values("position", ascending=(zone != "hood"), kind="stable")


#: An envelope enters as its centre line and its width, separately: a width difference (the
#: feed, the reading) is then never taken for a shift of the stream (slip, drag).
ENVELOPE_QUANTITIES = ("z_centre", "z_width")


def _envelope_rows(op: OperatingPointData, env: Envelope) -> list[pd.DataFrame]:
    from chutecli.analysis.observe import envelope_quantities

    rows = []
    for quantity, (x, values) in envelope_quantities(env).items():
        if quantity not in ENVELOPE_QUANTITIES:
            continue
        ok = np.isfinite(values)
        rows.append(pd.DataFrame({
            "op": op.index, "zone": "trajectory", "quantity": quantity, "position": x[ok],
            "observed": values[ok], "se_rec": np.nan, "se_rec_source": "grid floor", "n": np.nan,
        }).sort_values("position", kind="stable"))
    return rows


def dem_values(dem: DemTables, zone: str, quantity: str, pos: np.ndarray,
               method=None) -> tuple[np.ndarray, np.ndarray]:
    """A DEM result's values at the recordings' positions and their standard errors (NaN outside).

    Read as ``method`` reads (default: the paper's method of the zone) when the result kept
    its dumps (:func:`dem_observed`); else its own tables.
    """
    observed = dem_observed(dem, zone, quantity, pos, method)
    if observed is not None:
        return observed[0], observed[2]
    if zone in ("hood", "spoon"):
        t = dem.tables.get(zone)
        if t is None:
            return np.full(pos.shape, np.nan), np.full(pos.shape, np.nan)
        ok = t.valid
        se = unc.dem_speed_se(t.v_std_mps[ok], t.n[ok])
        return model_at(t.theta_deg[ok], t.v_avg_mps[ok], pos), model_at(t.theta_deg[ok], se, pos)
    env = dem.envelope
    if env is None:
        return np.full(pos.shape, np.nan), np.full(pos.shape, np.nan)
    from chutecli.analysis.observe import envelope_quantities

    x, values = envelope_quantities(env)[quantity]
    return model_at(x, values, pos), np.zeros(pos.shape)


def dem_observed(dem: DemTables, zone: str, quantity: str, pos: np.ndarray, method=None):
    """(expected reading, scatter of one reading, its standard error) of a DEM result read by
    ``method`` at the positions, or None when the result kept no dumps to read
    (:func:`chutecli.analysis.observe.observe_dem_tables`)."""
    from chutecli.analysis.observe import default_method, observe_dem_tables

    if method is None:
        method = default_method("grid_envelope" if zone == "trajectory" else "tracked_particles")
    observed, note = observe_dem_tables(method, zone, dem)
    if observed is None:
        log.info("%s", note)
        return None
    return observed.at(quantity, pos)


def observed_baseline(op: OperatingPointData, requests: dict, notes: list[str]):
    """The baseline read the way each zone was recorded (:mod:`chutecli.analysis.observe`).

    Returns per (zone, quantity): the expected reading, its standard error (se_sim), one
    reading's scatter (for zones whose recordings state none: the envelope) and its source.
    """
    from chutecli.analysis.observe import stream_reading

    methods = op.methods
    base, se_sim, scatter = {}, {}, {}
    if op.dem is not None:
        source = "observation model (resampled DEM)"
        for key, pos in requests.items():
            observed = dem_observed(op.dem, *key, pos, methods.get(key[0]))
            if observed is None:
                base[key], se_sim[key] = dem_values(op.dem, *key, pos)
                source = "grid floor"
                if f"{op.label}: DEM read as its own tables" not in notes:
                    notes.append(f"{op.label}: DEM read as its own tables (no dumps kept), not as the recordings were taken")
            else:
                base[key], scatter[key], se_sim[key] = observed
        return base, se_sim, scatter, source
    base = analytic_values(op.case, requests, methods)
    se_sim = {key: np.zeros(np.shape(pos)) for key, pos in requests.items()}
    for key, pos in requests.items():
        if key[0] == "trajectory":
            lines = analytic_values(op.case, {("trajectory", "z_lower"): pos, ("trajectory", "z_upper"): pos})
            reading = stream_reading(methods.get("trajectory"), op.case, pos, lines[("trajectory", "z_lower")],
                                     lines[("trajectory", "z_upper")])
            scatter[key] = reading[key[1]][1]
    return base, se_sim, scatter, "observation model (analytic stream)"


#: Columns of the observations holding a correlated mode's one-sigma displacement per bin
#: [m/s or m]: the set-up term (``mode_setup_*``, one launch for a whole centre line) and an
#: analytic baseline's model-form offsets (``mode_model_form_<class>``, one per bin class).
MODE_PREFIX = "mode_"
SETUP_COLUMNS = {mode: f"{MODE_PREFIX}setup_{mode}" for mode in unc.SETUP_MODES}
#: Finite-difference steps of the launch modes: a share of the speed, degrees.
_LAUNCH_STEP = {"launch_speed": 0.01, "launch_angle": 0.5}


def launch_modes(case: Case, x_m: np.ndarray) -> dict[str, np.ndarray]:
    """How the stream's centre line moves at the stations ``x_m`` [m] per unit change of its launch:
    mode -> dz [m per share of the launch speed, m per deg of launch angle].

    The centroid stream of the case's discharge (:func:`chutecli.predict.trajectory.stream_launches`)
    flown with the case's drag setting, its launch speed scaled or its direction turned by a small
    step (central differences); NaN where the flight does not reach.  The shape of the set-up term:
    one launch for the whole throw moves every station together, most at the far end.
    """
    from chutecli.predict.trajectory import material_terminal_velocity, stream_launches
    from chutecli.predict.transfer import free_flight

    x_m = np.asarray(x_m, dtype=float)
    drag = material_terminal_velocity(case) if case.chute_flow.air_drag else None
    x0, z0, vx0, vz0 = stream_launches(case)["centroid"]
    speed, angle = math.hypot(vx0, vz0), math.atan2(vz0, vx0)

    def centre(scale: float, turn_deg: float) -> np.ndarray:
        v, a = speed * scale, angle + math.radians(turn_deg)
        path = free_flight(x0, z0, v * math.cos(a), v * math.sin(a), drag)
        return model_at(path.x_m, path.z_m, x_m)

    h_v, h_a = _LAUNCH_STEP["launch_speed"], _LAUNCH_STEP["launch_angle"]
    return {"launch_speed": (centre(1 + h_v, 0.0) - centre(1 - h_v, 0.0)) / (2 * h_v),
            "launch_angle": (centre(1.0, h_a) - centre(1.0, -h_a)) / (2 * h_a)}


def _attach_correlated_modes(ops: list[OperatingPointData], obs: pd.DataFrame) -> None:
    """The correlated parts of the error model, as mode columns (see :data:`MODE_PREFIX`): each
    trajectory centre line's launch-state set-up term (:func:`chutecli.analysis.uncertainty.setup_sigmas`)
    and, for an analytic baseline, each zone class's model-form offset."""
    sigmas = unc.setup_sigmas()
    modes: dict[str, np.ndarray] = {}

    def put(name: str, index, values) -> None:
        col = modes.setdefault(name, np.zeros(len(obs)))
        col[np.asarray(index)] = np.nan_to_num(np.asarray(values, dtype=float), nan=0.0)

    for (op, zone, quantity), g in obs.groupby(["op", "zone", "quantity"], sort=False):
        if ops[op].dem is None:
            classes = unc.position_classes(zone, g.position)
            for cls, values in unc.model_form_modes(zone, quantity, classes, g.baseline).items():
                put(f"{MODE_PREFIX}model_form_{cls}", g.index, values)
        if zone != "trajectory" or quantity != "z_centre" or not any(sigmas.values()):
            continue
        try:
            launch = launch_modes(ops[op].case, g.position.to_numpy(float))
        except (CaseError, ValueError) as exc:  # no discharge to perturb: no set-up term
            log.debug("no launch modes for %s: %s", ops[op].label, exc)
            continue
        for mode, col in SETUP_COLUMNS.items():
            if sigmas[mode] > 0:
                put(col, g.index, sigmas[mode] * launch[mode])
    for name, values in modes.items():
        obs[name] = values


def correlated_groups(obs: pd.DataFrame, sigma: Optional[np.ndarray] = None,
                 prefix: str = MODE_PREFIX) -> list[tuple[np.ndarray, np.ndarray]]:
    """(bin indices, modes / sigma) per sequence that carries correlated modes (columns starting
    with ``prefix``: every mode, or only the set-up term's with ``f"{MODE_PREFIX}setup_"``), for
    :func:`chutecli.analysis.uncertainty.correlated_chi_square` and the scan's null."""
    cols = [c for c in obs.columns if str(c).startswith(prefix)]
    if not cols:
        return []
    sigma = obs.sigma.to_numpy() if sigma is None else np.asarray(sigma, dtype=float)
    out = []
    for _, g in obs.groupby("sequence", sort=True):
        idx = g.index.to_numpy()
        u = g[cols].to_numpy(float)
        keep = np.any(u != 0.0, axis=0)
        if keep.any():
            out.append((idx, u[:, keep] / sigma[idx, None]))
    return out


def _cached_correlated_groups(obs: pd.DataFrame) -> list[tuple[np.ndarray, np.ndarray]]:
    groups = obs.attrs.get("_correlated_groups")
    if groups is None:
        groups = obs.attrs["_correlated_groups"] = correlated_groups(obs)
    return groups


def build_observations(ops: list[OperatingPointData]) -> tuple[pd.DataFrame, list[str]]:
    """Every compared bin with its error model and baseline prediction.

    Columns: op, zone, quantity, position, observed, se_rec, se_rec_source, n,
    baseline, se_sim, floor, sigma, sequence (one per op, zone and quantity, in flow
    order).  Bins the baseline does not reach are left out and noted.
    """
    notes: list[str] = []
    parts = []
    for op in ops:
        frames = []
        for rec in op.recorded:
            notes.extend(getattr(rec, "notes", ()))  # what the recordings reader dropped, and why
            if isinstance(rec.data, VelocityTable):
                if getattr(op.case, rec.zone, None) is None:
                    notes.append(f"{op.label}: {rec.label} is a {rec.zone} recording but the case has no {rec.zone}")
                    continue
                frames.append(_velocity_rows(op, rec.zone, rec.data))
            elif isinstance(rec.data, Envelope):
                frames.extend(_envelope_rows(op, rec.data))
        if not frames:
            notes.append(f"{op.label}: no recordings to diagnose")
            continue
        frame = pd.concat(frames, ignore_index=True)
        requests = {key: g.position.to_numpy(float) for key, g in frame.groupby(["zone", "quantity"], sort=False)}
        base, se_sim, scatter, source = observed_baseline(op, requests, notes)
        frame["baseline"] = np.nan
        frame["se_sim"] = np.nan
        for key, g in frame.groupby(["zone", "quantity"], sort=False):
            frame.loc[g.index, "baseline"] = base[key]
            frame.loc[g.index, "se_sim"] = se_sim[key]
            if key[0] == "trajectory" and key in scatter:
                # one reading's own scatter, from the observation model (the recording gives none)
                frame.loc[g.index, "se_rec"] = scatter[key]
                frame.loc[g.index, "se_rec_source"] = source
        parts.append(frame)
    if not parts:
        raise CaseError(ops[0].case.source if ops else "<case>", "recordings",
                        "no recording the diagnosis can compare (it needs hood/spoon speeds or a trajectory envelope)")
    obs = pd.concat(parts, ignore_index=True)
    missing = ~np.isfinite(obs.baseline)
    if missing.any():
        for (op, zone), g in obs[missing].groupby(["op", "zone"]):
            notes.append(f"{ops[op].label}: {len(g)} {zone} bin(s) lie outside the baseline simulation and are left out")
        obs = obs[~missing].reset_index(drop=True)
    speed = obs.quantity == "speed"
    obs["floor"] = np.where(speed, unc.speed_floor(obs.observed),
                            np.where(obs.quantity == "z_width", unc.ENVELOPE_WIDTH_FLOOR_M, unc.ENVELOPE_FLOOR_M))
    obs["se_model"] = 0.0
    for (op, zone, quantity), g in obs.groupby(["op", "zone", "quantity"], sort=False):
        kind = "DEM" if ops[op].dem is not None else "analytic"
        obs.loc[g.index, "se_model"] = unc.model_sigma(zone, quantity, unc.position_classes(zone, g.position),
                                                      g.baseline, kind)
    obs["sigma"] = unc.total_sigma(obs.se_rec, obs.se_sim, obs.floor, obs.se_model)
    obs["sequence"] = obs.groupby(["op", "zone", "quantity"], sort=False).ngroup()
    _attach_correlated_modes(ops, obs)
    return obs, notes


# --------------------------------------------------------------------------- models
class Predictor:
    """Predictions of the baseline augmented by one or more effects, for every bin."""

    def __init__(self, ops: list[OperatingPointData], obs: pd.DataFrame):
        self.ops = ops
        self.obs = obs
        self._requests = {
            op.index: {key: g.position.to_numpy(float) for key, g in obs[obs.op == op.index].groupby(["zone", "quantity"], sort=False)}
            for op in ops
        }
        self._index = {
            op.index: {key: g.index.to_numpy() for key, g in obs[obs.op == op.index].groupby(["zone", "quantity"], sort=False)}
            for op in ops
        }
        self._null_surrogate: dict[int, dict] = {}
        self.evaluations = 0

    def _surrogate(self, op: OperatingPointData, overrides: dict) -> dict:
        self.evaluations += 1
        try:
            case = with_overrides(op.case, overrides) if overrides else op.case
        except CaseError as exc:  # a value the case model refuses: the model cannot be evaluated there
            log.debug("%s", exc)
            return {key: np.full(np.shape(pos), np.nan) for key, pos in self._requests[op.index].items()}
        return analytic_values(case, self._requests[op.index], op.methods)

    def __call__(self, effects: dict[str, float]) -> np.ndarray:
        """Predicted value of every bin (NaN where the model does not reach)."""
        pred = np.full(len(self.obs), np.nan)
        for op in self.ops:
            if op.index not in self._requests or not self._requests[op.index]:
                continue
            overrides: dict = {}
            for name, value in effects.items():
                overrides.update(EFFECTS[name].surrogate(op.case, value))
            values = self._surrogate(op, overrides)
            if op.dem is not None:
                # DEM baseline: the surrogate gives only the change the effect makes
                if op.index not in self._null_surrogate:
                    self._null_surrogate[op.index] = self._surrogate(op, {})
                null = self._null_surrogate[op.index]
                for key, idx in self._index[op.index].items():
                    # where the surrogate does not reach a bin even without the effect (DEM
                    # reaches spoon bins Roberts' stream misses), it cannot say what the effect
                    # changes there: no change, rather than a miss that every value but the
                    # null (the baseline itself) would pay for
                    change = np.where(np.isfinite(null[key]), values[key] - null[key], 0.0)
                    pred[idx] = self.obs.baseline.to_numpy()[idx] + change
            else:
                for key, idx in self._index[op.index].items():
                    pred[idx] = values[key]
        return pred


def chi_square(obs: pd.DataFrame, pred: np.ndarray, mask: Optional[np.ndarray] = None) -> float:
    """Chi-square of a prediction over the (masked) bins: per-bin sigmas plus the set-up term's
    correlated modes (:func:`chutecli.analysis.uncertainty.correlated_chi_square`)."""
    z = (obs.observed.to_numpy() - pred) / obs.sigma.to_numpy()
    return unc.correlated_chi_square(z, _cached_correlated_groups(obs), mask, UNCOVERED_PENALTY)


def standardised(obs: pd.DataFrame, pred: np.ndarray) -> np.ndarray:
    return (obs.observed.to_numpy() - pred) / obs.sigma.to_numpy()


# ------------------------------------------------------------------------ one effect
@dataclass
class EffectFit:
    effect: str
    parameter: str
    unit: str
    applicable: bool
    reason: Optional[str] = None
    null_value: float = math.nan
    value: float = math.nan
    interval: tuple[float, float] = (math.nan, math.nan)
    physical_range: tuple[float, float] = (math.nan, math.nan)
    search_range: tuple[float, float] = (math.nan, math.nan)
    range_basis: str = ""
    chi2: float = math.nan
    delta_chi2: float = math.nan
    p_value: float = math.nan
    delta_bic: float = math.nan
    in_range: bool = False
    at_bound: bool = False
    heldout_scheme: str = ""
    heldout_rmse_before: float = math.nan
    heldout_rmse_after: float = math.nan
    heldout_rmse_mps_before: float = math.nan
    heldout_rmse_mps_after: float = math.nan
    accepted: bool = False
    rejected_because: list[str] = field(default_factory=list)
    meaning: str = ""
    #: the value and interval in the quantity an engineer quotes (air drag: terminal velocity)
    shown_name: str = ""
    shown_value: float = math.nan
    shown_interval: tuple[float, float] = (math.nan, math.nan)
    #: the prior (set before the data) and the evidence of the effect's model
    prior_basis: str = ""
    log_evidence: float = math.nan
    log_evidence_laplace: float = math.nan
    #: posterior probability of this effect being the one missing (filled by diagnose)
    probability: float = math.nan
    #: every (value, chi2) evaluated, for the profile plot
    profile: list[tuple[float, float]] = field(default_factory=list)
    prediction: Optional[np.ndarray] = None

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("prediction", "profile")}
        d["interval"] = list(self.interval)
        d["range"] = list(self.physical_range)
        d.pop("physical_range")
        d["search_range"] = list(self.search_range)
        d["shown_interval"] = sorted(self.shown_interval) if self.shown_name else list(self.shown_interval)
        d["profile"] = [list(p) for p in self.profile]
        return d


def _heldout_groups(obs: pd.DataFrame) -> tuple[str, list[np.ndarray]]:
    keys = obs.op.astype(str) + ":" + obs.zone
    groups = [np.flatnonzero(keys.to_numpy() == k) for k in pd.unique(keys)]
    if len(groups) >= 2:
        return "leave one zone of one operating point out", groups
    idx = np.arange(len(obs))
    return "alternate bins (one zone only: an interpolation check)", [idx[0::2], idx[1::2]]


def _rmse(values: np.ndarray) -> float:
    v = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(v**2))) if v.size else math.nan


def fit_effect(effect: Effect, predictor: Predictor, obs: pd.DataFrame, chi2_base: float,
               base_pred: np.ndarray) -> EffectFit:
    """Fit one effect's parameter over every bin; test, range-check and hold out."""
    cases = [op.case for op in predictor.ops]
    reasons = [r for r in (effect.inapplicable(c) for c in cases) if r]
    fit = EffectFit(effect.name, effect.parameter, effect.unit, applicable=not reasons,
                    reason="; ".join(sorted(set(reasons))) or None, range_basis=effect.range_basis)
    if reasons:
        return fit
    case0 = cases[0]
    lo, hi = effect.search_range(case0)
    x0 = effect.null(case0)
    fit.null_value, fit.search_range, fit.physical_range = x0, (lo, hi), effect.physical_range(case0)
    evaluated: dict[float, np.ndarray] = {}

    def predict(x: float) -> np.ndarray:
        x = float(min(max(x, lo), hi))
        if x not in evaluated:
            evaluated[x] = predictor({effect.name: x})
        return evaluated[x]

    def chi2_at(x: float, mask=None) -> float:
        return chi_square(obs, predict(x), mask)

    evaluated[float(x0)] = base_pred  # the null is the baseline itself (every effect is neutral there)
    grid = np.unique(np.r_[np.linspace(lo, hi, GRID_POINTS), x0])
    values = np.array([chi2_at(x) for x in grid])
    if np.ptp(values) < 1e-9:
        # the effect changes nothing these recordings see (belt slip on a hood whose
        # entry was measured): nothing to fit
        fit.applicable = False
        fit.reason = "changes nothing the recordings see"
        fit.profile = [(float(x), float(v)) for x, v in zip(grid, values)]
        return fit
    k = int(np.argmin(values))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    res = optimize.minimize_scalar(chi2_at, bounds=(a, b), method="bounded",
                                   options={"xatol": 1e-4 * (hi - lo)})
    x_hat = float(res.x) if res.fun <= values[k] else float(grid[k])
    chi2_hat = chi2_at(x_hat)
    fit.value, fit.chi2 = x_hat, chi2_hat
    fit.prediction = predict(x_hat)

    # 95 % profile interval: where chi2 rises by INTERVAL_DCHI2 on either side
    target = chi2_hat + INTERVAL_DCHI2

    def edge(towards: float) -> float:
        if chi2_at(towards) <= target:
            return towards
        return float(optimize.brentq(lambda x: chi2_at(x) - target, x_hat, towards, xtol=1e-3 * (hi - lo)))

    try:
        fit.interval = (edge(lo), edge(hi))
    except ValueError:
        fit.interval = (math.nan, math.nan)

    fit.delta_chi2 = max(chi2_base - chi2_hat, 0.0)
    p = float(stats.chi2.sf(fit.delta_chi2, 1))
    fit.p_value = 0.5 * p if effect.null_on_bound(case0) else p  # chi-bar-squared on a bound
    n = len(obs)
    fit.delta_bic = -fit.delta_chi2 + math.log(n)
    plo, phi = fit.physical_range
    fit.in_range = plo - 1e-9 <= x_hat <= phi + 1e-9
    share = AT_BOUND_SHARE * (hi - lo)
    fit.at_bound = (x_hat - lo < share and not math.isclose(lo, x0)) or (hi - x_hat < share and not math.isclose(hi, x0))

    # held out: fit on the other groups (over the values already evaluated), predict this one
    scheme, groups = _heldout_groups(obs)
    fit.heldout_scheme = scheme
    xs = sorted(evaluated)
    z_before, z_after, e_before, e_after = [], [], [], []
    speed = (obs.quantity == "speed").to_numpy()
    for g in groups:
        train = np.ones(len(obs), dtype=bool)
        train[g] = False
        if not train.any():
            continue
        best = min(xs, key=lambda x: chi_square(obs, evaluated[x], train))
        pred_g = evaluated[best][g]
        z_before.append(standardised(obs, base_pred)[g])
        z_after.append(standardised(obs, evaluated[best])[g])
        sp = speed[g]
        e_before.append((obs.observed.to_numpy()[g] - base_pred[g])[sp])
        e_after.append((obs.observed.to_numpy()[g] - pred_g)[sp])
    if z_before:
        fit.heldout_rmse_before = _rmse(np.concatenate(z_before))
        fit.heldout_rmse_after = _rmse(np.concatenate(z_after))
        fit.heldout_rmse_mps_before = _rmse(np.concatenate(e_before))
        fit.heldout_rmse_mps_after = _rmse(np.concatenate(e_after))
    fit.profile = sorted((float(x), chi_square(obs, p_)) for x, p_ in evaluated.items())
    fit.meaning = effect.meaning(case0, x_hat)
    fit.shown_name = effect.display_name or f"{effect.parameter} [{effect.unit}]"
    fit.shown_value = effect.shown(case0, x_hat)
    fit.shown_interval = tuple(sorted(effect.shown(case0, v) for v in fit.interval))
    return fit


def judge(fit: EffectFit, n_candidates: int) -> None:
    """Accept or reject a fitted effect, saying why."""
    why = []
    if not fit.applicable:
        why.append(f"does not apply ({fit.reason})")
    else:
        if not fit.p_value < ALPHA / max(n_candidates, 1):
            why.append(f"no significant improvement (p = {fit.p_value:.3g}, Bonferroni level {ALPHA / max(n_candidates, 1):.3g})")
        if not fit.delta_bic <= EVIDENCE_DBIC:
            why.append(f"BIC not lowered enough (delta BIC {fit.delta_bic:+.1f})")
        if fit.at_bound:
            why.append(f"{fit.parameter} stuck at its search bound")
        if not (fit.heldout_rmse_after < fit.heldout_rmse_before):
            why.append("does not predict held-out bins better")
    fit.rejected_because = why
    fit.accepted = not why
    if fit.applicable and not fit.in_range:
        # the plausibility flag: priced in by the prior, reported, not a veto
        fit.rejected_because = why + [f"(flag) {fit.parameter} = {fit.value:.4g} outside its plausible range "
                                      f"{fit.physical_range[0]:.4g}-{fit.physical_range[1]:.4g} (prior 95 %)"]


# ---------------------------------------------------------------------------- result
@dataclass
class Mismatch:
    op: int
    operating_point: str
    zone: str
    quantity: str
    start: float
    end: float
    unit: str
    p_value: float
    direction: str
    mean_standardised_residual: float
    bins: int

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class Diagnosis:
    ops: list[OperatingPointData]
    obs: pd.DataFrame
    baseline: str
    notes: list[str]
    chi2_base: float
    global_p: float
    scan_p: float
    windows: list[Mismatch]
    significant: bool
    fits: dict[str, EffectFit]
    verdict: str
    #: posterior probability of each explanation ("none": the baseline misses nothing)
    probabilities: dict[str, float]
    indistinguishable: list[list[str]]
    separating: dict
    joint: Optional[dict]
    base_prediction: np.ndarray
    screening_s: float = math.nan
    verdict_reason: str = ""
    summary_lines: list[str] = field(default_factory=list)
    #: the DEM stage (--resolve): its own verdict, which then is the verdict; screening kept
    resolve: Optional[dict] = None

    @property
    def mismatch(self) -> list[Mismatch]:
        return [w for w in self.windows if w.p_value < ALPHA]

    def chosen(self) -> Optional[EffectFit]:
        return self.fits.get(self.verdict)

    def as_dict(self) -> dict:
        return {
            "verdict": self.verdict,
            "verdict_reason": self.verdict_reason,
            "probabilities": self.probabilities,
            "baseline": self.baseline,
            "mismatch": [m.as_dict() for m in self.mismatch],
            "scan": [w.as_dict() for w in self.windows],
            "candidates": [f.as_dict() for f in self.fits.values()],
            "indistinguishable": self.indistinguishable,
            "separating_measurement": self.separating,
            "joint": self.joint,
            "tests": {
                "bins": int(len(self.obs)),
                "chi2_baseline": self.chi2_base,
                "global_p_value": self.global_p,
                "scan_p_value": self.scan_p,
                "significant_mismatch": self.significant,
                "alpha": ALPHA,
            },
            "error_model": {
                "speed_floor_mps": unc.SPEED_FLOOR_MPS,
                "speed_floor_share": unc.SPEED_FLOOR_SHARE,
                "envelope_floor_m": unc.ENVELOPE_FLOOR_M,
                "envelope_width_floor_m": unc.ENVELOPE_WIDTH_FLOOR_M,
                "dem_samples_per_particle": unc.DEM_SAMPLES_PER_PARTICLE,
                "model_terms": {"file": unc.STRUCTURAL_TERMS.name,
                                "source": unc.structural_terms().get("source"),
                                "kind": "structural" if self.baseline == "DEM" else "structural + model_form"},
            },
            "operating_points": [{"index": op.index, "label": op.label, "case": op.case.source,
                                  "dem": str(op.dem.directory) if op.dem else None} for op in self.ops],
            "notes": self.notes,
            "screening_s": self.screening_s,
            "summary": self.summary_lines,
            "resolve": self.resolve,
        }

    def bins_frame(self) -> pd.DataFrame:
        """Every bin: observed, baseline, fitted (chosen effect), residuals."""
        f = self.obs.copy()
        f["operating_point"] = [self.ops[i].label for i in f.op]
        f["baseline_prediction"] = self.base_prediction
        f["z_baseline"] = standardised(self.obs, self.base_prediction)
        chosen = self.chosen()
        if chosen is not None and chosen.prediction is not None:
            f["fitted_prediction"] = chosen.prediction
            f["z_fitted"] = standardised(self.obs, chosen.prediction)
        return f


def _unit(zone: str) -> str:
    return "deg" if zone in ("hood", "spoon") else "m"


def locate(ops: list[OperatingPointData], obs: pd.DataFrame, pred: np.ndarray) -> tuple[list[Mismatch], float, float]:
    """Scan windows per sequence (family-wise p) and the global chi-square test."""
    z = standardised(obs, pred)
    seqs, meta, modes = [], [], []
    by_start = {int(idx[0]): u for idx, u in _cached_correlated_groups(obs)}
    for s, g in obs.groupby("sequence", sort=True):
        idx = g.index.to_numpy()
        seqs.append(z[idx])
        meta.append(g)
        modes.append(by_start.get(int(idx[0])))
    windows, p_scan, null = scan(seqs, modes=modes)
    out = []
    for w in windows:
        g = meta[w.sequence]
        pos = g.position.to_numpy()
        zone = str(g.zone.iloc[0])
        op = int(g.op.iloc[0])
        # z = (recorded - simulated)/sigma: negative means the simulation is faster / higher
        if g.quantity.iloc[0] == "speed":
            direction = "simulation too fast" if w.mean_z < 0 else "simulation too slow"
        elif g.quantity.iloc[0] == "z_width":
            direction = "simulated stream too wide" if w.mean_z < 0 else "simulated stream too narrow"
        else:
            direction = "simulated stream too high" if w.mean_z < 0 else "simulated stream too low"
        out.append(Mismatch(op, ops[op].label, zone, str(g.quantity.iloc[0]), float(pos[w.start]),
                            float(pos[w.stop - 1]), _unit(zone), window_p_value(w.score, null), direction,
                            float(w.mean_z), int(w.stop - w.start)))
    chi2 = chi_square(obs, pred)
    p_global = float(stats.chi2.sf(chi2, len(obs)))
    return out, p_scan, p_global


def _joint_fit(predictor: Predictor, obs: pd.DataFrame, a: EffectFit, b: EffectFit) -> dict:
    lo = np.array([a.search_range[0], b.search_range[0]])
    hi = np.array([a.search_range[1], b.search_range[1]])

    def f(x):
        x = np.clip(x, lo, hi)
        return chi_square(obs, predictor({a.effect: float(x[0]), b.effect: float(x[1])}))

    # from the better single fit with the other effect absent: the joint fit can
    # then only improve on the best single effect
    start = np.array([a.value, b.null_value])
    res = optimize.minimize(f, start, method="Nelder-Mead",
                            options={"xatol": 1e-3, "fatol": 1e-2, "maxfev": 60,
                                     "initial_simplex": [start, start + [0.1 * (hi[0] - lo[0]), 0],
                                                         start + [0, 0.1 * (hi[1] - lo[1])]]})
    x = np.clip(res.x, lo, hi)
    chi2 = float(min(res.fun, a.chi2))
    if res.fun > a.chi2:
        x = start
    best_single = min(a.chi2, b.chi2)
    d = max(best_single - chi2, 0.0)
    return {
        "effects": [a.effect, b.effect],
        "values": [float(x[0]), float(x[1])],
        "chi2": chi2,
        "delta_chi2_vs_best_single": d,
        "p_value_vs_best_single": float(stats.chi2.sf(d, 1)),
        "delta_bic_vs_best_single": -d + math.log(len(obs)),
        "in_range": [bool(f.physical_range[0] - 1e-9 <= v <= f.physical_range[1] + 1e-9) for f, v in zip((a, b), x)],
    }


#: Measurements the diagnosis can propose to separate effects it cannot tell apart,
#: each a change to the case (the same rig, measured differently).
SEPARATING_MEASUREMENTS: dict[str, Callable[[Case], dict]] = {
    "a second feed rate (3x)": lambda c: {"feed_conveyor.feed_rate_tph": 3 * c.feed_conveyor.feed_rate_tph},
    "a second belt speed (1.5x)": lambda c: {"feed_conveyor.belt_speed_mps": 1.5 * c.feed_conveyor.belt_speed_mps},
    "a trajectory envelope": lambda c: {},
}


def separating_measurement(ops: list[OperatingPointData], fits: list[EffectFit]) -> dict:
    """The measurement whose predicted values differ most between the fitted rivals."""
    case = ops[0].case
    scores = {}
    for name, change in SEPARATING_MEASUREMENTS.items():
        try:
            probe = with_overrides(case, change(case)) if change(case) else case
        except CaseError:
            continue
        if name == "a trajectory envelope":
            xs = np.linspace(0.05, 0.5, 10)
            req = {("trajectory", "z_lower"): xs, ("trajectory", "z_upper"): xs}
            floor = unc.ENVELOPE_FLOOR_M
        else:
            req = {}
            for zone in ("hood", "spoon"):
                arc = getattr(probe, zone)
                if arc is not None:
                    req[(zone, "speed")] = np.linspace(arc.theta_start_deg, arc.theta_end_deg, 14)
            floor = unc.SPEED_FLOOR_MPS
        preds = []
        for fit in fits:
            overrides = EFFECTS[fit.effect].surrogate(probe, fit.value)
            try:
                values = analytic_values(with_overrides(probe, overrides), req)
            except CaseError:
                values = {}
            preds.append(np.concatenate([np.ravel(v) for v in values.values()]) if values else np.array([]))
        if len(preds) < 2 or any(p.size == 0 for p in preds):
            continue
        diffs = [_largest_difference(p, q) for i, p in enumerate(preds) for q in preds[i + 1:]]
        if diffs and all(np.isfinite(diffs)):
            scores[name] = float(min(diffs) / floor)
    if not scores:
        return {}
    best = max(scores, key=scores.get)
    return {"measurement": best, "separation_in_floors": scores[best], "all": scores}


def _largest_difference(p: np.ndarray, q: np.ndarray) -> float:
    """max |p - q| over the points both predict; NaN where they share none (no warning)."""
    d = np.abs(p - q)
    d = d[~np.isnan(d)]  # as np.nanmax: an infinite difference stays and fails the caller's finiteness test
    return float(d.max()) if d.size else float("nan")


def diagnose(ops: list[OperatingPointData], effects: Optional[list[str]] = None) -> Diagnosis:
    """The whole diagnosis of one or more operating points (see the module docstring)."""
    import time

    t0 = time.perf_counter()
    obs, notes = build_observations(ops)
    baseline = "DEM" if all(op.dem is not None for op in ops) else "Roberts"
    if any(op.dem is not None for op in ops) and baseline != "DEM":
        raise CaseError(ops[0].case.source or "<case>", "--dem", "give a DEM result for every case or for none")
    base_pred = obs.baseline.to_numpy().copy()
    chi2_base = chi_square(obs, base_pred)
    windows, p_scan, p_global = locate(ops, obs, base_pred)
    significant = (p_scan < ALPHA / 2) or (p_global < ALPHA / 2)

    predictor = Predictor(ops, obs)
    names = effects or list(EFFECTS)
    fits = {name: fit_effect(EFFECTS[name], predictor, obs, chi2_base, base_pred) for name in names}
    n_applicable = sum(f.applicable for f in fits.values())
    for f in fits.values():
        judge(f, n_applicable)

    probabilities = attach_probabilities(fits, ops[0].case, chi2_base)
    ruling = decide(significant, candidates_of(fits), probabilities["none"])
    verdict, indistinguishable = ruling.verdict, ruling.groups
    separating: dict = {}
    if indistinguishable:
        separating = separating_measurement(ops, [fits[n] for n in indistinguishable[0]])
    joint = None
    ranked = sorted((f for f in fits.values() if f.applicable and np.isfinite(f.chi2)), key=lambda f: f.chi2)
    if significant and len(ranked) >= 2:
        joint = _joint_fit(predictor, obs, ranked[0], ranked[1])
    result = Diagnosis(ops, obs, baseline, notes, chi2_base, p_global, p_scan, windows, significant, fits, verdict,
                       probabilities, indistinguishable, separating, joint, base_pred)
    result.verdict_reason = ruling.reason
    result.screening_s = time.perf_counter() - t0
    result.summary_lines = summarise(result)
    return result


def attach_probabilities(fits: dict[str, EffectFit], case: Case, chi2_base: float) -> dict[str, float]:
    """Each applicable fit's prior, evidence and posterior probability; the null's under ``"none"``."""
    log_z = {}
    for f in fits.values():
        if not (f.applicable and f.profile and np.isfinite(f.chi2)):
            continue
        prior = prior_for(EFFECTS[f.effect], case)
        f.prior_basis = prior.basis
        try:
            ev = log_evidence(f.profile, prior, f.search_range)
        except ValueError as exc:
            log.debug("%s: no evidence (%s)", f.effect, exc)
            continue
        f.log_evidence, f.log_evidence_laplace = ev.log_evidence, ev.log_evidence_laplace
        log_z[f.effect] = ev.log_evidence
    probabilities = posterior_probabilities(log_z, chi2_base)
    for f in fits.values():
        f.probability = probabilities.get(f.effect, 0.0 if f.applicable else math.nan)
    return probabilities


def candidates_of(fits: dict[str, EffectFit]) -> list[Candidate]:
    return [Candidate(f.effect, f.chi2, f.probability, f.accepted) for f in fits.values()
            if f.applicable and np.isfinite(f.chi2)]


# --------------------------------------------------------------------------- words
def _where(m: Mismatch) -> str:
    if m.unit == "deg":
        return f"the {m.zone} from {m.start:.0f} to {m.end:.0f} deg"
    return f"the trajectory's {m.quantity.replace('z_', '')} limit from x = {m.start:.2f} to {m.end:.2f} m"


def summarise(d: Diagnosis) -> list[str]:
    """The plain-language summary printed on the terminal."""
    lines = []
    sig = d.mismatch
    base = f"{d.baseline} baseline, {len(d.obs)} bins over {len(d.ops)} operating point(s)"
    if not d.significant:
        lines.append(f"No significant mismatch ({base}; scan p = {d.scan_p:.2f}, chi-square p = {d.global_p:.2f}): verdict none.")
    else:
        if sig:
            parts = [f"{_where(m)} at {m.operating_point} ({m.direction}, p = {m.p_value:.2g})" for m in sig]
            lines.append("Mismatch: " + "; ".join(parts) + f" [{base}].")
        else:
            lines.append(f"Mismatch spread over the bins (chi-square p = {d.global_p:.2g}) [{base}].")
        chosen = d.chosen()
        if chosen is not None:
            lo, hi = chosen.shown_interval
            lines.append(f"Explained by {chosen.effect.replace('_', ' ')}: {chosen.meaning} "
                         f"(95 % interval of the {chosen.shown_name}: {lo:.3g} to {hi:.3g}; "
                         f"delta BIC {chosen.delta_bic:+.1f}, held-out RMSE {chosen.heldout_rmse_before:.2f} -> "
                         f"{chosen.heldout_rmse_after:.2f} standard errors).")
            if not chosen.in_range:
                lines.append(f"Flag: {chosen.effect.replace('_', ' ')} lies outside its plausible range "
                             f"{chosen.physical_range[0]:.4g}-{chosen.physical_range[1]:.4g} (prior 95 %): the data "
                             "demand it against the prior, and no rival fits as well.")
        elif d.indistinguishable:
            group = d.indistinguishable[0]
            lines.append("Ambiguous: " + " or ".join(g.replace("_", " ") for g in group)
                         + ": " + "; ".join(f"{d.fits[g].meaning} (posterior {d.fits[g].probability:.2g})" for g in group)
                         + f" [{d.verdict_reason}].")
            if d.separating:
                lines.append(f"A measurement that would separate them: {d.separating['measurement']} "
                             f"(predictions differ by {d.separating['separation_in_floors']:.1f} error floors).")
        else:
            lines.append(f"Unexplained: no effect of the library explains it ({d.verdict_reason}); the baseline "
                         f"model itself{' (its known model-form difference from DEM is in the error model)' if d.baseline != 'DEM' else ''} "
                         "or physics outside the library is the cause.")
    if d.significant:
        ranked = sorted(d.probabilities.items(), key=lambda kv: -kv[1])
        lines.append("  posterior probabilities: " + ", ".join(f"{k.replace('_', ' ')} {v:.2g}" for k, v in ranked if v >= 1e-4)
                     + (" (others < 1e-4)" if any(v < 1e-4 for _, v in ranked) else "") + ".")
    for f in d.fits.values():
        if f.effect == d.verdict or not f.applicable:
            continue
        if d.significant and f.rejected_because:
            lines.append(f"  {f.effect.replace('_', ' ')} would need {f.meaning}: " + "; ".join(f.rejected_because) + ".")
    untestable = [f for f in d.fits.values() if not f.applicable]
    if untestable:
        lines.append("  not testable on these recordings: "
                     + "; ".join(f"{f.effect.replace('_', ' ')} ({f.reason})" for f in untestable) + ".")
    if d.joint and d.significant:
        j = d.joint
        if j["p_value_vs_best_single"] < ALPHA and j["delta_bic_vs_best_single"] <= EVIDENCE_DBIC:
            names = f"{j['effects'][0]} and {j['effects'][1]}"
            if all(j["in_range"]):
                lines.append(f"  {names} together fit better still "
                             f"(delta BIC {j['delta_bic_vs_best_single']:+.1f} against the best single effect).")
            else:
                out_of = [e for e, ok in zip(j["effects"], j["in_range"]) if not ok]
                lines.append(f"  {names} together fit better only with {', '.join(out_of)} outside its physical range.")
    return lines
