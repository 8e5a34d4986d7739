"""The paper's calibration procedure, generalised (section 2.1 of Hastie, Grima & Wypych 2008).

1. Run the bench test at bracketing values of one parameter (the paper: restraint 0 %
   and 100 %).
2. For each measured quantity, find the parameter value at which the simulated
   quantity equals the measured one: linear interpolation between two runs (the
   paper's way), a least-squares line or parabola through more.
3. Combine them into one value, each quantity weighted by the inverse square of the
   parameter uncertainty it implies (its measurement uncertainty over its sensitivity
   d(quantity)/d(parameter)).  A quantity that changes by less than its measurement
   uncertainty over the whole bracket cannot determine the parameter: it is reported
   and left out.
4. Run the test once more at the combined value (the confirming run) and report the
   error of each quantity against the measurement, and their average (the paper:
   8.5 % for the slump, 5.2 % for the hopper).
5. Write the calibrated case next to the results; the input case is never touched.

Beyond the paper (issue 14): each bracketing value is run with several seeds
(:func:`replicate_seed`), so the run-to-run spread of every quantity is measured and
enters its uncertainty; the bracket is refined where the answer lies (the midpoint of
the segment holding the current estimate, or of the steepest segment while nothing
determines it) after an identifiability check on the runs so far
(:func:`resolvable_change`): refining stops once a segment is narrower than the
smallest parameter change the quantities can resolve there, and nothing more is run
when no quantity can tell the bracket's values apart.  With more than two values the
response is the straight line between the replicate means of neighbouring values
(``local``).

The maths (:func:`fit_response`, :func:`solve_parameter`, :func:`combine_estimates`)
are pure functions; :func:`calibrate` runs the engine.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Literal, Optional, Sequence

import numpy as np
import pandas as pd

from chutecli.calibrate.bench import TESTS, render_bench_deck, run_bench
from chutecli.calibrate.measure import QUANTITIES, BenchMeasurement, measure_run, write_measurement
from chutecli.calibrate.measured import MeasuredSet
from chutecli.calibrate.parallel import Cancel, run_parallel
from chutecli.dem.engine import EngineProfile
from chutecli.dem.manifest import read_manifest
from chutecli.errors import CaseError, ChuteError, OutputExistsError, RunError
from chutecli.spec.model import FRICTION_RANGE, Case
from chutecli.spec.overrides import with_overrides, write_case

FitKind = Literal["auto", "linear", "quadratic", "local"]

#: Parameters a calibration may vary, with their valid range.
PARAMETERS = {
    "material.rolling_friction": (0.0, 1.0),
    "material.restraint": (0.0, 1.0),
    "material.particle_friction": FRICTION_RANGE,
    "material.restitution": (1e-6, 1.0),
}
#: What ``chute calibrate`` varies unless told otherwise: the engine's rolling coefficient.
DEFAULT_PARAMETER = "material.rolling_friction"
_WALL = re.compile(r"^liners\.([^.]+)\.wall_friction$")
#: Bracketing values used when none are given, per parameter.  Rolling friction: 0 (free
#: rolling) to 0.5 (well past the sliding friction of plastics on plastics, where spheres
#: hardly roll); the refinement adds midpoints where the answer lies.
DEFAULT_VALUES = {"material.restraint": (0.0, 1.0), "material.rolling_friction": (0.0, 0.25, 0.5)}
#: Replicate i runs with the case's dem.seed + i x this (a prime: the streams of LIGGGHTS'
#: generator from seeds this far apart are unrelated).
SEED_STRIDE = 1_000_003
#: The seeds LIGGGHTS takes (dem.seed's bounds in the case model).
_SEED_LO, _SEED_HI = 10_001, 2**31 - 1001
#: Two-sided confidence of the stated interval.
CONFIDENCE = 0.95
#: Decimals of the calibrated value written to the case (far below any uncertainty).
DECIMALS = 3
#: A stretch of the bracket where the quantities resolve no change smaller than this share
#: of the bracket's span is called undetermined (issue 14's tolerance: a tenth of the span).
RESOLUTION_SHARE = 0.1


class CalibrationError(ChuteError):
    """The calibration ran, but its measurements cannot determine the parameter over the
    bracket: each measured quantity changes by less than its uncertainty, or the fit never
    reaches the measured value.

    Exit status 2, bad input: the runs are sound; the remedy is in what the user gave
    (a wider bracket, another test or parameter, a more precise measurement).  The results
    are kept all the same (they show why).
    """

    exit_code = 2


class CalibrationRunError(CalibrationError):
    """The calibration ran, but a run did not measure a quantity it needed (the hopper did
    not discharge within the run, no heap formed): exit status 3, a run failure, as the
    remedy is in the runs (longer, or another bracket)."""

    exit_code = 3


# --------------------------------------------------------------------------- maths
@dataclass(frozen=True)
class Fit:
    """A response q(p) through the simulated points: a polynomial (highest power first)."""

    kind: str  # "interpolation", "linear" or "quadratic"
    coefficients: tuple[float, ...]
    parameters: tuple[float, ...]
    values: tuple[float, ...]

    def __call__(self, p):
        return np.polyval(self.coefficients, p)

    def slope(self, p: float) -> float:
        """dq/dp at ``p``."""
        return float(np.polyval(np.polyder(self.coefficients), p)) if len(self.coefficients) > 1 else 0.0

    @property
    def bracket(self) -> tuple[float, float]:
        return min(self.parameters), max(self.parameters)

    @property
    def residual_rms(self) -> float:
        r = np.asarray(self.values) - self(np.asarray(self.parameters))
        return float(np.sqrt(np.mean(r**2)))

    def change_over_bracket(self) -> float:
        """Largest minus smallest q(p) over the bracket (at its ends, or the parabola's vertex)."""
        lo, hi = self.bracket
        p = [lo, hi]
        if len(self.coefficients) == 3 and self.coefficients[0] != 0:
            v = -self.coefficients[1] / (2 * self.coefficients[0])
            if lo < v < hi:
                p.append(v)
        q = self(np.asarray(p))
        return float(np.max(q) - np.min(q))


@dataclass(frozen=True)
class LocalFit:
    """A response q(p) as straight lines between neighbouring simulated points (sorted by p)."""

    parameters: tuple[float, ...]
    values: tuple[float, ...]
    kind: str = "local"

    @property
    def coefficients(self) -> tuple[float, ...]:  # no polynomial: the points are the fit
        return ()

    def __call__(self, p):
        return np.interp(p, self.parameters, self.values)

    def _segment(self, p: float) -> int:
        i = int(np.searchsorted(self.parameters, p, side="right")) - 1
        return min(max(i, 0), len(self.parameters) - 2)

    def slope(self, p: float) -> float:
        """dq/dp of the segment holding ``p`` (the end segments beyond the bracket)."""
        i = self._segment(p)
        (p0, p1), (q0, q1) = self.parameters[i:i + 2], self.values[i:i + 2]
        return (q1 - q0) / (p1 - p0)

    @property
    def bracket(self) -> tuple[float, float]:
        return self.parameters[0], self.parameters[-1]

    @property
    def residual_rms(self) -> float:
        return 0.0

    def change_over_bracket(self) -> float:
        return float(np.ptp(self.values))

    def crossings(self, target: float) -> list[float]:
        """Every parameter inside the bracket where the lines reach ``target``."""
        out: list[float] = []
        p, q = np.asarray(self.parameters), np.asarray(self.values)
        for i in range(p.size - 1):
            lo, hi = sorted((q[i], q[i + 1]))
            if lo <= target <= hi and q[i + 1] != q[i]:
                x = float(p[i] + (target - q[i]) / (q[i + 1] - q[i]) * (p[i + 1] - p[i]))
                if not out or abs(x - out[-1]) > 1e-12:
                    out.append(x)
        return out


def fit_response(parameters: Sequence[float], values: Sequence[float], kind: FitKind = "auto") -> Fit:
    """The response of a measured quantity to the parameter, from the bracketing runs.

    Parameters
    ----------
    parameters : the bracketing parameter values (at least 2, distinct)
    values : the simulated quantity at each [its unit]
    kind : ``auto`` (2 runs: the straight line through them, the paper's
        interpolation; 3 or more: ``local``), ``local`` (straight lines between
        neighbouring values: the response where it is steep and where it is flat, as
        an adaptive bracket samples it), ``linear`` or ``quadratic`` (least squares, 3
        runs or more)
    """
    p = np.asarray(parameters, dtype=float)
    q = np.asarray(values, dtype=float)
    if p.shape != q.shape or p.ndim != 1:
        raise ValueError("parameters and values must be 1-D arrays of equal length")
    if p.size < 2:
        raise ValueError("a response needs at least two runs")
    if np.unique(p).size != p.size:
        raise ValueError("bracketing parameter values must be distinct")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        raise ValueError("parameters and values must be finite")
    if kind == "auto":
        kind = "interpolation" if p.size == 2 else "local"
    elif kind in ("linear", "local") and p.size == 2:
        kind = "interpolation"
    if kind == "local":
        order = np.argsort(p)
        return LocalFit(tuple(float(v) for v in p[order]), tuple(float(v) for v in q[order]))
    if kind == "quadratic" and p.size < 3:
        raise ValueError("a quadratic fit needs at least three runs")
    degree = 2 if kind == "quadratic" else 1
    coefficients = np.polyfit(p, q, degree)
    return Fit(kind, tuple(float(c) for c in coefficients), tuple(float(v) for v in p), tuple(float(v) for v in q))


def solve_parameter(fit: Fit, target: float) -> tuple[Optional[float], bool]:
    """The parameter at which the fitted response equals ``target``, and whether it lies
    inside the bracket.

    A line is inverted (extrapolated outside the bracket, flagged False); for a
    parabola the root inside the bracket is taken (the one nearer its middle if two),
    else the real root nearest the bracket.  None when the response is flat or never
    reaches the target.
    """
    lo, hi = fit.bracket
    if isinstance(fit, LocalFit):
        inside = fit.crossings(target)
        if inside:  # several: the quantity is ambiguous there (analyse_quantity says so)
            return inside[0], True
        # Not reached inside the bracket.  Beyond an end whose response runs towards the
        # target: that end segment, extended (flagged).  Beyond an extreme inside the
        # bracket (a response that peaks): no value gives it.
        nearest = int(np.argmin(np.abs(np.asarray(fit.values) - target)))
        for end, at_end in ((lo, nearest == 0), (hi, nearest == len(fit.values) - 1)):
            slope = fit.slope(end)
            if at_end and slope != 0:
                p = float(end + (target - fit(end)) / slope)
                if (p < lo) if end == lo else (p > hi):
                    return p, False
        return None, False
    c = np.asarray(fit.coefficients, dtype=float)
    # a term that changes q by less than rounding over the bracket is no term (least
    # squares through equal values leaves a slope of 1e-16, not 0)
    scale = max(1e-300, float(np.max(np.abs(fit.values))))
    width = hi - lo
    powers = np.array([width ** (c.size - 1 - i) for i in range(c.size - 1)])
    negligible = np.zeros(c.size, dtype=bool)
    negligible[:-1] = np.abs(c[:-1]) * powers <= 1e-12 * scale
    c[negligible] = 0.0
    c_target = c.copy()
    c_target[-1] -= target
    if c.size == 2:
        if c[0] == 0:
            return None, False
        p = float(-c_target[1] / c[0])
        return p, bool(lo - 1e-12 <= p <= hi + 1e-12)
    if c[0] == 0:
        return solve_parameter(Fit("linear", tuple(float(v) for v in c[1:]), fit.parameters, fit.values), target)
    roots = np.roots(c_target)
    real = [float(r.real) for r in roots if abs(r.imag) <= 1e-12 * max(1.0, abs(r.real))]
    if not real:
        return None, False
    inside = [r for r in real if lo - 1e-12 <= r <= hi + 1e-12]
    middle = 0.5 * (lo + hi)
    if inside:
        return min(inside, key=lambda r: abs(r - middle)), True
    return min(real, key=lambda r: min(abs(r - lo), abs(r - hi))), False


def combine_estimates(estimates: Sequence[float], sigmas: Sequence[float]) -> tuple[float, float]:
    """Inverse-variance weighted mean of independent estimates and its standard uncertainty.

    .. math:: \\hat p = \\frac{\\sum p_i/\\sigma_i^2}{\\sum 1/\\sigma_i^2}, \\quad
        \\sigma_{\\hat p} = \\left(\\sum 1/\\sigma_i^2\\right)^{-1/2}
    """
    p = np.asarray(estimates, dtype=float)
    s = np.asarray(sigmas, dtype=float)
    if p.size == 0 or p.shape != s.shape:
        raise ValueError("need at least one estimate, with one sigma each")
    if np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise ValueError("sigmas must be finite and > 0")
    w = 1.0 / s**2
    return float(np.sum(w * p) / np.sum(w)), float(1.0 / math.sqrt(np.sum(w)))


def combine_correlated(estimates: Sequence[float], sigmas: Sequence[float],
                       covariance: np.ndarray) -> tuple[float, float]:
    """Inverse-variance weighted mean of estimates that share errors, and its standard uncertainty.

    The weights are those of :func:`combine_estimates`; the uncertainty is that of the
    weighted mean under the estimates' full ``covariance`` (the quantities of one bench
    run share its randomness: a heap that spread wider is lower),

    .. math:: w_i = \\sigma_i^{-2} / \\textstyle\\sum_j \\sigma_j^{-2}, \\quad
        \\sigma_{\\hat p}^2 = w^T C\\, w

    which is the independent case's :math:`(\\sum \\sigma_i^{-2})^{-1}` when C is diagonal.
    """
    p, _ = combine_estimates(estimates, sigmas)
    s = np.asarray(sigmas, dtype=float)
    c = np.asarray(covariance, dtype=float)
    if c.shape != (s.size, s.size):
        raise ValueError("covariance must be n x n for n estimates")
    w = (1.0 / s**2) / np.sum(1.0 / s**2)
    return p, float(math.sqrt(max(float(w @ c @ w), 0.0)))


def consistency(estimates: Sequence[float], covariance: np.ndarray) -> tuple[float, int, float]:
    """Do estimates of one parameter agree within their covariance?

    The chi-square of the estimates about their generalised least-squares mean,

    .. math:: \\chi^2 = \\min_p (x - p\\,1)^T C^{-1} (x - p\\,1), \\quad \\nu = n - 1,

    and its p-value (the probability of a chi-square this large or larger when every
    estimate measures the same value with the stated covariance).

    Parameters
    ----------
    estimates : the parameter each quantity gives [units of the parameter]
    covariance : their n x n covariance [units squared]

    Returns
    -------
    chi2 : the chi-square [-]
    dof : its degrees of freedom, n - 1 [-]
    p_value : [-]; 1 for a single estimate
    """
    from scipy.stats import chi2 as chi2_dist

    x = np.asarray(estimates, dtype=float)
    c = np.asarray(covariance, dtype=float)
    if x.size == 0 or c.shape != (x.size, x.size):
        raise ValueError("need n estimates and their n x n covariance")
    if x.size == 1:
        return 0.0, 0, 1.0
    ci = np.linalg.pinv(c)
    one = np.ones(x.size)
    p = float(one @ ci @ x / (one @ ci @ one))
    r = x - p
    value = max(float(r @ ci @ r), 0.0)
    dof = x.size - 1
    return value, dof, float(chi2_dist.sf(value, dof))


def replicate_means(parameters: Sequence[float], values: Sequence[Optional[float]]) -> tuple[
        list[float], list[float], list[int], float, int]:
    """Group runs by parameter value: the values, their means, counts, and the pooled
    run-to-run standard deviation with its degrees of freedom.

    Runs without the quantity (None, NaN) are left out.  The pooled deviation is
    √(Σ (q - mean)² / Σ (n - 1)) over the values run more than once (0 and 0 dof when none is).
    """
    groups: dict[float, list[float]] = {}
    for p, v in zip(parameters, values):
        if v is not None and math.isfinite(v):
            groups.setdefault(float(p), []).append(float(v))
    ps = sorted(groups)
    means = [float(np.mean(groups[p])) for p in ps]
    counts = [len(groups[p]) for p in ps]
    ss = sum(float(np.sum((np.asarray(groups[p]) - m) ** 2)) for p, m in zip(ps, means))
    dof = sum(n - 1 for n in counts)
    return ps, means, counts, (math.sqrt(ss / dof) if dof else 0.0), dof


def coverage_factor(dof: int, confidence: float = CONFIDENCE) -> float:
    """Student's t for a two-sided ``confidence`` interval with ``dof`` degrees of freedom
    of the run-to-run spread (the normal 1.96 when no replicate measured it)."""
    from scipy.stats import norm, t

    q = 0.5 + confidence / 2
    return float(t.ppf(q, dof)) if dof >= 1 else float(norm.ppf(q))


@dataclass
class QuantityResult:
    """One measured quantity through the calibration."""

    quantity: str
    measured: float
    uncertainty: float
    parameters: list[float]
    simulated: list[float]
    fit: Optional[Fit] = None
    parameter: Optional[float] = None
    inside_bracket: bool = False
    sensitivity: Optional[float] = None  # dq/dp [quantity's unit per unit of parameter]
    change_over_bracket: Optional[float] = None
    determinable: bool = False
    parameter_uncertainty: Optional[float] = None
    interpolation_uncertainty: float = 0.0  # the straight line's error on a curved response [parameter's unit]
    note: str = ""
    run_spread: float = 0.0  # pooled run-to-run standard deviation of the quantity [its unit]
    spread_dof: int = 0
    n_runs: int = 0  # replicates per value (the smallest)
    total_uncertainty: Optional[float] = None  # measurement and run spread together [its unit]
    ambiguous: list[float] = field(default_factory=list)  # every crossing, when there are several

    def as_dict(self) -> dict:
        return {
            "quantity": self.quantity,
            "measured": self.measured,
            "uncertainty": self.uncertainty,
            "simulated": [{"parameter": p, "value": v} for p, v in zip(self.parameters, self.simulated)],
            "fit": None if self.fit is None else {"kind": self.fit.kind, "coefficients": list(self.fit.coefficients),
                                                  "residual_rms": self.fit.residual_rms},
            "parameter": self.parameter,
            "inside_bracket": self.inside_bracket,
            "sensitivity": self.sensitivity,
            "change_over_bracket": self.change_over_bracket,
            "determinable": self.determinable,
            "parameter_uncertainty": self.parameter_uncertainty,
            "interpolation_uncertainty": self.interpolation_uncertainty,
            "note": self.note,
            "run_spread": self.run_spread,
            "run_spread_dof": self.spread_dof,
            "replicates_per_value": self.n_runs,
            "total_uncertainty": self.total_uncertainty,
            "crossings": self.ambiguous,
        }


def consistent_regions(fit: LocalFit, target: float, sigma: float, n: int = 2001) -> list[float]:
    """The middles of the separate stretches of the bracket where the response lies within
    ``sigma`` of ``target`` (one stretch: the quantity points to one place; several: a
    response that peaks or flattens sends it to more than one, within its noise)."""
    grid = np.linspace(*fit.bracket, n)
    near = np.abs(fit(grid) - target) <= sigma
    out, start = [], None
    for i, flag in enumerate(near):
        if flag and start is None:
            start = i
        if start is not None and (not flag or i == n - 1):
            end = i if flag else i - 1
            out.append(float(0.5 * (grid[start] + grid[end])))
            start = None
    return out


def interpolation_bound(fit: LocalFit, target: float, parameter: float) -> float:
    """How far the straight line's answer may lie from a curved response's [parameter's unit].

    On a response of one curvature over neighbouring segments, the curve between two
    simulated points lies between their chord (the straight line ``local`` interpolates)
    and the neighbouring chords extended over the segment.  The parameter at which those
    extensions reach ``target`` (kept inside the segment) bounds the answer on that side;
    the largest distance from the chord's answer ``parameter`` is returned (0 with no
    neighbouring segment, or outside the bracket, where the estimate is flagged as an
    extrapolation instead).  A spread radius that falls as 1/mu_r is interpolated from
    0.0625 and 0.125 about 0.01 too high at 0.1: this is the term that says so.
    Reconstructed (a bound for convex or concave responses, not from the paper).
    """
    lo, hi = fit.bracket
    if not lo <= parameter <= hi:
        return 0.0
    ps, qs = fit.parameters, fit.values
    i = fit._segment(parameter)
    a, b = ps[i], ps[i + 1]
    out = 0.0
    for j in (i - 1, i + 1):  # the chords (j, j + 1) on either side
        if 0 <= j and j + 1 < len(ps) and qs[j + 1] != qs[j]:
            x = ps[j] + (target - qs[j]) * (ps[j + 1] - ps[j]) / (qs[j + 1] - qs[j])
            out = max(out, abs(min(max(x, a), b) - parameter))
    return out


def consistent_stretch(fit: LocalFit, target: float, sigma: float, at: float, n: int = 2001) -> tuple[float, float]:
    """The stretch of the bracket round ``at`` where the response lies within ``sigma`` of
    ``target`` [parameter's unit] (``at``, ``at`` when it is not in one)."""
    grid = np.union1d(np.linspace(*fit.bracket, n), [at])
    near = np.abs(fit(grid) - target) <= sigma * (1 + 1e-12)
    i = int(np.searchsorted(grid, at))
    if not near[i]:
        return at, at
    lo = i
    while lo > 0 and near[lo - 1]:
        lo -= 1
    hi = i
    while hi < grid.size - 1 and near[hi + 1]:
        hi += 1
    return float(grid[lo]), float(grid[hi])


def analyse_quantity(quantity: str, measured: float, uncertainty: float, parameters: Sequence[float],
                     simulated: Sequence[float], kind: FitKind = "auto") -> QuantityResult:
    """Fit, solve and judge one quantity (see the module docstring).

    ``parameters`` may repeat a value (replicates with other seeds): the response is
    fitted to the mean at each value, and the pooled run-to-run spread s enters the
    quantity's uncertainty as σ² = u² + s² (1 + 1/n) - the measured heap is one heap, as
    each simulated one is, and the mean of n is known to s/√n.
    """
    res = QuantityResult(quantity, measured, uncertainty, [float(p) for p in parameters],
                         [math.nan if v is None else float(v) for v in simulated])
    ps, means, counts, spread, dof = replicate_means(parameters, simulated)
    res.run_spread, res.spread_dof, res.n_runs = spread, dof, (min(counts) if counts else 0)
    if len(ps) < 2:
        res.note = "fewer than two runs measured this quantity"
        return res
    res.fit = fit_response(ps, means, kind)
    res.change_over_bracket = res.fit.change_over_bracket()
    res.parameter, res.inside_bracket = solve_parameter(res.fit, measured)
    lo, hi = res.fit.bracket
    at = res.parameter if res.parameter is not None else 0.5 * (lo + hi)
    res.sensitivity = res.fit.slope(min(max(at, lo), hi))
    res.total_uncertainty = math.sqrt(uncertainty**2 + spread**2 * (1 + 1 / max(1, res.n_runs)))
    crossings: list[float] = []
    if isinstance(res.fit, LocalFit):
        res.ambiguous = consistent_regions(res.fit, measured, res.total_uncertainty)
        crossings = res.fit.crossings(measured)
        if len(res.ambiguous) < 2:
            # one stretch within the noise, but the response reaches the measured value at
            # several places in it (a diameter rising from no heap, then falling slowly):
            # the steep crossing would claim a precision the plateau beside it denies
            res.ambiguous = crossings if len(crossings) > 1 else []
    res.determinable = res.change_over_bracket >= res.total_uncertainty and res.sensitivity != 0
    if not res.determinable:
        what = "its measurement uncertainty" if spread == 0 else "its measurement uncertainty and run-to-run spread"
        res.note = (f"this test cannot determine it: {quantity} changes by {res.change_over_bracket:.3g} over the bracket, "
                    f"less than {what} {res.total_uncertainty:.3g}")
        return res
    if res.ambiguous:
        res.determinable = False
        res.note = ("this test cannot determine it uniquely: the response comes within the uncertainty of the "
                    "measured value on separate stretches of the bracket, or reaches it more than once, about "
                    + ", ".join(f"{c:.3g}" for c in res.ambiguous))
        return res
    res.parameter_uncertainty = res.total_uncertainty / abs(res.sensitivity)
    if isinstance(res.fit, LocalFit) and res.inside_bracket:
        # the parameters the measurement allows within its σ: for a straight response
        # exactly p ± σ/|slope|; where the response flattens beside the crossing, wider
        lo_c, hi_c = consistent_stretch(res.fit, measured, res.total_uncertainty, res.parameter)
        res.parameter_uncertainty = max(res.parameter_uncertainty, 0.5 * (hi_c - lo_c))
    if isinstance(res.fit, LocalFit) and res.parameter is not None:
        # the true answer lies anywhere between the chord's and the bound: its RMS distance
        # from the chord's answer, for a uniform place in that stretch, is w / sqrt(3)
        res.interpolation_uncertainty = interpolation_bound(res.fit, measured, res.parameter) / math.sqrt(3)
        res.parameter_uncertainty = math.hypot(res.parameter_uncertainty, res.interpolation_uncertainty)
    if res.parameter is None:
        res.note = "the fitted response never reaches the measured value"
    elif not res.inside_bracket:
        res.note = f"the measured value lies outside the simulated range: extrapolated to {res.parameter:.3g}"
    return res


def resolvable_change(quantities: Sequence[QuantityResult], confidence: float = CONFIDENCE) -> list[dict]:
    """The identifiability check: per segment between neighbouring bracket values, the
    smallest change of the parameter the quantities resolve there.

    For each quantity with a response, its slope on the segment over its uncertainty
    (measurement and run spread) is a resolving power; the powers of independent
    quantities add in quadrature, so the smallest resolvable change at ``confidence`` is
    k / √(Σ (slope_i / σ_i)²), k the coverage factor of the spread's degrees of freedom.
    A segment where that exceeds the whole bracket cannot be resolved at all.
    """
    fits = [q for q in quantities if q.fit is not None and q.total_uncertainty]
    if not fits:
        return []
    points = sorted({p for q in fits for p in q.fit.parameters})
    dof = min(q.spread_dof for q in fits)
    k = coverage_factor(dof, confidence)
    out = []
    for a, b in zip(points[:-1], points[1:]):
        mid = 0.5 * (a + b)
        powers = {q.quantity: (q.fit(b) - q.fit(a)) / (b - a) / q.total_uncertainty for q in fits}
        total = math.sqrt(sum(v**2 for v in powers.values()))
        out.append({"from": a, "to": b, "smallest_resolvable_change": (k / total) if total > 0 else math.inf,
                    "by_quantity": {name: (k / abs(v) if v else math.inf) for name, v in powers.items()},
                    "midpoint": mid})
    return out


def unresolved_stretches(segments: Sequence[dict], span: float, share: float = RESOLUTION_SHARE) -> list[dict]:
    """The stretches of the bracket the quantities cannot resolve to ``share`` x ``span``.

    Neighbouring segments (from :func:`resolvable_change`) whose smallest resolvable
    change exceeds that target are merged; each stretch: ``from``, ``to``, the smallest
    resolvable change on its best segment (``smallest_resolvable_change``) and on each of
    its segments (``segments``: from, to, change).
    """
    target = share * span
    out: list[dict] = []
    for seg in segments:
        r = seg["smallest_resolvable_change"]
        if not r > target:
            continue
        part = [seg["from"], seg["to"], r]
        if out and out[-1]["to"] == seg["from"]:
            out[-1]["to"] = seg["to"]
            out[-1]["smallest_resolvable_change"] = min(out[-1]["smallest_resolvable_change"], r)
            out[-1]["segments"].append(part)
        else:
            out.append({"from": seg["from"], "to": seg["to"], "smallest_resolvable_change": r, "target": target,
                        "segments": [part]})
    return out


def replicate_seed(base: int, index: int) -> int:
    """The seed of replicate ``index`` (0: the case's own), inside the range LIGGGHTS takes.

    >>> replicate_seed(32452843, 0), replicate_seed(32452843, 2)
    (32452843, 34452849)
    """
    span = _SEED_HI - _SEED_LO
    return _SEED_LO + (int(base) - _SEED_LO + index * SEED_STRIDE) % span


# --------------------------------------------------------------------------- parameters
def check_parameter(case: Case, parameter: str) -> tuple[float, float]:
    """The valid range of a calibration parameter, or a CaseError naming it."""
    if parameter in PARAMETERS:
        return PARAMETERS[parameter]
    m = _WALL.match(parameter)
    if m:
        if m.group(1) not in case.liners:
            known = ", ".join(sorted(case.liners)) or "none defined"
            raise CaseError(case.source or "<case>", parameter, f"unknown liner {m.group(1)!r} (liners: {known})")
        return FRICTION_RANGE
    raise CaseError(case.source or "<case>", parameter,
                    "cannot be calibrated (expected material.rolling_friction, material.restraint, material.particle_friction, "
                    "material.restitution or liners.<name>.wall_friction)")


def bracket_values(case: Case, parameter: str, values: Optional[Sequence[float]]) -> list[float]:
    """The bracketing values, sorted; the default bracket for restraint is 0, 1."""
    lo, hi = check_parameter(case, parameter)
    if not values:
        if parameter not in DEFAULT_VALUES:
            raise CaseError(case.source or "<case>", parameter, "give the bracketing values with --values V1,V2[,...]")
        values = DEFAULT_VALUES[parameter]
    vals = sorted(float(v) for v in values)
    if len(vals) < 2 or len(set(vals)) != len(vals):
        raise CaseError(case.source or "<case>", parameter, f"expected at least two distinct bracketing values, got {values}")
    for v in vals:
        if not lo <= v <= hi:
            raise CaseError(case.source or "<case>", parameter, f"expected values in {lo:g}..{hi:g}, got {v:g}")
    return vals


def _slug(parameter: str, value: float) -> str:
    short = parameter.split(".")[-1] if not _WALL.match(parameter) else f"{_WALL.match(parameter).group(1)}_wall_friction"
    return f"{short}_{value:g}"


# --------------------------------------------------------------------------- the procedure
RunKey = tuple[float, int]  # (parameter value, replicate index)


@dataclass
class CalibrationResult:
    test: str
    case: Case
    parameter: str
    values: list[float]
    measured: MeasuredSet
    runs: dict[RunKey, BenchMeasurement]
    quantities: list[QuantityResult]
    overall: Optional[float] = None
    overall_uncertainty: Optional[float] = None
    unweighted_mean: Optional[float] = None
    consistency: Optional[dict] = None  # chi2, dof, p_value of the quantities' estimates (consistency())
    interval: Optional[tuple[float, float]] = None  # CONFIDENCE interval of the overall value
    coverage: Optional[float] = None  # the factor k of the interval: overall ± k x uncertainty
    clipped: bool = False
    confirm: Optional[BenchMeasurement] = None
    confirm_errors_pct: dict[str, float] = field(default_factory=dict)
    average_error_pct: Optional[float] = None
    flags: list[str] = field(default_factory=list)
    calibrated_case: Optional[Path] = None
    wall_time_s: float = 0.0
    folder: Optional[Path] = None  # where the outputs are written: run folders are stored relative to it
    seeds: list[int] = field(default_factory=list)  # the seed of each replicate index
    identifiability: list[dict] = field(default_factory=list)  # resolvable_change of the final bracket
    unresolved: list[dict] = field(default_factory=list)  # unresolved_stretches of the final bracket
    refinements: list[dict] = field(default_factory=list)  # each value the adaptive bracket added, and why

    def _stored(self, directory: str | Path) -> str:
        return relative_run_folder(directory, self.folder) if self.folder is not None else str(directory)

    @property
    def smallest_resolvable_change(self) -> Optional[float]:
        """The smallest resolvable parameter change on the segment holding the overall value
        (else the best segment's)."""
        if not self.identifiability:
            return None
        if self.overall is None:
            return min(seg["smallest_resolvable_change"] for seg in self.identifiability)
        return _segment_at(self.identifiability, self.overall)["smallest_resolvable_change"]

    def summary(self) -> dict:
        runs = {}
        for (v, i), m in sorted(self.runs.items()):
            runs[run_label(v, i)] = {"parameter": v, "replicate": i, "seed": self.seeds[i] if i < len(self.seeds) else None,
                                    "directory": self._stored(m.directory), "quantities": m.quantities, "flags": m.flags,
                                    "fill_mass_kg": m.fill_mass_kg, "wall_time_s": m.wall_time_s, **m.final}
        out = {
            "test": self.test,
            "case": self.case.name,
            "case_source": self.case.source,
            "measured_source": self.measured.source,
            "measured_notes": self.measured.notes,
            "parameter": self.parameter,
            "bracket": self.values,
            "seeds": self.seeds,
            "refinements": self.refinements,
            "runs": runs,
            "quantities": {q.quantity: q.as_dict() for q in self.quantities},
            "identifiability": {
                "segments": self.identifiability,
                "smallest_resolvable_change": self.smallest_resolvable_change,
                "undetermined_stretches": self.unresolved,
                "meaning": f"the smallest change of {self.parameter} the measured quantities resolve at "
                           f"{100 * CONFIDENCE:g} % on each segment of the bracket (measurement uncertainty and "
                           "run-to-run spread over each quantity's slope, quantities in quadrature)",
            },
            "overall": {
                "parameter": self.overall,
                "uncertainty": self.overall_uncertainty,
                "interval": list(self.interval) if self.interval else None,
                "confidence": CONFIDENCE,
                "coverage_factor": self.coverage,
                "unweighted_mean": self.unweighted_mean,
                "consistency": self.consistency,
                "weighting": "inverse variance of each quantity's parameter estimate (measurement uncertainty and "
                             "run-to-run spread over the sensitivity); uncertainty with the quantities' shared "
                             "run-to-run covariance",
                "clipped_to_valid_range": self.clipped,
                "used": [q.quantity for q in self.quantities if q.determinable and q.parameter is not None],
            },
            "confirm": None,
            "flags": self.flags,
            "calibrated_case": self.calibrated_case.name if self.calibrated_case else None,
            "wall_time_s": self.wall_time_s,
            "engine_wall_time_s": sum(m.wall_time_s or 0.0 for m in [*self.runs.values(), self.confirm] if m is not None),
        }
        if self.confirm is not None:
            out["confirm"] = {
                "parameter": self.overall,
                "directory": self._stored(self.confirm.directory),
                "quantities": self.confirm.quantities,
                "error_pct": self.confirm_errors_pct,
                "average_error_pct": self.average_error_pct,
                "flags": self.confirm.flags,
                "wall_time_s": self.confirm.wall_time_s,
            }
        return out

    def table(self) -> pd.DataFrame:
        rows = []
        for q in self.quantities:
            for p, v in zip(q.parameters, q.simulated):
                rows.append({"quantity": q.quantity, "run": "bracket", "parameter": p, "simulated": v,
                             "measured": q.measured, "uncertainty": q.uncertainty})
            if self.confirm is not None:
                rows.append({"quantity": q.quantity, "run": "confirm", "parameter": self.overall,
                             "simulated": self.confirm.quantities.get(q.quantity), "measured": q.measured,
                             "uncertainty": q.uncertainty})
        return pd.DataFrame(rows, columns=["quantity", "run", "parameter", "simulated", "measured", "uncertainty"])

    def describe(self) -> list[str]:
        n_seeds = max((i for _, i in self.runs), default=0) + 1
        lines = [f"{self.case.name}: {self.test} calibration of {self.parameter} over {', '.join(f'{v:g}' for v in self.values)}"
                 + (f", {n_seeds} seeds each" if n_seeds > 1 else "")]
        for q in self.quantities:
            ps, means, _, _, _ = replicate_means(q.parameters, q.simulated)
            sims = ", ".join(f"{v:.4g}" for v in means)
            est = "-" if q.parameter is None else f"{q.parameter:.3f}"
            sens = "-" if q.sensitivity is None else f"{q.sensitivity:.3g}"
            spread = f" (run-to-run ± {q.run_spread:.2g})" if q.spread_dof else ""
            lines.append(f"  {q.quantity}: measured {q.measured:.4g} ± {q.uncertainty:.2g}; simulated {sims}{spread}; "
                         f"-> {self.parameter} = {est}; d/dp = {sens}" + (f" ({q.note})" if q.note else ""))
        if self.identifiability:
            segs = "; ".join(f"{seg['from']:g}-{seg['to']:g}: {seg['smallest_resolvable_change']:.3g}"
                             for seg in self.identifiability)
            lines.append(f"  identifiability: smallest resolvable change of {self.parameter} ({100 * CONFIDENCE:g} %) "
                         f"per segment {segs}")
        if self.overall is not None:
            interval = (f"; {100 * CONFIDENCE:g} % interval {self.interval[0]:.3f}..{self.interval[1]:.3f}"
                        if self.interval else "")
            lines.append(f"  overall {self.parameter} = {self.overall:.3f} ± {self.overall_uncertainty:.3f}{interval} "
                         f"(unweighted mean {self.unweighted_mean:.3f})")
        if self.confirm is not None:
            errs = ", ".join(f"{k} {v:+.1f} %" for k, v in self.confirm_errors_pct.items())
            lines.append(f"  confirming run: {errs}; average |error| {self.average_error_pct:.1f} %")
        for f in self.flags:
            lines.append(f"  note: {f}")
        return lines


def run_label(value: float, replicate: int) -> str:
    """A run's name in calibration.json: the value, and the replicate after the first."""
    return f"{value:g}" if replicate == 0 else f"{value:g}/seed{replicate}"


CALIBRATION_OUTPUTS = ("calibration.json", "calibration.csv", "calibration.png")
#: The calibration folder's entries that ``--reanalyse`` takes over from the earlier calibration.
REUSED_ON_REANALYSE = ("runs",)


def check_output(out: Path, case: Case, *, overwrite: bool) -> None:
    """A calibration folder never silently replaces an earlier result (nor the input case)."""
    if case.source and Path(case.source).resolve().parent == out.resolve() and not overwrite:
        raise OutputExistsError(f"{out} holds the input case; choose a new --out")
    from chutecli.io import check_output_folder

    check_output_folder(out, overwrite=overwrite)  # the one rule: empty, a file, unwritable, holding results


def relative_run_folder(directory: str | Path, folder: Path) -> str:
    """A run folder as ``calibration.json`` stores it: relative to the calibration folder
    (the calibration is built beside ``--out`` and moved, and may be moved again)."""
    try:
        return Path(directory).absolute().relative_to(Path(folder).absolute()).as_posix()
    except ValueError:  # a run outside the calibration folder: only an absolute path finds it
        return str(Path(directory).absolute())


def run_folders(out: Path) -> dict[str, Path]:
    """The run folders a calibration's ``calibration.json`` names (bracketing runs by their
    value, the confirming run as ``confirm``), as paths.  Relative entries are read against
    ``out``; the absolute ones that calibrations before this rule wrote are taken as they are."""
    import json

    summary = json.loads((Path(out) / "calibration.json").read_text(encoding="utf-8"))
    entries = {k: r["directory"] for k, r in (summary.get("runs") or {}).items()}
    if summary.get("confirm"):
        entries["confirm"] = summary["confirm"]["directory"]
    return {k: (Path(d) if Path(d).is_absolute() else Path(out) / d) for k, d in entries.items()}


def deck_key(case: Case, test: str, n_procs: int) -> str:
    """The run cache's key: a hash of everything the engine reads (deck text, meshes) and
    chute's version; two runs with the same key are the same run (LIGGGHTS repeats a
    run exactly on one process)."""
    import hashlib

    from chutecli import __version__

    text, meshes, _ = render_bench_deck(case, test, n_procs=n_procs)
    h = hashlib.sha256(f"chute {__version__}\n{text}".encode())
    for name in sorted(meshes):
        h.update(name.encode())
        h.update(np.ascontiguousarray(meshes[name].triangles).tobytes())
    return h.hexdigest()[:24]


def _copy_run(src: Path, dest: Path) -> None:
    """A run folder copied (hard links where the file system allows: dumps are large)."""
    import shutil

    from chutecli.io import _link_or_copy

    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(src, dest, symlinks=True, copy_function=_link_or_copy)


def _run_and_measure(case: Case, test: str, directory: Path, profile: Optional[EngineProfile],
                     reuse: bool = False, cancel: Optional[Cancel] = None, cache: Optional[Path] = None) -> BenchMeasurement:
    """Run the bench test in ``directory`` and measure it; with ``reuse``, measure the
    run already there (``--reanalyse``); with a ``cache`` folder, take the run from it
    when the same deck ran before (:func:`deck_key`) and store it there when not."""
    if reuse:
        if not (directory / "run.json").is_file():
            raise OutputExistsError(f"--reanalyse: no run in {directory}; run the calibration without --reanalyse first")
    else:
        cached = None
        if cache is not None:
            cached = Path(cache) / deck_key(case, test, profile.n_procs)
        if cached is not None and (cached / "run.json").is_file():
            _copy_run(cached, directory)
        else:
            run_bench(case, test, directory, profile, overwrite=True, on_progress=cancel.check if cancel else None)
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                tmp = cached.parent / f".{cached.name}.new"
                _copy_run(directory, tmp)
                tmp.replace(cached) if not cached.exists() else _remove(tmp)
    result = measure_run(directory)
    write_measurement(result)
    return result


def _remove(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)


def calibrate(case: Case, test: str, measured: MeasuredSet, out: Path, profile: Optional[EngineProfile], *,
              parameter: str = DEFAULT_PARAMETER, values: Optional[Sequence[float]] = None,
              kind: FitKind = "auto", jobs: int = 1, confirm: bool = True, overwrite: bool = False,
              reanalyse: bool = False, seeds: int = 1, refine: int = 0, cache: Optional[Path] = None,
              say: Callable[[str], None] = lambda s: None) -> CalibrationResult:
    """Run the whole procedure (module docstring) and write its outputs into ``out``.

    ``seeds`` replicates of every bracketing value (:func:`replicate_seed`), ``refine``
    rounds of the adaptive bracket (each adds one value, run at every seed), ``cache`` a
    folder of earlier runs by :func:`deck_key` (a study calibrating against several
    measurements runs each deck once).

    The outputs are built in a folder beside ``out`` and swapped in when the procedure
    has finished (:func:`chutecli.io.output_folder`): a failed or interrupted calibration
    leaves an earlier ``out`` whole (a failed engine run is kept in ``<out>.failed``).  A
    calibration that ran but determined nothing is a result: it is swapped in, then
    :class:`CalibrationError` is raised.

    With ``reanalyse`` the runs already in ``out/runs`` (those the earlier
    calibration.json names, else every bracketing value at every seed) are measured
    again (hard-linked into the new folder, not copied) and the analysis redone
    (another measured file, other uncertainties, another fit) without running the
    engine or refining; the confirming run is reused when one exists at the new value,
    else run (``profile`` needed) or skipped with ``confirm=False``.
    """
    from chutecli.io import output_folder

    if test not in TESTS:
        raise ValueError(f"unknown bench test {test!r}")
    if seeds < 1 or refine < 0:
        raise ValueError("seeds must be >= 1 and refine >= 0")
    vals = bracket_values(case, parameter, values)
    planned = [(v, i) for v in vals for i in range(seeds)]
    if reanalyse:
        planned = _earlier_runs(out, parameter) or planned
        refine = 0
        for v, i in planned:
            if not (out / "runs" / _run_slug(parameter, v, i) / "run.json").is_file():
                raise OutputExistsError(f"--reanalyse: no run at {parameter} = {v:g}"
                                        + (f" (seed {i})" if i else "") + f" in {out / 'runs'}; "
                                        "run the calibration without --reanalyse first")
            run = out / "runs" / _run_slug(parameter, v, i)
            found = read_manifest(run, kind="bench").test
            if found != test:  # another test's quantities: none of this test's would be measured
                raise RunError(run / "run.json", f"a {found} run, not a {test} run: --reanalyse measures the "
                                                 f"{test} runs of this calibration")
    for v, i in planned:  # every deck renders (geometry, liners, time step) before anything runs
        render_bench_deck(_run_case(case, parameter, v, i), test, n_procs=profile.n_procs if profile else 1)
    if not reanalyse:
        check_output(out, case, overwrite=overwrite)
    with output_folder(out, overwrite=overwrite or reanalyse, seed_by_link=True,
                       seed_from_existing=REUSED_ON_REANALYSE if reanalyse else ()) as folder:
        result = _calibrate_into(folder, out, case, planned, test, measured, profile, parameter=parameter,
                                 kind=kind, jobs=jobs, confirm=confirm, reanalyse=reanalyse, refine=refine,
                                 n_seeds=max(i for _, i in planned) + 1, cache=cache, say=say)
    for m in [*result.runs.values(), result.confirm]:  # they were measured in the folder now at out
        if m is not None:
            m.directory = str(out / relative_run_folder(m.directory, folder))
    result.folder = out
    if result.calibrated_case is not None:
        result.calibrated_case = out / result.calibrated_case.name
    if result.overall is None:
        raise undetermined(result, out)
    return result


def undetermined(result: CalibrationResult, out: Path) -> CalibrationError:
    """The error of a calibration that determined nothing: a run failure when a run left a
    quantity unmeasured (:class:`CalibrationRunError`), else the measurements' (:class:`CalibrationError`)."""
    unmeasured = [q for q in result.quantities if q.fit is None]
    error = CalibrationRunError if unmeasured else CalibrationError
    why = "; ".join(f"{q.quantity}: {q.note}" for q in result.quantities if q.note) or "no measured quantity"
    return error(f"no measured quantity determines {result.parameter} with the {result.test} test ({why}); "
                 f"results in {out / 'calibration.json'}, no calibrated case written")


def _run_case(case: Case, parameter: str, value: float, replicate: int) -> Case:
    """The case of one bracketing run: the parameter at ``value``, the replicate's seed."""
    over: dict = {parameter: value}
    if replicate:
        over["dem.seed"] = replicate_seed(case.dem.seed, replicate)
    return with_overrides(case, over)


def _run_slug(parameter: str, value: float, replicate: int) -> str:
    return _slug(parameter, value) + (f"_seed{replicate}" if replicate else "")


def _earlier_runs(out: Path, parameter: str) -> list[RunKey]:
    """The (value, replicate) runs an earlier calibration.json in ``out`` names for ``parameter``."""
    import json

    path = Path(out) / "calibration.json"
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(summary, dict) or summary.get("parameter") != parameter:
        return []
    keys = []
    for entry in (summary.get("runs") or {}).values():
        if isinstance(entry, dict) and isinstance(entry.get("parameter"), (int, float)):
            keys.append((float(entry["parameter"]), int(entry.get("replicate") or 0)))
    return sorted(set(keys))


def _calibrate_into(folder: Path, out: Path, case: Case, planned: list[RunKey], test: str, measured: MeasuredSet,
                    profile: Optional[EngineProfile], *, parameter: str, kind: FitKind, jobs: int, confirm: bool,
                    reanalyse: bool, refine: int, n_seeds: int, cache: Optional[Path],
                    say: Callable[[str], None]) -> CalibrationResult:
    """The procedure, writing into ``folder`` (swapped in at ``out`` afterwards; messages name ``out``)."""
    import time

    from chutecli.calibrate.plots import plot_calibration

    missing = [q for q in QUANTITIES[test] if q not in measured.items]
    runs_dir = folder / "runs"
    t0 = time.monotonic()
    cancel = Cancel()

    def one(key: RunKey) -> BenchMeasurement:
        v, i = key
        verb = "measuring the run" if reanalyse else "running"
        slug = _run_slug(parameter, v, i)
        say(f"{verb} {test} with {parameter} = {v:g}" + (f", seed {i + 1} of {n_seeds}" if n_seeds > 1 else "")
            + f" in {out / 'runs' / slug}")
        m = _run_and_measure(_run_case(case, parameter, v, i), test, runs_dir / slug, profile, reuse=reanalyse,
                             cancel=cancel, cache=cache)
        say(f"  {parameter} = {v:g}" + (f" (seed {i + 1})" if n_seeds > 1 else "") + ": "
            + ", ".join(f"{k} {x:.4g}" for k, x in m.quantities.items()))
        return m

    def run_all(keys: list[RunKey]) -> dict[RunKey, BenchMeasurement]:
        return dict(zip(keys, run_parallel(one, keys, jobs, cancel, str(out / "runs"))))

    runs = run_all(planned)
    seeds = [replicate_seed(case.dem.seed, i) for i in range(n_seeds)]
    result = CalibrationResult(test, case, parameter, sorted({v for v, _ in runs}), measured, runs, [], folder=folder,
                               seeds=seeds)
    _analyse(result, kind)
    lo, hi = check_parameter(case, parameter)
    for _ in range(refine):
        step = _next_value(result, lo, hi)
        if step is None:
            break
        value, why = step
        result.refinements.append({"value": value, "reason": why})
        say(f"refining the bracket: {parameter} = {value:g} ({why})")
        runs.update(run_all([(value, i) for i in range(n_seeds)]))
        result.values = sorted({v for v, _ in runs})
        _analyse(result, kind)
    if missing:
        result.flags.append(f"not measured, not used: {', '.join(missing)}")
    for (v, i), m in sorted(runs.items()):
        result.flags.extend(f"run at {run_label(v, i)}: {f}" for f in m.flags)
    if result.overall is not None and confirm:
        _confirm(result, runs_dir, profile, reanalyse, say, shown=out / "runs")
    result.wall_time_s = time.monotonic() - t0
    _write_outputs(result, folder, plot_calibration, shown=out)
    return result


def _analyse(result: CalibrationResult, kind: FitKind) -> None:
    """Every quantity against the runs so far, the identifiability check and the overall value."""
    keys = sorted(result.runs)
    result.quantities = []
    for item in result.measured:
        sims = [result.runs[k].quantities.get(item.quantity) for k in keys]
        result.quantities.append(analyse_quantity(item.quantity, item.value, item.uncertainty, [v for v, _ in keys], sims, kind))
    result.identifiability = resolvable_change(result.quantities)
    result.flags = [f for f in result.flags if not f.startswith(_OVERALL_FLAGS)]
    result.overall = result.overall_uncertainty = result.unweighted_mean = result.interval = result.coverage = None
    result.consistency = None
    _combine_overall(result)
    _flag_unresolved(result)


def _flag_unresolved(result: CalibrationResult) -> None:
    """Say plainly where on the bracket this test cannot determine the parameter
    (:func:`unresolved_stretches`), and whether the estimate lies there."""
    if not result.identifiability:
        result.unresolved = []
        return
    span = result.values[-1] - result.values[0]
    result.unresolved = unresolved_stretches(result.identifiability, span)
    for st in result.unresolved:
        where = (f"above {st['from']:g}" if st["to"] == result.values[-1] and st["from"] > result.values[0]
                 else f"below {st['to']:g}" if st["from"] == result.values[0] and st["to"] < result.values[-1]
                 else f"between {st['from']:g} and {st['to']:g}")
        parts = ", ".join(f"{r:.3g} on {a:g}-{b:g}" for a, b, r in st["segments"])
        text = (f"{_UNRESOLVED_FLAG} {result.parameter} {where} to ±{st['target']:.3g} (a tenth of the bracket): "
                f"the smallest change the measured quantities resolve there is {parts}")
        if result.overall is not None and st["from"] <= result.overall <= st["to"]:
            text += f"; the estimate {result.overall:g} lies there - read its interval, not its value"
        result.flags.append(text)


def _next_value(result: CalibrationResult, lo: float, hi: float) -> Optional[tuple[float, str]]:
    """The value the adaptive bracket adds next, and why; None when refining cannot help.

    The midpoint of the segment that holds the overall value (while nothing determines
    it: of the segment where the quantities resolve the parameter best, i.e. where the
    response is steepest against its noise), unless that segment is already narrower
    than the smallest change the quantities resolve there (identifiability check), or
    no segment resolves anything.
    """
    segments = result.identifiability
    if not segments:
        return None
    best = min(segments, key=lambda seg: seg["smallest_resolvable_change"])
    if not math.isfinite(best["smallest_resolvable_change"]) or \
            best["smallest_resolvable_change"] >= result.values[-1] - result.values[0]:
        result.flags.append(f"identifiability: no segment of the bracket resolves {result.parameter} "
                            f"(the smallest resolvable change, {best['smallest_resolvable_change']:.3g}, exceeds the "
                            "bracket): not refined")
        return None
    if result.overall is not None:
        at = result.overall
        seg = _segment_at(segments, at)
        why = (f"the segment {seg['from']:g}-{seg['to']:g} holds the estimate {at:.3g}" if seg["from"] <= at <= seg["to"]
               else f"the estimate {at:.3g} lies beyond the bracket, next to the segment {seg['from']:g}-{seg['to']:g}")
    else:
        seg = best
        why = f"the steepest segment against the noise, {seg['from']:g}-{seg['to']:g}; nothing determines it yet"
    width = seg["to"] - seg["from"]
    if width / 2 < seg["smallest_resolvable_change"]:
        result.flags.append(f"identifiability: the segment {seg['from']:g}-{seg['to']:g} is already within twice the "
                            f"smallest resolvable change ({seg['smallest_resolvable_change']:.3g}): not refined further")
        return None
    value = round(0.5 * (seg["from"] + seg["to"]), 6)
    if not lo <= value <= hi or value in result.values:
        return None
    return value, why


def _segment_at(segments: list[dict], at: float) -> dict:
    """The segment holding ``at``; beyond the bracket, its end segment on that side."""
    if at <= segments[0]["from"]:
        return segments[0]
    return next((g for g in segments if g["from"] <= at <= g["to"]), segments[-1])


_UNRESOLVED_FLAG = "identifiability: this test cannot determine"
_OVERALL_FLAGS = ("no measured quantity determines", "the combined value", "the quantities disagree", _UNRESOLVED_FLAG)


def _combine_overall(result: CalibrationResult) -> None:
    """The overall value: the inverse-variance mean of the quantities that determine the
    parameter, clipped to its range (flagged), or a flag that none does; its uncertainty
    with the covariance the quantities share through the runs' randomness, and the
    :data:`CONFIDENCE` interval."""
    used = [q for q in result.quantities if q.determinable and q.parameter is not None]
    if not used:
        result.flags.append(f"no measured quantity determines {result.parameter} with this test")
        return
    estimates = [q.parameter for q in used]
    sigmas = [q.parameter_uncertainty for q in used]
    covariance = _estimate_covariance(result, used)
    p, s = combine_correlated(estimates, sigmas, covariance)
    lo, hi = check_parameter(result.case, result.parameter)
    clipped = min(max(p, lo), hi)
    result.clipped = clipped != p
    result.overall = round(clipped, DECIMALS)
    result.overall_uncertainty = s
    result.coverage = coverage_factor(min(q.spread_dof for q in used))
    result.interval = tuple(min(max(v, lo), hi) for v in (p - result.coverage * s, p + result.coverage * s))
    result.unweighted_mean = float(np.mean(estimates))
    chi2, dof, p_value = consistency(estimates, covariance)
    result.consistency = {"chi2": chi2, "dof": dof, "p_value": p_value}
    if p_value < 1 - CONFIDENCE:
        each = ", ".join(f"{q.quantity} -> {q.parameter:.3g} ± {q.parameter_uncertainty:.2g}" for q in used)
        result.flags.append(f"the quantities disagree: {each} (chi-square {chi2:.1f} on {dof} degrees of freedom, "
                            f"p = {p_value:.2g} < {1 - CONFIDENCE:g}); the interval assumes they measure one value "
                            "- check the measurement whose estimate stands apart")
    if result.clipped:
        result.flags.append(f"the combined value {p:.3g} lies outside {lo:g}..{hi:g}: clipped")


def _estimate_covariance(result: CalibrationResult, used: list[QuantityResult]) -> np.ndarray:
    """Covariance of the quantities' parameter estimates: measurement uncertainties on
    the diagonal, plus the run-to-run covariance of the quantities (pooled over the
    replicates of every value, (1 + 1/n) as in :func:`analyse_quantity`) over the
    product of their sensitivities."""
    n = len(used)
    cov = np.diag([(q.uncertainty / q.sensitivity) ** 2 + q.interpolation_uncertainty**2 for q in used])
    groups: dict[float, list[BenchMeasurement]] = {}
    for (v, _), m in result.runs.items():
        groups.setdefault(v, []).append(m)
    deviations = []
    for members in groups.values():
        if len(members) < 2:
            continue
        table = np.array([[m.quantities.get(q.quantity, math.nan) for q in used] for m in members], dtype=float)
        if not np.all(np.isfinite(table)):
            continue
        deviations.append(table - table.mean(axis=0))
    dof = sum(d.shape[0] - 1 for d in deviations)
    if dof:
        stacked = np.vstack(deviations)
        run_cov = stacked.T @ stacked / dof
        n_rep = min(q.n_runs for q in used) or 1
        slopes = np.array([q.sensitivity for q in used])
        cov = cov + run_cov * (1 + 1 / n_rep) / np.outer(slopes, slopes)
    else:  # no replicates: the spread is unknown, the diagonal is all there is
        cov = cov + np.diag([0.0] * n)
    return cov


def _confirm(result: CalibrationResult, runs_dir: Path, profile: Optional[EngineProfile], reanalyse: bool,
             say: Callable[[str], None], shown: Path) -> None:
    """One more run at the overall value (reused when reanalysing and present): each quantity's
    error against its measurement and their average."""
    parameter = result.parameter
    c = with_overrides(result.case, {parameter: result.overall})
    directory = runs_dir / f"confirm_{_slug(parameter, result.overall)}"
    reuse = reanalyse and (directory / "run.json").is_file()
    if reanalyse and not reuse and profile is None:
        raise OutputExistsError(f"--reanalyse: no confirming run at {parameter} = {result.overall:g} in {shown}")
    say(f"confirming run with {parameter} = {result.overall:g} in {shown / directory.name}" + (" (reused)" if reuse else ""))
    result.confirm = _run_and_measure(c, result.test, directory, profile, reuse=reuse)
    for q in result.quantities:
        sim = result.confirm.quantities.get(q.quantity)
        if sim is not None and math.isfinite(sim):
            result.confirm_errors_pct[q.quantity] = 100.0 * (sim - q.measured) / q.measured
    if result.confirm_errors_pct:
        result.average_error_pct = float(np.mean(np.abs(list(result.confirm_errors_pct.values()))))
    result.flags.extend(f"confirming run: {f}" for f in result.confirm.flags)


def _write_outputs(result: CalibrationResult, out: Path, plot, shown: Path) -> None:
    """The outputs, written into ``out``; ``shown`` is where they will be (named in the calibrated case)."""
    from chutecli.report.outputs import atomic_write, write_csv, write_json

    if result.overall is not None:
        stem = Path(result.case.source).stem if result.case.source else "case"
        path = out / f"{stem}_calibrated.yaml"
        if result.case.source and path.resolve() == Path(result.case.source).resolve():
            raise OutputExistsError(f"{path} is the input case; choose a new --out")
        calibrated = with_overrides(result.case, {result.parameter: result.overall})
        header = (f"Written by chute calibrate {result.test} from {result.case.source} against {result.measured.source}:\n"
                  f"{result.parameter} = {result.overall:g} (± {result.overall_uncertainty:.2g}, bracket "
                  f"{', '.join(f'{v:g}' for v in result.values)})")
        if result.average_error_pct is not None:
            header += f";\nconfirming run: average error {result.average_error_pct:.1f} %"
        header += f".\nDetails: {shown / 'calibration.json'}"
        recordings_from = Path(result.case.source).parent if result.case.source else None
        result.calibrated_case = write_case(calibrated, path, header=header, recordings_from=recordings_from)
    write_json(out / "calibration.json", result.summary())
    write_csv(out / "calibration.csv", result.table())
    atomic_write(out / "calibration.png", lambda p: plot(result, p))
