"""``chute design --verify-dem``: the designed transfer in DEM at the envelope's corners.

Each corner (lowest and highest belt speed with lowest and highest feed rate) is run in
LIGGGHTS through the same path as ``chute dem run`` and reduced to the same tables; the
rules DEM's tables can show are read from them beside Roberts' values:

* ``exit_vs_belt_speed``: the liner layer's speed in the spoon's last populated bin, along
  the receiving belt's direction, against the belt speed, with a 95 % interval from the
  batch means of that bin over the steady window (:func:`batch_mean_interval`: frames show
  the same particles again, so the samples are not independent; the batches are);
* ``spoon_stall``: the stream reaches the spoon's exit (its last bin populated, at a speed);
* containment: the share of the inserted mass that left the model outside the receiving
  belt's sink (``lost_kg`` of the mass balance), at most 2 %;
* Roberts against DEM: the spoon's exit speed of both, the difference against DEM's interval.

Coarse-graining (docs/coarse-graining.md): the largest k of those validated there (1.5, 2)
that keeps the feed belt's burden at least ``MIN_PARCELS_DEEP`` parcels deep; below that
the run is full size.  The spoon itself was not part of that validation: a DEM verdict at
k > 1 says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pandas as pd
from scipy import stats
from scipy.optimize import minimize_scalar

from chutecli.design.layout import OperatingPoint, case_at
from chutecli.design.search import DesignResult
from chutecli.predict.trajectory import burden
from chutecli.predict.transfer import predict_flow

#: Coarse-graining factors validated in docs/coarse-graining.md (hood and trajectory tables).
VALIDATED_K = (2.0, 1.5)
#: A coarse-grained burden must be this many parcels high on the feed belt: at 2 m/s and 5 t/h
#: the rig's burden is 2.9 pellets high (13 mm; its DEM stream's centres span 7.7 mm), and there
#: k = 1.5 (1.9 parcels) held while k = 2 (1.4 parcels) did not (docs/coarse-graining.md).
MIN_PARCELS_DEEP = 1.5
#: Largest share of the inserted mass that may leave the model outside the receiving belt's sink
#: (particles bouncing out of the chute or missing the spoon).
MAX_SPILLED_SHARE = 0.02


def corners(points: list[OperatingPoint]) -> list[OperatingPoint]:
    """The envelope's corners: lowest and highest belt speed with lowest and highest feed rate."""
    speeds = sorted({p.belt_speed_mps for p in points})
    rates = sorted({p.feed_rate_tph for p in points})
    keep = {(v, q) for v in (speeds[0], speeds[-1]) for q in (rates[0], rates[-1])}
    return [p for p in points if (p.belt_speed_mps, p.feed_rate_tph) in keep]


def coarse_graining_factor(case) -> float:
    """The largest validated k that keeps the burden MIN_PARCELS_DEEP parcels deep (1: full size).

    A brief that sets the simulated size itself (``dem.particle_diameter_m``, a smoke run's, or
    ``dem.coarse_graining``) keeps it.
    """
    if case.dem.particle_diameter_m is not None or case.dem.coarse_graining != 1.0:
        return float(case.dem.coarse_graining)
    depth = burden(case).height_m / case.material.mean_diameter_m
    return next((k for k in VALIDATED_K if depth / k >= MIN_PARCELS_DEEP), 1.0)


#: Contiguous time batches the steady window is cut into for the standard error of a DEM bin's
#: mean speed.  A batch must be longer than the time one particle is seen in the bin (a 5 deg
#: exit bin on a 0.2-0.8 m spoon at ~3 m/s: 6-23 ms, one or two dumps at 0.02 s); ten batches
#: of a 1 s window are 0.1 s each, and ten keep Student's t(9) at 2.26 against the normal 1.96.
EXIT_BATCHES = 10
#: Fewest non-empty batches a standard error is formed from; fewer: no interval (infinite).
MIN_BATCHES = 3


@dataclass(frozen=True)
class BatchMean:
    """A mean over correlated samples with its batch-means uncertainty.

    ``standard_error`` is that of the mean, from the scatter of the batches' means;
    ``half_interval`` the 95 % half-width (Student's t with batches - 1 degrees of freedom);
    ``effective_samples`` the number of independent samples that would give the same standard
    error, sample variance / standard error squared (at most ``samples`` when the samples are
    positively correlated; more when the batches scatter less than independent samples would).
    """

    mean: float
    standard_error: float
    half_interval: float
    samples: int
    batches: int
    effective_samples: float


def batch_mean_interval(t_s, values, n_batches: int = EXIT_BATCHES) -> BatchMean:
    """Mean of ``values`` and its 95 % interval from batch means over time.

    The samples' frames (their distinct times ``t_s`` [s]) are cut into ``n_batches`` contiguous
    runs of equal count; each batch's samples are summed.  With batch sums :math:`S_b` and counts
    :math:`n_b` over :math:`B` non-empty batches and :math:`N = \\sum n_b` samples, the mean is
    :math:`\\bar v = \\sum S_b / N` and its variance the ratio estimator's

    .. math:: \\mathrm{se}^2 = \\frac{B}{B - 1} \\sum_b \\frac{(S_b - \\bar v\\, n_b)^2}{N^2},

    which for equal counts is the batch means' variance over B.  Samples of the same particle in
    consecutive frames fall into one batch (or two neighbouring ones), so the batches are close to
    independent where the samples are not.

    Parameters
    ----------
    t_s : time of each sample [s] (its frame)
    values : the samples (e.g. speeds [m/s])
    n_batches : batches wanted; at most one per distinct frame

    Returns
    -------
    BatchMean : the mean, its standard error and 95 % half-interval (infinite with fewer than
        :data:`MIN_BATCHES` non-empty batches), the sample count, batches and effective samples.

    Examples
    --------
    Four frames, each a repeat of the same two particles: two independent values, not eight.

    >>> b = batch_mean_interval([0, 0, 1, 1, 2, 2, 3, 3], [1, 3, 1, 3, 1, 3, 1, 3], n_batches=4)
    >>> b.mean, b.standard_error
    (2.0, 0.0)
    """
    t = np.asarray(t_s, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    keep = np.isfinite(t) & np.isfinite(v)
    t, v = t[keep], v[keep]
    if not v.size:
        return BatchMean(math.nan, math.inf, math.inf, 0, 0, 0.0)
    frames, frame_of = np.unique(t, return_inverse=True)
    nb = max(1, min(int(n_batches), frames.size))
    batch = frame_of * nb // frames.size
    n_b = np.bincount(batch, minlength=nb).astype(float)
    s_b = np.bincount(batch, v, minlength=nb)
    full = n_b > 0
    n_b, s_b = n_b[full], s_b[full]
    b, n = int(n_b.size), float(n_b.sum())
    mean = float(s_b.sum() / n)
    if b < MIN_BATCHES:
        return BatchMean(mean, math.inf, math.inf, int(n), b, 0.0)
    se = math.sqrt(b / (b - 1) * float(np.sum((s_b - mean * n_b) ** 2)) / n ** 2)
    var = float(np.var(v, ddof=1)) if v.size > 1 else 0.0
    n_eff = var / se ** 2 if se > 0 else math.inf
    return BatchMean(mean, se, float(stats.t.ppf(0.975, b - 1)) * se, int(n), b, n_eff)


def exit_bin_samples(table, samples: Optional[pd.DataFrame]) -> Optional[pd.DataFrame]:
    """The liner-layer samples (``id``, ``t_s``, ``theta_deg``, ``speed_mps``) of ``table``'s last
    populated bin (the bins of :class:`chutecli.analysis.binning.SpeedBins`, 5 deg wide)."""
    from chutecli.analysis.binning import BIN_WIDTH_DEG, bin_index

    if table is None or samples is None or samples.empty:
        return None
    ok = np.flatnonzero(table.valid & (table.n > 0))
    if not ok.size:
        return None
    last = round(float(table.theta_deg[ok[-1]]) / BIN_WIDTH_DEG)
    return samples[bin_index(samples["theta_deg"].to_numpy(float)) == last]


def _spoon_exit(tables, samples: Optional[pd.DataFrame] = None) -> tuple[float, float, float, float, Optional[BatchMean]]:
    """θ [deg], mean speed [m/s], its 95 % half-interval [m/s] and samples of the spoon's last populated bin,
    and the batch means behind the interval.

    With the bin's samples (``samples``: the spoon's liner-layer samples of the steady window) the
    interval is the batch means' (:func:`batch_mean_interval`); without them (a table alone) it is
    1.96 × the bin's standard deviation over √n, which treats every frame's sample as independent.
    """
    t = tables.tables.get("spoon")
    if t is None:
        return math.nan, math.nan, math.nan, 0.0, None
    ok = np.flatnonzero(t.valid & (t.n > 0))
    if not ok.size:
        return math.nan, math.nan, math.nan, 0.0, None
    i = ok[-1]
    n = float(t.n[i])
    rows = exit_bin_samples(t, samples)
    if rows is not None and len(rows):
        b = batch_mean_interval(rows["t_s"], rows["speed_mps"])
        return float(t.theta_deg[i]), float(t.v_avg_mps[i]), b.half_interval, n, b
    half = 1.96 * float(t.v_std_mps[i]) / math.sqrt(n) if n > 1 else math.inf
    return float(t.theta_deg[i]), float(t.v_avg_mps[i]), half, n, None


def verify_with_dem(result: DesignResult, folder: Path, run: Callable, read: Callable,
                    say: Callable[[str], None] = lambda s: None) -> pd.DataFrame:
    """Run every corner with ``run(case, directory)`` and read its tables with ``read(directory)``.

    ``run`` returns the spoon's liner-layer samples of the steady window (``id``, ``t_s``,
    ``theta_deg``, ``speed_mps``; ``DemResult.layer_samples["spoon"]``) or None; with them the
    exit speed's interval is the batch means' (:func:`batch_mean_interval`).

    Returns one row per corner: k, Roberts' and DEM's spoon exit speed, the belt-speed rule in DEM
    with its interval, the delivery share, and whether DEM agrees with Roberts within DEM's interval.
    """
    designed = result.case
    band = designed.design.rules.belt_speed_band
    flows = dict(zip([(p.belt_speed_mps, p.feed_rate_tph) for p in result.chosen.points], result.chosen.flows))
    rows = []
    for p in corners(result.chosen.points):
        base = case_at(designed, p)
        k = coarse_graining_factor(base)
        case = base.model_copy(update={"dem": base.dem.model_copy(update={"coarse_graining": k})})
        directory = folder / "dem" / f"v{p.belt_speed_mps:g}_q{p.feed_rate_tph:g}".replace(".", "p")
        say(f"DEM at {p.label} (k = {k:g}) in {directory.name} ...")
        samples = run(case, directory)
        tables = read(directory)
        theta, v_dem, half, n, batches = _spoon_exit(tables, samples)
        flow = flows[(p.belt_speed_mps, p.feed_rate_tph)]
        v_rob = float(flow.spoon.at(np.array([theta]))[0][0]) if flow is not None and math.isfinite(theta) else math.nan
        incl = math.radians(designed.receiving_conveyor.inclination_deg)
        along = lambda v: v * math.cos(math.radians(theta - 90.0) + incl) if math.isfinite(theta) else math.nan  # noqa: E731
        vb = p.receiving_speed_mps
        mb = tables.summary.get("mass_balance") or {}
        inserted = float(mb.get("inserted_kg") or 0.0)
        spilled = float(mb.get("lost_kg") or 0.0) / inserted if inserted > 0 else math.nan
        ratio = along(v_dem) / vb if vb > 0 else math.nan
        rows.append({
            "belt_speed_mps": p.belt_speed_mps, "feed_rate_tph": p.feed_rate_tph,
            "receiving_speed_mps": p.receiving_speed_mps, "coarse_graining": k,
            "spoon_exit_theta_deg": theta, "samples": n,
            "roberts_exit_mps": v_rob, "dem_exit_mps": v_dem, "dem_exit_half_interval_mps": half,
            "dem_exit_interval": "batch means" if batches is not None else "1.96 sd/sqrt(n)",
            "dem_exit_batches": batches.batches if batches is not None else math.nan,
            "dem_exit_effective_samples": batches.effective_samples if batches is not None else math.nan,
            "dem_agrees_with_roberts": bool(abs(v_dem - v_rob) <= half) if math.isfinite(v_rob) else False,
            "dem_along_belt_over_belt_speed": ratio,
            "dem_exit_vs_belt_speed_ok": bool(abs(ratio - 1) + along(half) / vb <= band) if math.isfinite(ratio) else False,
            "spilled_share": spilled,
            "dem_no_stall": bool(math.isfinite(v_dem) and v_dem > 0),
            "dem_contained": bool(spilled <= MAX_SPILLED_SHARE),
        })
    return pd.DataFrame(rows)


#: Range a constant equivalent friction is fitted in when DEM revises the design (ChuteFlow's bounds).
FITTED_FRICTION_RANGE = (0.01, 1.5)


@dataclass(frozen=True)
class Revision:
    """Why and how the design is revised once after DEM: the corners that disagreed, and the model fix.

    The fix is a constant equivalent friction ``chute_flow.equivalent_friction`` (instead of Roberts'
    eq. 1 along the flow) fitted so that Roberts' spoon exit speed at the disagreeing corners matches
    DEM's there (least squares): the DEM/analytic offset measured at those corners, carried into the
    model the search runs on.
    """

    corners: list[str]
    offsets_mps: list[float]  # DEM minus Roberts at each disagreeing corner
    half_intervals_mps: list[float]
    equivalent_friction: float
    roberts_after_mps: list[float]  # Roberts with the fitted friction at those corners

    def describe(self) -> str:
        parts = [f"{c}: DEM - Roberts = {o:+.2f} m/s, beyond DEM's ±{h:.2f}" for c, o, h in
                 zip(self.corners, self.offsets_mps, self.half_intervals_mps)]
        return (f"revised once: {'; '.join(parts)}; Roberts' model refitted with a constant equivalent friction "
                f"{self.equivalent_friction:.3f} (its spoon exit then {', '.join(f'{v:.2f}' for v in self.roberts_after_mps)}"
                f" m/s) and the design searched again")


def disagreeing(table: pd.DataFrame) -> pd.DataFrame:
    """The corners where DEM's spoon exit speed and Roberts' differ by more than DEM's 95 % interval."""
    finite = np.isfinite(table["dem_exit_mps"]) & np.isfinite(table["roberts_exit_mps"])
    beyond = (table["dem_exit_mps"] - table["roberts_exit_mps"]).abs() > table["dem_exit_half_interval_mps"]
    return table[finite & beyond]


def roberts_exit_mps(designed, point: OperatingPoint, theta_deg: float, friction: Optional[float]) -> float:
    """Roberts' stream speed on the designed spoon at ``theta_deg`` [m/s], with a constant equivalent
    friction (None: eq. 1 along the flow, as designed)."""
    case = case_at(designed, point)
    case = case.model_copy(update={"chute_flow": case.chute_flow.model_copy(update={"equivalent_friction": friction})})
    flow = predict_flow(case)
    return float(flow.spoon.at(np.array([theta_deg]))[0][0])


def fit_equivalent_friction(designed, rows: pd.DataFrame) -> tuple[float, list[float]]:
    """The constant equivalent friction that makes Roberts' spoon exit speed match DEM's at ``rows``
    (least squares over them, bounded by :data:`FITTED_FRICTION_RANGE`), and Roberts' speeds with it."""
    points = [OperatingPoint(r.belt_speed_mps, r.feed_rate_tph, r.receiving_speed_mps) for r in rows.itertuples()]

    def misfit(mu: float) -> float:
        return sum((roberts_exit_mps(designed, p, r.spoon_exit_theta_deg, mu) - r.dem_exit_mps) ** 2
                   for p, r in zip(points, rows.itertuples()))

    best = minimize_scalar(misfit, bounds=FITTED_FRICTION_RANGE, method="bounded", options={"xatol": 1e-4})
    mu = float(best.x)
    return mu, [roberts_exit_mps(designed, p, r.spoon_exit_theta_deg, mu) for p, r in zip(points, rows.itertuples())]


def revision(designed, table: pd.DataFrame) -> Optional[Revision]:
    """What DEM asks of the design, or None when DEM agrees with Roberts at every corner within its interval."""
    rows = disagreeing(table)
    if rows.empty:
        return None
    mu, after = fit_equivalent_friction(designed, rows)
    return Revision([f"{r.belt_speed_mps:g} m/s, {r.feed_rate_tph:g} t/h" for r in rows.itertuples()],
                    list(rows["dem_exit_mps"] - rows["roberts_exit_mps"]), list(rows["dem_exit_half_interval_mps"]),
                    mu, after)


def revised_brief(brief, rev: Revision):
    """The brief the design is searched again on: Roberts with DEM's fitted friction."""
    out = brief.model_copy(update={"chute_flow": brief.chute_flow.model_copy(
        update={"equivalent_friction": rev.equivalent_friction})})
    out._source = brief.source
    return out
