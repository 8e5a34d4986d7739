"""Resolve the rivals with DEM (``chute diagnose --resolve``).

The screening (:func:`chutecli.analysis.diagnosis.diagnose`) fits every effect on analytic
surrogates.  What matters is what the *simulation* needs to match the recordings, so this
stage runs LIGGGHTS itself:

1. **Candidates** (:func:`choose_candidates`): every applicable effect the screening accepted
   or whose fit is within reach of the best (:data:`REACH_DCHI2`), in or out of its plausible
   range, the best ``top`` by chi-square (default 3).
2. **Runs** (:func:`plan_runs`): each candidate in DEM at ``points`` values of its parameter
   (default 2: the screening's fitted value and one half as far again beyond it) for every
   operating point, through the sweep machinery (:mod:`chutecli.calibrate.sweep`: local runs
   in parallel with ``--jobs``, or ``--emit-jobs`` for a cluster and ``--collect`` after).  The
   baseline DEM run (``--dem``) is the parameter's null point; without ``--dem`` a baseline run
   is added per operating point.
3. **Emulator** (:class:`Emulator`): per bin, the DEM responses interpolated in the parameter -
   linear through two values, quadratic through three or more (least squares) - valid over the
   values run, extended by :data:`EXTRAPOLATION_SHARE` of their span on either side.
4. **Refit and test** each candidate on its emulated DEM response over the bins every
   candidate's emulator covers: chi-square, 95 % profile interval, likelihood ratio against
   the baseline run, BIC, held-out bins (the screening's groups), posterior probability
   (prior x likelihood over the emulator's range, null included), and the verdict by the same
   rule as the screening (:func:`chutecli.analysis.verdict.decide`).
   When a candidate's refit lands at its emulator's edge (not at its search range's), one more
   DEM value is run beyond that edge (:func:`edge_extension`: one span of the values run past the
   furthest value on that side, clipped to the search range; at most :data:`EXTEND_ROUNDS` round,
   so at most one run per candidate and operating point) and the stage is refitted.
5. **Separating measurement** from the DEM responses: the zone and operating point (recorded
   or not: the DEM tables hold hood, spoon and envelope) where the rivals' emulated DEM
   responses at their fitted values differ most, in error floors.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from scipy import stats

from chutecli.analysis import uncertainty as unc
from chutecli.analysis.confirm import dem_prediction
from chutecli.analysis.dem_tables import DemTables, read_dem_results
from chutecli.analysis.diagnosis import (ALPHA, EVIDENCE_DBIC, INTERVAL_DCHI2, Diagnosis, EffectFit,
                                         MODE_PREFIX, _heldout_groups, _rmse, dem_values, correlated_groups)
from chutecli.analysis.effects import EFFECTS
from chutecli.analysis.priors import log_evidence, posterior_probabilities, prior_for
from chutecli.analysis.verdict import Candidate, decide
from chutecli.errors import CaseError

log = logging.getLogger("chutecli")

#: A screening fit within this chi-square of the best is "within reach" and is resolved too
#: (the surrogates' error against DEM is of this order on the smoke cases).
REACH_DCHI2 = 10.0
#: Default number of candidates resolved, and DEM values per candidate besides the null.
DEFAULT_TOP = 3
DEFAULT_POINTS = 2
#: The emulator is trusted this share of the span of the values run beyond either end.
EXTRAPOLATION_SHARE = 0.25
#: A refit at its emulator's edge gets one more DEM value this share of the span of the values run
#: beyond the furthest value on that side (1: the span doubles; the emulator then reaches 1.25 spans
#: further than before), clipped to the search range ...
EXTEND_SHARE = 1.0
#: ... in at most this many rounds per diagnosis (the cap: one DEM run per candidate at the edge and
#: operating point; a fit still at the edge after it stays rejected, "resolve wider").
EXTEND_ROUNDS = 1
#: A refit this share of its window's width from an end is "at the edge" (as in the refit's test).
EDGE_SHARE = 0.01
#: Points of the refit's profile over the emulator's range.
PROFILE_POINTS = 401
PLAN = "resolve_plan.json"
FAILURES = "resolve_failures.json"


# ----------------------------------------------------------------------------- plan
def choose_candidates(d: Diagnosis, top: int = DEFAULT_TOP) -> list[EffectFit]:
    """Accepted or within-reach screening fits with a DEM switch, best ``top`` by chi-square."""
    fits = [f for f in d.fits.values() if f.applicable and np.isfinite(f.chi2) and np.isfinite(f.value)]
    if not fits:
        return []
    best = min(f.chi2 for f in fits)
    chosen = [f for f in fits if f.accepted or f.chi2 - best <= REACH_DCHI2]
    chosen = [f for f in chosen if not math.isclose(f.value, f.null_value, abs_tol=1e-9)]
    return sorted(chosen, key=lambda f: f.chi2)[:top]


def resolve_values(fit: EffectFit, points: int = DEFAULT_POINTS) -> list[float]:
    """DEM values of a candidate besides its null: the fitted value, then steps of half its
    distance from the null beyond it (clipped to the search range), so the emulator spans the
    fit from the null and past it."""
    lo, hi = fit.search_range
    step = fit.value - fit.null_value
    out = []
    for k in range(points):
        x = float(min(max(fit.value + 0.5 * k * step, lo), hi))
        if all(not math.isclose(x, y, rel_tol=1e-6) for y in out):
            out.append(x)
    return out


def edge_extension(values_run: list[float], value: float, window: tuple[float, float],
                   search_range: tuple[float, float]) -> Optional[float]:
    """The DEM value to add when a refit lands at its emulator's edge, or None.

    Parameters
    ----------
    values_run : list of float
        The parameter values the emulator was built on (the null included), in the effect's unit.
    value : float
        The refit's value (the profile's minimum), same unit.
    window : (float, float)
        The refit's window: the emulator's range (the values run extended by
        :data:`EXTRAPOLATION_SHARE` of their span) cut to the search range.
    search_range : (float, float)
        The effect's search range.

    Returns
    -------
    float or None
        One span of the values run (times :data:`EXTEND_SHARE`) beyond the furthest value on the
        side where the refit stopped, clipped to the search range; None when the refit is inside
        its window (not within :data:`EDGE_SHARE` of an end), when the end it stopped at is the
        search range's own (nothing beyond to run), or when the value would repeat one run.
    """
    xs = np.asarray(values_run, dtype=float)
    lo, hi = window
    s_lo, s_hi = search_range
    span = float(np.ptp(xs)) if xs.size else 0.0
    if span <= 0.0 or not (hi > lo):
        return None
    tol = EDGE_SHARE * (hi - lo)
    em_lo = float(xs.min()) - EXTRAPOLATION_SHARE * span
    em_hi = float(xs.max()) + EXTRAPOLATION_SHARE * span
    new = None
    if hi - value < tol and em_hi < s_hi - 1e-12:  # stopped at the emulator's upper end, not the search range's
        new = min(float(xs.max()) + EXTEND_SHARE * span, s_hi)
    elif value - lo < tol and em_lo > s_lo + 1e-12:
        new = max(float(xs.min()) - EXTEND_SHARE * span, s_lo)
    if new is None or any(math.isclose(new, float(x), rel_tol=1e-6, abs_tol=1e-12) for x in xs):
        return None
    return float(new)


@dataclass
class PlannedRun:
    effect: str
    value: float
    op: int
    run_id: str
    overrides: dict


def plan_runs(d: Diagnosis, candidates: list[EffectFit], points: int = DEFAULT_POINTS) -> list[PlannedRun]:
    runs = []
    for op in d.ops:
        if op.dem is None:
            runs.append(PlannedRun("baseline", math.nan, op.index, "baseline", {"dem.seed": op.case.dem.seed}))
        for fit in candidates:
            for k, x in enumerate(resolve_values(fit, points), start=1):
                runs.append(PlannedRun(fit.effect, x, op.index, f"{fit.effect}_{k}", EFFECTS[fit.effect].dem(op.case, x)))
    return runs


def _sweep_plans(d: Diagnosis, runs: list[PlannedRun], n_procs: int):
    from chutecli.calibrate.sweep import plan_sweep

    plans = {}
    for op in d.ops:
        mine = [r for r in runs if r.op == op.index]
        if mine:
            plans[op.index] = plan_sweep(op.case, [{"run": r.run_id, **r.overrides} for r in mine],
                                         engine="dem", n_procs=n_procs)
    return plans


def _write_plan(out: Path, d: Diagnosis, runs: list[PlannedRun], points: int, top: int,
                extended: Optional[list] = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    data = {"screening_verdict": d.verdict, "points": points, "top": top, "extended": extended or [],
            "runs": [{"effect": r.effect, "value": r.value, "op": r.op, "run_id": r.run_id,
                      "directory": f"op{r.op}/runs/{r.run_id}"} for r in runs]}
    (out / PLAN).write_text(json.dumps(data, indent=2, default=str) + "\n")


def run_resolve(d: Diagnosis, out: Path, *, profile, jobs: int = 1, n_procs: int = 1, top: int = DEFAULT_TOP,
                points: int = DEFAULT_POINTS, emit_only: bool = False, overwrite: bool = False,
                say: Callable[[str], None] = lambda s: None) -> Optional[dict]:
    """Plan, run (or with ``emit_only`` write the jobs of) the DEM runs, then resolve; a refit
    at its emulator's edge gets one more DEM value beyond it (:func:`edge_extension`, at most
    :data:`EXTEND_ROUNDS` round) and the stage is refitted.

    ``out`` is the resolve folder (``OUT/resolve``): one sweep folder per operating point
    (``op<i>/``) and ``resolve_plan.json``.  Returns the resolve result (``extended``: the
    values added at an edge), or None when only the jobs were written.
    """
    from chutecli.calibrate.sweep import emit_jobs

    if not d.significant:
        return {"verdict": d.verdict, "screening_verdict": d.verdict, "candidates": [],
                "note": "no significant mismatch, so no DEM run is needed"}
    candidates = choose_candidates(d, top)
    if not candidates:
        return {"verdict": d.verdict, "screening_verdict": d.verdict, "candidates": [],
                "note": "no candidate to resolve (no applicable effect moved the fit)"}
    runs = plan_runs(d, candidates, points)
    plans = _sweep_plans(d, runs, n_procs)
    _write_plan(out, d, runs, points, top)
    if emit_only:
        for i, plan in plans.items():
            files = emit_jobs(plan, out / f"op{i}", overwrite=overwrite)
            say(f"wrote {files['commands']} and {files['slurm']}; run them, then: chute diagnose ... --resolve --collect")
        return None
    _execute(d, out, runs, runs, profile, jobs, n_procs, say, prepare=True, overwrite=overwrite)
    result = collect_resolve(d, out)
    extended: list[dict] = []
    for round_ in range(1, EXTEND_ROUNDS + 1):
        wanted = result.get("edge_extension") or []
        if not wanted:
            break
        new = []
        for w in wanted:
            w["round"] = round_
            k = 1 + sum(1 for r in runs if r.effect == w["effect"] and r.op == d.ops[0].index)
            for op in d.ops:
                new.append(PlannedRun(w["effect"], w["value"], op.index, f"{w['effect']}_{k}",
                                      EFFECTS[w["effect"]].dem(op.case, w["value"])))
            say(f"{w['effect']}: the DEM fit stopped at its emulator's edge ({w['fit']:.4g}); "
                f"one more DEM value at {w['value']:.4g}")
        runs = runs + new
        extended += wanted
        _write_plan(out, d, runs, points, top, extended)
        _execute(d, out, runs, new, profile, jobs, n_procs, say, prepare=False, overwrite=overwrite)
        result = collect_resolve(d, out)
    result["extended"] = extended
    return result


def _execute(d: Diagnosis, out: Path, runs: list[PlannedRun], to_run: list[PlannedRun], profile, jobs: int,
             n_procs: int, say: Callable[[str], None], *, prepare: bool, overwrite: bool) -> None:
    """Write every planned run's case (``runs``) into its operating point's sweep folder and run
    ``to_run`` of them, ``jobs`` at a time; ``prepare`` clears the folders first (the first round),
    otherwise the runs already made stay (an edge extension adds to them)."""
    from chutecli.calibrate.parallel import Cancel, run_parallel
    from chutecli.calibrate.sweep import _prepare, _run_dem, write_plan

    plans = _sweep_plans(d, runs, n_procs)
    wanted = {(r.op, r.run_id) for r in to_run}
    work = []
    for i, plan in plans.items():
        folder = out / f"op{i}"
        if prepare:
            _prepare(folder, overwrite)
        write_plan(plan, folder)
        (folder / "runs").mkdir(exist_ok=True)
        work += [(str(folder / "cases" / f"{r.id}.yaml"), str(folder / "runs" / r.id)) for r in plan.runs
                 if (i, r.id) in wanted]
    cancel = Cancel()

    def one(a):
        say(f"running DEM {Path(a[0]).stem} in {a[1]}")
        error = _run_dem(a[0], a[1], profile, on_progress=cancel.check)
        if cancel.event.is_set():
            raise KeyboardInterrupt
        return error

    errors = run_parallel(one, work, jobs, cancel, str(out))
    failed = _read_failures(out)
    for (case_path, run_dir), e in zip(work, errors):
        rel = str(Path(run_dir).relative_to(out))
        failed.pop(rel, None)
        if e:
            say(f"{run_dir} failed: {e}")
            failed[rel] = str(e).replace(run_dir + ": ", "")
    (out / FAILURES).write_text(json.dumps(failed, indent=2) + "\n")


def _read_failures(out: Path) -> dict:
    """Why runs of the resolve folder failed (``resolve_failures.json``: run directory -> message)."""
    try:
        return json.loads((out / FAILURES).read_text())
    except (OSError, ValueError):
        return {}


# ------------------------------------------------------------------------ emulator
@dataclass
class Emulator:
    """Per-bin polynomial in the parameter through the DEM responses."""

    x: np.ndarray        # values run, shape (m,)
    y: np.ndarray        # responses, shape (m, bins); NaN where a run does not reach a bin
    lo: float = field(init=False)
    hi: float = field(init=False)

    def __post_init__(self):
        span = float(np.ptp(self.x))
        self.lo = float(np.min(self.x) - EXTRAPOLATION_SHARE * span)
        self.hi = float(np.max(self.x) + EXTRAPOLATION_SHARE * span)
        m, n = self.y.shape
        self.coef = np.full((3, n), np.nan)  # c2, c1, c0 (c2 = 0 for a line)
        for j in range(n):
            ok = np.isfinite(self.y[:, j])
            xs, ys = self.x[ok], self.y[ok, j]
            if np.unique(xs).size >= 3:
                self.coef[:, j] = np.polyfit(xs, ys, 2)
            elif np.unique(xs).size == 2:
                self.coef[1:, j] = np.polyfit(xs, ys, 1)
                self.coef[0, j] = 0.0

    @property
    def covered(self) -> np.ndarray:
        return np.all(np.isfinite(self.coef), axis=0)

    def __call__(self, x: float) -> np.ndarray:
        c2, c1, c0 = self.coef
        return c2 * x * x + c1 * x + c0

    @property
    def kind(self) -> str:
        return "quadratic" if np.unique(self.x).size >= 3 else "linear"


def _read_plan(out: Path) -> dict:
    path = out / PLAN
    if not path.is_file():
        raise CaseError(str(out), "", f"not a resolve folder (no {PLAN}); run chute diagnose --resolve first")
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise CaseError(str(path), "", f"malformed resolve plan ({exc})") from None


def _responses(d: Diagnosis, out: Path, plan: dict) -> tuple[dict, dict, list[str]]:
    """Per effect: (values, predictions over all bins) including the null; per op the run tables."""
    notes: list[str] = []
    base_pred: dict[int, np.ndarray] = {}
    tables: dict[tuple[str, int, float], DemTables] = {}
    for op in d.ops:
        if op.dem is not None:
            base_pred[op.index] = d.obs.baseline.to_numpy().copy()
            tables[("baseline", op.index, None)] = op.dem
    runs = plan["runs"]
    failures = _read_failures(out)
    for r in runs:
        directory = out / r["directory"]
        try:
            t = read_dem_results(directory)
        except CaseError as exc:
            why = failures.get(r["directory"]) or exc.message
            notes.append(f"{r['effect']} = {r['value']:.4g} at {d.ops[r['op']].label}: no DEM result ({why})")
            continue
        tables[(r["effect"], r["op"], float(r["value"]) if r["effect"] != "baseline" else None)] = t
        if r["effect"] == "baseline":
            base_pred[r["op"]] = dem_prediction(d, r["op"], t)
    if len(base_pred) < len(d.ops):
        missing = [d.ops[i].label for i in range(len(d.ops)) if i not in base_pred]
        raise CaseError(str(out), "runs", f"no baseline DEM result for {', '.join(missing)}")
    baseline = np.full(len(d.obs), np.nan)
    for i, p in base_pred.items():
        sel = (d.obs.op == i).to_numpy()
        baseline[sel] = p[sel]
    responses = {}
    for effect in sorted({r["effect"] for r in runs} - {"baseline"}):
        fit = d.fits[effect]
        values = sorted({float(r["value"]) for r in runs if r["effect"] == effect})
        xs, ys = [fit.null_value], [baseline]
        for x in values:
            pred = np.full(len(d.obs), np.nan)
            complete = True
            for op in d.ops:
                t = tables.get((effect, op.index, x))
                if t is None:
                    complete = False
                    break
                sel = (d.obs.op == op.index).to_numpy()
                pred[sel] = dem_prediction(d, op.index, t)[sel]
            if complete:
                xs.append(x)
                ys.append(pred)
        responses[effect] = (np.array(xs), np.vstack(ys))
    return responses, tables, notes


def dem_sigma(d: Diagnosis) -> np.ndarray:
    """The error model of the resolve stage: every prediction now is DEM, so the baseline's own
    term is the DEM's structural share (an analytic baseline's model-form term drops out)."""
    obs = d.obs
    if all(op.dem is not None for op in d.ops):
        return obs.sigma.to_numpy()
    se_model = np.zeros(len(obs))
    for (zone, quantity), g in obs.groupby(["zone", "quantity"], sort=False):
        for op, gg in g.groupby("op"):
            se_model[gg.index] = unc.model_sigma(zone, quantity, unc.position_classes(zone, gg.position),
                                                 gg.observed, "DEM")
    return unc.total_sigma(obs.se_rec, 0.0, obs.floor, se_model)


def _fit_on_emulator(d: Diagnosis, effect: str, em: Emulator, mask: np.ndarray, baseline: np.ndarray,
                     sigma: np.ndarray) -> dict:
    obs = d.obs
    fit = d.fits[effect]
    lo = max(em.lo, fit.search_range[0])
    hi = min(em.hi, fit.search_range[1])
    grid = np.linspace(lo, hi, PROFILE_POINTS)
    observed = obs.observed.to_numpy()
    setup_modes = correlated_groups(obs, sigma, f"{MODE_PREFIX}setup_")  # every prediction is DEM: no model-form offsets

    def chi2_of(pred, m=mask) -> float:  # per-bin sigmas plus the set-up term's correlated modes
        return unc.correlated_chi_square((observed - pred) / sigma, setup_modes, m)

    chi2 = np.array([chi2_of(em(x)) for x in grid])
    k = int(np.argmin(chi2))
    x_hat, chi2_hat = float(grid[k]), float(chi2[k])
    chi2_null = chi2_of(baseline)
    inside = grid[chi2 <= chi2_hat + INTERVAL_DCHI2]
    interval = (float(inside.min()), float(inside.max()))
    dchi2 = max(chi2_null - chi2_hat, 0.0)
    p = float(stats.chi2.sf(dchi2, 1))
    p = 0.5 * p if EFFECTS[effect].null_on_bound(d.ops[0].case) else p
    n = int(mask.sum())
    # held out: the screening's groups, restricted to the common bins
    _, groups = _heldout_groups(obs)
    before, after = [], []
    for g in groups:
        g = g[mask[g]]
        train = mask.copy()
        train[g] = False
        if g.size == 0 or not train.any():
            continue
        ct = [chi2_of(em(x), train) for x in grid]
        xb = float(grid[int(np.argmin(ct))])
        before.append(((observed - baseline) / sigma)[g])
        after.append(((observed - em(xb)) / sigma)[g])
    ho_b = _rmse(np.concatenate(before)) if before else math.nan
    ho_a = _rmse(np.concatenate(after)) if after else math.nan
    prior = prior_for(EFFECTS[effect], d.ops[0].case)
    ev = log_evidence(list(zip(grid.tolist(), chi2.tolist())), prior, (lo, hi))
    plo, phi = fit.physical_range
    at_edge = (x_hat - lo < EDGE_SHARE * (hi - lo)) or (hi - x_hat < EDGE_SHARE * (hi - lo))
    why = []
    if not p < ALPHA / max(len(d.fits), 1):
        why.append(f"no significant improvement on DEM (p = {p:.3g})")
    if not -dchi2 + math.log(n) <= EVIDENCE_DBIC:
        why.append(f"BIC not lowered enough on DEM (delta BIC {-dchi2 + math.log(n):+.1f})")
    if not ho_a < ho_b:
        why.append("does not predict held-out bins better on DEM")
    if at_edge:
        why.append("the DEM fit runs to the edge of the values run (resolve wider)")
    case0 = d.ops[0].case
    spec = EFFECTS[effect]
    return {
        "effect": effect, "emulator": em.kind, "values_run": em.x.tolist(), "range": [lo, hi],
        "value": x_hat, "interval": list(interval), "chi2": chi2_hat, "chi2_baseline": chi2_null,
        "delta_chi2": dchi2, "p_value": p, "delta_bic": -dchi2 + math.log(n), "bins": n,
        "heldout_rmse_before": ho_b, "heldout_rmse_after": ho_a, "log_evidence": ev.log_evidence,
        "in_range": bool(plo - 1e-9 <= x_hat <= phi + 1e-9), "at_edge": at_edge,
        "accepted": not why, "rejected_because": why, "meaning": spec.meaning(case0, x_hat),
        "shown_value": spec.shown(case0, x_hat), "shown_name": spec.display_name or f"{spec.parameter} [{spec.unit}]",
        "shown_interval": sorted(spec.shown(case0, v) for v in interval),
        "screening_value": fit.value, "profile": [[float(x), float(c)] for x, c in zip(grid[::10], chi2[::10])],
        "_prediction": em(x_hat),
    }


def _dem_separation(d: Diagnosis, group: list[str], fitted: dict, responses: dict, tables: dict) -> dict:
    """Where the rivals' emulated DEM responses at their fitted values differ most (error floors)."""
    scores = {}
    for op in d.ops:
        zones = [("hood", "speed"), ("spoon", "speed"), ("trajectory", "z_lower"), ("trajectory", "z_upper")]
        for zone, quantity in zones:
            base = tables.get(("baseline", op.index, None))
            if base is None:
                continue
            if zone in ("hood", "spoon"):
                t = base.tables.get(zone)
                if t is None:
                    continue
                pos = np.asarray(t.theta_deg, dtype=float)[t.valid]
            else:
                if base.envelope is None:
                    continue
                pos = np.asarray(base.envelope.x_m, dtype=float)
                pos = pos[(pos > 0.0) & (pos <= 1.0)]
            if pos.size == 0:
                continue
            preds = []
            for effect in group:
                xs = sorted(v for (e, i, v) in tables if e == effect and i == op.index and v is not None)
                if not xs:
                    break
                y = [dem_values(base, zone, quantity, pos)[0]]
                x = [d.fits[effect].null_value]
                for v in xs:
                    y.append(dem_values(tables[(effect, op.index, v)], zone, quantity, pos)[0])
                    x.append(v)
                em = Emulator(np.array(x), np.vstack(y))
                preds.append(em(fitted[effect]))
            if len(preds) != len(group):
                continue
            floor = unc.speed_floor(np.nanmean(preds[0])) if quantity == "speed" else unc.ENVELOPE_FLOOR_M
            diffs = [np.nanmax(np.abs(p - q)) for i, p in enumerate(preds) for q in preds[i + 1:]]
            if diffs and all(np.isfinite(diffs)):
                recorded = bool(((d.obs.op == op.index) & (d.obs.zone == zone)).any())
                label = f"{zone}{'' if zone != 'trajectory' else ' ' + quantity.replace('z_', '') + ' limit'} at {op.label}"
                scores[label + ("" if recorded else " (not recorded yet)")] = float(min(diffs) / float(np.mean(floor)))
    if not scores:
        return {}
    best = max(scores, key=scores.get)
    return {"measurement": best, "separation_in_floors": scores[best], "all": scores, "from": "DEM responses"}


def collect_resolve(d: Diagnosis, out: Path) -> dict:
    """Read the resolve runs, emulate, refit, test and decide (see the module docstring)."""
    plan = _read_plan(out)
    responses, tables, notes = _responses(d, out, plan)
    emulators = {e: Emulator(x, y) for e, (x, y) in responses.items() if x.size >= 2}
    for e, (x, _) in responses.items():
        if x.size < 2:
            notes.append(f"{e}: fewer than two DEM values completed; not resolved")
    if not emulators:
        raise CaseError(str(out), "runs", "no candidate has two DEM values to interpolate (are the runs finished?)")
    baseline = responses[next(iter(emulators))][1][0]
    mask = np.isfinite(baseline)
    for em in emulators.values():
        mask &= em.covered
    if not mask.any():
        raise CaseError(str(out), "runs", "the DEM runs share no bin with the recordings")
    left_out = int(np.isfinite(d.obs.observed).sum() - mask.sum())
    if left_out:
        notes.append(f"{left_out} bin(s) not reached by every DEM run are left out of the resolve stage")
    sigma = dem_sigma(d)
    fits = {e: _fit_on_emulator(d, e, em, mask, baseline, sigma) for e, em in emulators.items()}
    chi2_null = unc.correlated_chi_square((d.obs.observed.to_numpy() - baseline) / sigma,
                                          correlated_groups(d.obs, sigma, f"{MODE_PREFIX}setup_"), mask)
    probabilities = posterior_probabilities({e: f["log_evidence"] for e, f in fits.items()}, chi2_null)
    for e, f in fits.items():
        f["probability"] = probabilities[e]
    significant = d.significant
    ruling = decide(significant, [Candidate(e, f["chi2"], f["probability"], f["accepted"]) for e, f in fits.items()],
                    probabilities["none"])
    separating = {}
    if ruling.groups:
        separating = _dem_separation(d, ruling.groups[0], {e: fits[e]["value"] for e in ruling.groups[0]},
                                     responses, tables)
    chosen = fits.get(ruling.verdict)
    prediction = None
    if chosen is not None:
        prediction = np.where(mask, chosen["_prediction"], np.nan)
    for f in fits.values():
        f.pop("_prediction")
    edge = []
    for e, f in fits.items():
        x = edge_extension(f["values_run"], f["value"], tuple(f["range"]), d.fits[e].search_range)
        if x is not None:
            edge.append({"effect": e, "value": x, "fit": f["value"]})
    rounds = max((int(w.get("round", 1)) for w in plan.get("extended") or []), default=0)
    if edge and rounds >= EXTEND_ROUNDS:
        notes += [f"{w['effect']}: the DEM fit still stops at its emulator's edge ({w['fit']:.4g}) after "
                  f"{rounds} extension round(s); not extended again (cap: {EXTEND_ROUNDS})" for w in edge]
        edge = []
    return {
        "verdict": ruling.verdict, "verdict_reason": ruling.reason, "screening_verdict": d.verdict,
        "indistinguishable": ruling.groups, "separating_measurement": separating,
        "probabilities": probabilities, "candidates": list(fits.values()), "bins": int(mask.sum()),
        "chi2_baseline": chi2_null, "notes": notes, "folder": str(out), "edge_extension": edge,
        "extended": plan.get("extended", []),
        "_prediction": prediction,
    }


def summary_lines(r: dict) -> list[str]:
    """The resolve stage in words (appended to the screening's summary)."""
    if not r.get("candidates"):
        return [f"Resolve with DEM: {r.get('note', 'nothing to resolve')}; verdict stays {r['verdict']}."]
    lines = [f"Resolved with DEM ({r['bins']} bins, {len(r['candidates'])} candidate(s)): verdict {r['verdict']} "
             f"(screening: {r['screening_verdict']}); {r['verdict_reason']}."]
    for c in r["candidates"]:
        lo, hi = c["shown_interval"]
        lines.append(f"  DEM {c['effect'].replace('_', ' ')}: {c['meaning']} ({c['emulator']} emulator through "
                     f"{len(c['values_run'])} runs; 95 % of the {c['shown_name']} {lo:.4g}-{hi:.4g}; chi2 {c['chi2_baseline']:.1f} -> {c['chi2']:.1f}, "
                     f"delta BIC {c['delta_bic']:+.1f}, held-out {c['heldout_rmse_before']:.2f} -> {c['heldout_rmse_after']:.2f}, "
                     f"posterior {c['probability']:.2g}{'' if c['accepted'] else '; ' + '; '.join(c['rejected_because'])})")
    for w in r.get("extended") or []:
        lines.append(f"  {w['effect'].replace('_', ' ')}: its DEM fit stopped at the emulator's edge ({w['fit']:.4g}); "
                     f"one more DEM value run at {w['value']:.4g} and the stage refitted.")
    for w in r.get("edge_extension") or []:
        lines.append(f"  {w['effect'].replace('_', ' ')}: its DEM fit stops at the emulator's edge ({w['fit']:.4g}); "
                     f"one more DEM value at {w['value']:.4g} would extend it (not run: chute diagnose --resolve "
                     f"without --collect runs it).")
    if r.get("separating_measurement"):
        s = r["separating_measurement"]
        lines.append(f"  A measurement that would separate them (from the DEM responses): {s['measurement']} "
                     f"(they differ by {s['separation_in_floors']:.1f} error floors).")
    return lines


def apply_resolve(d: Diagnosis, r: dict) -> None:
    """Make the DEM stage's verdict the diagnosis's; the screening's stays beside it."""
    r = dict(r)
    r.pop("_prediction", None)
    r["screening_indistinguishable"] = d.indistinguishable
    r["screening_separating_measurement"] = d.separating
    d.resolve = r
    if not r.get("candidates"):  # nothing was run: the screening's verdict stands as it is
        d.summary_lines = d.summary_lines + summary_lines(r)
        return
    d.verdict = r["verdict"]
    d.verdict_reason = r.get("verdict_reason", d.verdict_reason)
    d.indistinguishable = r.get("indistinguishable", [])
    if r.get("separating_measurement"):
        d.separating = r["separating_measurement"]
    d.summary_lines = d.summary_lines + summary_lines(r)


def resolved_value(d: Diagnosis) -> Optional[float]:
    """The chosen effect's value from the DEM stage (None without one)."""
    if not d.resolve:
        return None
    for c in d.resolve.get("candidates", []):
        if c["effect"] == d.verdict:
            return float(c["value"])
    return None
