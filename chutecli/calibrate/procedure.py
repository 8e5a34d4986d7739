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

FitKind = Literal["auto", "linear", "quadratic"]

#: Parameters a calibration may vary, with their valid range.
PARAMETERS = {
    "material.restraint": (0.0, 1.0),
    "material.particle_friction": FRICTION_RANGE,
    "material.restitution": (1e-6, 1.0),
}
_WALL = re.compile(r"^liners\.([^.]+)\.wall_friction$")
#: Bracketing values used when none are given, per parameter.
DEFAULT_VALUES = {"material.restraint": (0.0, 1.0)}
#: Decimals of the calibrated value written to the case (far below any uncertainty).
DECIMALS = 3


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


def fit_response(parameters: Sequence[float], values: Sequence[float], kind: FitKind = "auto") -> Fit:
    """The response of a measured quantity to the parameter, from the bracketing runs.

    Parameters
    ----------
    parameters : the bracketing parameter values (at least 2, distinct)
    values : the simulated quantity at each [its unit]
    kind : ``auto`` (2 runs: the straight line through them, the paper's
        interpolation; 3: a least-squares line; 4 or more: a least-squares parabola),
        ``linear`` or ``quadratic`` (3 runs or more)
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
        kind = "interpolation" if p.size == 2 else ("linear" if p.size == 3 else "quadratic")
    elif kind == "linear" and p.size == 2:
        kind = "interpolation"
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
    note: str = ""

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
            "note": self.note,
        }


def analyse_quantity(quantity: str, measured: float, uncertainty: float, parameters: Sequence[float],
                     simulated: Sequence[float], kind: FitKind = "auto") -> QuantityResult:
    """Fit, solve and judge one quantity (see the module docstring)."""
    res = QuantityResult(quantity, measured, uncertainty, [float(p) for p in parameters],
                         [math.nan if v is None else float(v) for v in simulated])
    ok = [(p, v) for p, v in zip(parameters, simulated) if v is not None and math.isfinite(v)]
    if len(ok) < 2:
        res.note = "fewer than two runs measured this quantity"
        return res
    res.fit = fit_response([p for p, _ in ok], [v for _, v in ok], kind)
    res.change_over_bracket = res.fit.change_over_bracket()
    res.parameter, res.inside_bracket = solve_parameter(res.fit, measured)
    lo, hi = res.fit.bracket
    at = res.parameter if res.parameter is not None else 0.5 * (lo + hi)
    res.sensitivity = res.fit.slope(min(max(at, lo), hi))
    res.determinable = res.change_over_bracket >= uncertainty and res.sensitivity != 0
    if not res.determinable:
        res.note = (f"this test cannot determine it: {quantity} changes by {res.change_over_bracket:.3g} over the bracket, "
                    f"less than its measurement uncertainty {uncertainty:.3g}")
        return res
    res.parameter_uncertainty = uncertainty / abs(res.sensitivity)
    if res.parameter is None:
        res.note = "the fitted response never reaches the measured value"
    elif not res.inside_bracket:
        res.note = f"the measured value lies outside the simulated range: extrapolated to {res.parameter:.3g}"
    return res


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
                    "cannot be calibrated (expected material.restraint, material.particle_friction, "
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
@dataclass
class CalibrationResult:
    test: str
    case: Case
    parameter: str
    values: list[float]
    measured: MeasuredSet
    runs: dict[float, BenchMeasurement]
    quantities: list[QuantityResult]
    overall: Optional[float] = None
    overall_uncertainty: Optional[float] = None
    unweighted_mean: Optional[float] = None
    clipped: bool = False
    confirm: Optional[BenchMeasurement] = None
    confirm_errors_pct: dict[str, float] = field(default_factory=dict)
    average_error_pct: Optional[float] = None
    flags: list[str] = field(default_factory=list)
    calibrated_case: Optional[Path] = None
    wall_time_s: float = 0.0
    folder: Optional[Path] = None  # where the outputs are written: run folders are stored relative to it

    def _stored(self, directory: str | Path) -> str:
        return relative_run_folder(directory, self.folder) if self.folder is not None else str(directory)

    def summary(self) -> dict:
        runs = {}
        for v, m in self.runs.items():
            runs[f"{v:g}"] = {"directory": self._stored(m.directory), "quantities": m.quantities, "flags": m.flags,
                              "fill_mass_kg": m.fill_mass_kg, "wall_time_s": m.wall_time_s, **m.final}
        out = {
            "test": self.test,
            "case": self.case.name,
            "case_source": self.case.source,
            "measured_source": self.measured.source,
            "measured_notes": self.measured.notes,
            "parameter": self.parameter,
            "bracket": self.values,
            "runs": runs,
            "quantities": {q.quantity: q.as_dict() for q in self.quantities},
            "overall": {
                "parameter": self.overall,
                "uncertainty": self.overall_uncertainty,
                "unweighted_mean": self.unweighted_mean,
                "weighting": "inverse variance of each quantity's parameter estimate (measurement uncertainty / sensitivity)",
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
        lines = [f"{self.case.name}: {self.test} calibration of {self.parameter} over {', '.join(f'{v:g}' for v in self.values)}"]
        for q in self.quantities:
            sims = ", ".join(f"{v:.4g}" for v in q.simulated)
            est = "-" if q.parameter is None else f"{q.parameter:.3f}"
            sens = "-" if q.sensitivity is None else f"{q.sensitivity:.3g}"
            lines.append(f"  {q.quantity}: measured {q.measured:.4g} ± {q.uncertainty:.2g}; simulated {sims}; "
                         f"-> {self.parameter} = {est}; d/dp = {sens}" + (f" ({q.note})" if q.note else ""))
        if self.overall is not None:
            lines.append(f"  overall {self.parameter} = {self.overall:.3f} ± {self.overall_uncertainty:.3f} "
                         f"(unweighted mean {self.unweighted_mean:.3f})")
        if self.confirm is not None:
            errs = ", ".join(f"{k} {v:+.1f} %" for k, v in self.confirm_errors_pct.items())
            lines.append(f"  confirming run: {errs}; average |error| {self.average_error_pct:.1f} %")
        for f in self.flags:
            lines.append(f"  note: {f}")
        return lines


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


def _run_and_measure(case: Case, test: str, directory: Path, profile: Optional[EngineProfile],
                     reuse: bool = False, cancel: Optional[Cancel] = None) -> BenchMeasurement:
    """Run the bench test in ``directory`` and measure it; with ``reuse``, measure the
    run already there (``--reanalyse``)."""
    if reuse:
        if not (directory / "run.json").is_file():
            raise OutputExistsError(f"--reanalyse: no run in {directory}; run the calibration without --reanalyse first")
    else:
        run_bench(case, test, directory, profile, overwrite=True, on_progress=cancel.check if cancel else None)
    result = measure_run(directory)
    write_measurement(result)
    return result


def calibrate(case: Case, test: str, measured: MeasuredSet, out: Path, profile: Optional[EngineProfile], *,
              parameter: str = "material.restraint", values: Optional[Sequence[float]] = None,
              kind: FitKind = "auto", jobs: int = 1, confirm: bool = True, overwrite: bool = False,
              reanalyse: bool = False, say: Callable[[str], None] = lambda s: None) -> CalibrationResult:
    """Run the whole procedure (module docstring) and write its outputs into ``out``.

    The outputs are built in a folder beside ``out`` and swapped in when the procedure
    has finished (:func:`chutecli.io.output_folder`): a failed or interrupted calibration
    leaves an earlier ``out`` whole (a failed engine run is kept in ``<out>.failed``).  A
    calibration that ran but determined nothing is a result: it is swapped in, then
    :class:`CalibrationError` is raised.

    With ``reanalyse`` the bracketing runs already in ``out/runs`` are measured again
    (hard-linked into the new folder, not copied) and the analysis redone (another
    measured file, other uncertainties, another fit) without running the engine; the
    confirming run is reused when one exists at the new value, else run (``profile``
    needed) or skipped with ``confirm=False``.
    """
    from chutecli.io import output_folder

    if test not in TESTS:
        raise ValueError(f"unknown bench test {test!r}")
    vals = bracket_values(case, parameter, values)
    cases = {v: with_overrides(case, {parameter: v}) for v in vals}
    for c in cases.values():  # every deck renders (geometry, liners, time step) before anything runs
        render_bench_deck(c, test, n_procs=profile.n_procs)
    if reanalyse:
        for v in vals:
            if not (out / "runs" / _slug(parameter, v) / "run.json").is_file():
                raise OutputExistsError(f"--reanalyse: no run at {parameter} = {v:g} in {out / 'runs'}; "
                                        "run the calibration without --reanalyse first")
            run = out / "runs" / _slug(parameter, v)
            found = read_manifest(run, kind="bench").test
            if found != test:  # another test's quantities: none of this test's would be measured
                raise RunError(run / "run.json", f"a {found} run, not a {test} run: --reanalyse measures the "
                                                 f"{test} runs of this calibration")
    else:
        check_output(out, case, overwrite=overwrite)
    with output_folder(out, overwrite=overwrite or reanalyse, seed_by_link=True,
                       seed_from_existing=REUSED_ON_REANALYSE if reanalyse else ()) as folder:
        result = _calibrate_into(folder, out, case, cases, test, measured, profile, parameter=parameter, vals=vals,
                                 kind=kind, jobs=jobs, confirm=confirm, reanalyse=reanalyse, say=say)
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


def _calibrate_into(folder: Path, out: Path, case: Case, cases: dict[float, Case], test: str, measured: MeasuredSet,
                    profile: Optional[EngineProfile], *, parameter: str, vals: list[float], kind: FitKind, jobs: int,
                    confirm: bool, reanalyse: bool, say: Callable[[str], None]) -> CalibrationResult:
    """The procedure, writing into ``folder`` (swapped in at ``out`` afterwards; messages name ``out``)."""
    import time

    from chutecli.calibrate.plots import plot_calibration

    missing = [q for q in QUANTITIES[test] if q not in measured.items]
    runs_dir = folder / "runs"
    t0 = time.monotonic()

    def one(v: float) -> BenchMeasurement:
        verb = "measuring the run" if reanalyse else "running"
        say(f"{verb} {test} with {parameter} = {v:g} in {out / 'runs' / _slug(parameter, v)}")
        m = _run_and_measure(cases[v], test, runs_dir / _slug(parameter, v), profile, reuse=reanalyse, cancel=cancel)
        say(f"  {parameter} = {v:g}: " + ", ".join(f"{k} {x:.4g}" for k, x in m.quantities.items()))
        return m

    cancel = Cancel()
    runs = dict(zip(vals, run_parallel(one, vals, jobs, cancel, str(out / "runs"))))
    result = CalibrationResult(test, case, parameter, vals, measured, runs, [], folder=folder)
    if missing:
        result.flags.append(f"not measured, not used: {', '.join(missing)}")
    for item in measured:
        sims = [runs[v].quantities.get(item.quantity) for v in vals]
        result.quantities.append(analyse_quantity(item.quantity, item.value, item.uncertainty, vals, sims, kind))
    for v, m in runs.items():
        result.flags.extend(f"run at {v:g}: {f}" for f in m.flags)
    _combine_overall(result)
    if result.overall is not None and confirm:
        _confirm(result, runs_dir, profile, reanalyse, say, shown=out / "runs")
    result.wall_time_s = time.monotonic() - t0
    _write_outputs(result, folder, plot_calibration, shown=out)
    return result


def _combine_overall(result: CalibrationResult) -> None:
    """The overall value: the inverse-variance mean of the quantities that determine the
    parameter, clipped to its range (flagged), or a flag that none does."""
    used = [q for q in result.quantities if q.determinable and q.parameter is not None]
    if not used:
        result.flags.append(f"no measured quantity determines {result.parameter} with this test")
        return
    p, s = combine_estimates([q.parameter for q in used], [q.parameter_uncertainty for q in used])
    lo, hi = check_parameter(result.case, result.parameter)
    clipped = min(max(p, lo), hi)
    result.clipped = clipped != p
    result.overall = round(clipped, DECIMALS)
    result.overall_uncertainty = s
    result.unweighted_mean = float(np.mean([q.parameter for q in used]))
    if result.clipped:
        result.flags.append(f"the combined value {p:.3g} lies outside {lo:g}..{hi:g}: clipped")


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
