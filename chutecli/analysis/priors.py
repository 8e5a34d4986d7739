"""Priors of the candidate effects and the posterior probability of each explanation.

Every effect of :data:`chutecli.analysis.effects.EFFECTS` gets a prior density on its one
parameter, set from the case's bench measurements and their stated uncertainty **before any
recording is read** (:func:`prior_for`).  Sources and numbers: ``docs/diagnosis-priors.md``
and each builder's docstring.  The physical range an effect reports is the prior's central
95 % interval, so the old hard walls become the plausibility flag they always were, and a
value outside them is not refused but pays for its improbability in the posterior.

Models compared: the **null** (the baseline as it is: no effect missing) and one model per
applicable effect.  Model priors: the null 1/2, the effects sharing the other 1/2 equally
(:data:`NULL_PRIOR`).  The evidence of an effect model

.. math::
    Z_k = \\int \\pi_k(x)\\, e^{-\\chi^2_k(x)/2}\\, dx

is integrated numerically over the effect's χ² profile (interpolated monotonically between
the points the fit evaluated; one parameter, so no Gaussian approximation is needed), and the
Laplace approximation is reported beside it as a check.  The null's evidence is
:math:`e^{-\\chi^2_0/2}`; the normalisation of the Gaussian likelihood is common to all models
on the same bins and cancels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy import integrate, interpolate, special, stats

from chutecli.spec.model import Case

#: Prior probability that the baseline misses nothing (the rest is shared by the effects).
NULL_PRIOR = 0.5
#: Quadrature points of the evidence integral over an effect's search range.
QUADRATURE_POINTS = 4001

# --- the stated uncertainties (sources in docs/diagnosis-priors.md)
#: Standard deviation of a liner's wall friction angle about its bench wall test [deg]:
#: repeat Jenike wall-yield-locus tests of one liner and material scatter by 1-2 deg, and a
#: liner's state (wear, moisture, dust film) by a few more; 2.5 deg makes the old +-5 deg
#: window the central 95 %.
WALL_FRICTION_ANGLE_SD_DEG = 2.5
#: Log-standard deviation of the in-stream terminal velocity about the sphericity-based
#: bench value: Haider & Levenspiel and Pettyjohn & Christiansen differ by 7 % for these
#: pellets (7.14 against 6.66 m/s), each correlation's own scatter is ~10-20 % (their
#: papers), and a particle shielded in a dense stream falls faster than a lone one.
TERMINAL_VELOCITY_LOG_SD = 0.30
#: Standard deviation of the discharge speed's shortfall below belt speed (half-normal):
#: burden on a troughed or flat belt moves with it; the few per cent of slip seen at
#: discharge (CEMA 7th ed., ch. 12) make 5 % one standard deviation.
BELT_SLIP_SD = 0.05
#: Half-normal scale of the adhesive stress as a share of the burden's weight per area: a
#: free-flowing solid (the case's own cohesion) leaves the belt; half its weight per area
#: would hold a thin burden back visibly at low speed (the old upper wall), so 1/4 is one
#: standard deviation.
COHESION_SD_SHARE = 0.25
#: Concentration (a + b) of the Beta prior of the restraint about the case's value: the
#: paper's calibrations put restraint at 63-88 % for one material (section 5.3), a spread
#: of about 0.13 at a mean of 0.8.
RESTRAINT_CONCENTRATION = 8.0
#: Roberts' K_v: the paper uses 0.4 and cites 0.4-0.6; a normal about 0.5, sd 0.2 (95 %:
#: 0.1-0.9), truncated to the search range.
K_V_MEAN, K_V_SD = 0.5, 0.2


@dataclass(frozen=True)
class Prior:
    """A prior density on one effect's internal parameter."""

    #: log density at x (-inf outside the support), vectorised
    log_pdf: Callable[[np.ndarray], np.ndarray]
    #: central 95 % interval in the internal parameter
    interval95: tuple[float, float]
    #: the prior in words, with its source
    basis: str

    def pdf(self, x) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.exp(self.log_pdf(np.asarray(x, dtype=float)))


def _wall_prior(case: Case) -> Prior:
    """Friction angle of each chute liner ~ N(bench angle, 2.5 deg); the factor f is common
    to the liners, so the prior is that of the first liner's angle, atan(f mu_b)."""
    from chutecli.analysis.effects import chute_liners

    # the first liner whose bench friction a factor can change (the effect is inapplicable
    # when there is none; 0.3 only keeps the prior defined for such a case)
    mu = next((m for m in (case.liner(n).wall_friction for n in chute_liners(case)) if m > 0), 0.3)
    phi_b = math.degrees(math.atan(mu))
    sd = WALL_FRICTION_ANGLE_SD_DEG

    def log_pdf(f):
        f = np.asarray(f, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = np.degrees(np.arctan(f * mu))
            # change of variable: dphi/df = mu / (1 + (f mu)^2) [rad], in degrees
            jac = np.degrees(mu / (1 + (f * mu) ** 2))
            out = stats.norm.logpdf(phi, phi_b, sd) + np.log(jac)
        return np.where(f > 0, out, -np.inf)

    lo, hi = (math.tan(math.radians(max(phi_b + s * 1.96 * sd, 0.0))) / mu for s in (-1, 1))
    return Prior(log_pdf, (lo, hi), f"wall friction angle ~ N({phi_b:.2f} deg bench, {sd:g} deg)")


def _drag_prior(case: Case) -> Prior:
    """ln v_t ~ N(ln v_t,bench, 0.30); the strength s = (v_t,bench / v_t)^2, so ln s ~ N(0, 0.60)."""
    from chutecli.analysis.effects import bench_terminal_velocity

    sd = 2 * TERMINAL_VELOCITY_LOG_SD

    def log_pdf(s):
        s = np.asarray(s, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = stats.norm.logpdf(np.log(s), 0.0, sd) - np.log(s)
        return np.where(s > 0, out, -np.inf)

    vt = bench_terminal_velocity(case)
    return Prior(log_pdf, (math.exp(-1.96 * sd), math.exp(1.96 * sd)),
                 f"terminal velocity lognormal about the bench {vt:.3f} m/s, log-sd {TERMINAL_VELOCITY_LOG_SD:g}")


def _slip_prior(case: Case) -> Prior:
    """1 - s ~ half-normal(0.05) on s <= 1."""
    sd = BELT_SLIP_SD

    def log_pdf(s):
        s = np.asarray(s, dtype=float)
        out = math.log(2.0) + stats.norm.logpdf(1.0 - s, 0.0, sd)
        return np.where(s <= 1.0, out, -np.inf)

    return Prior(log_pdf, (1.0 - 1.96 * sd, 1.0), f"slip 1 - s half-normal, sd {sd:g}")


def _cohesion_prior(case: Case) -> Prior:
    """sigma_a - sigma_case ~ half-normal(0.25 x burden weight per area)."""
    from chutecli.analysis.effects import _burden_weight_pa

    s0 = case.material.adhesive_stress_pa
    scale = COHESION_SD_SHARE * _burden_weight_pa(case)

    def log_pdf(x):
        x = np.asarray(x, dtype=float)
        out = math.log(2.0) + stats.norm.logpdf(x - s0, 0.0, scale)
        return np.where(x >= s0, out, -np.inf)

    return Prior(log_pdf, (s0, s0 + 1.96 * scale),
                 f"adhesive stress above the case's {s0:g} Pa, half-normal sd {scale:.3g} Pa "
                 f"({COHESION_SD_SHARE:g} of the burden's weight per area)")


def _restraint_prior(case: Case) -> Prior:
    """r ~ Beta with mean r_case and a + b = 8 (mean clipped to 0.05-0.95)."""
    m = min(max(case.material.restraint, 0.05), 0.95)
    a, b = m * RESTRAINT_CONCENTRATION, (1 - m) * RESTRAINT_CONCENTRATION
    dist = stats.beta(a, b)

    def log_pdf(r):
        r = np.asarray(r, dtype=float)
        with np.errstate(divide="ignore"):
            return np.where((r > 0) & (r < 1), dist.logpdf(np.clip(r, 1e-12, 1 - 1e-12)), -np.inf)

    return Prior(log_pdf, (float(dist.ppf(0.025)), float(dist.ppf(0.975))),
                 f"restraint ~ Beta({a:.2f}, {b:.2f}) about the case's {case.material.restraint:g}")


def _kv_prior(case: Case) -> Prior:
    """K_v ~ N(0.5, 0.2) truncated to K_v >= 0."""
    dist = stats.truncnorm(-K_V_MEAN / K_V_SD, np.inf, loc=K_V_MEAN, scale=K_V_SD)

    def log_pdf(k):
        k = np.asarray(k, dtype=float)
        with np.errstate(divide="ignore"):
            return np.where(k >= 0, dist.logpdf(np.maximum(k, 0.0)), -np.inf)

    return Prior(log_pdf, (float(dist.ppf(0.025)), float(dist.ppf(0.975))),
                 f"K_v ~ N({K_V_MEAN:g}, {K_V_SD:g}) truncated at 0 (Roberts: 0.4-0.6)")


#: Prior builders by effect name (a registry: an effect without one has a flat prior over its
#: search range, which :func:`prior_for` says in its basis).
PRIORS: dict[str, Callable[[Case], Prior]] = {
    "air_drag": _drag_prior,
    "wall_friction": _wall_prior,
    "rolling_resistance": _restraint_prior,
    "belt_slip": _slip_prior,
    "cohesion": _cohesion_prior,
    "stream_depth": _kv_prior,
}


def prior_for(effect, case: Case) -> Prior:
    """The prior of ``effect`` (an :class:`~chutecli.analysis.effects.Effect`) for ``case``."""
    build = PRIORS.get(effect.name)
    if build is not None:
        return build(case)
    lo, hi = effect.search_range(case)
    return Prior(lambda x: np.where((np.asarray(x) >= lo) & (np.asarray(x) <= hi), -math.log(hi - lo), -np.inf),
                 (lo, hi), "flat over the search range (no bench measurement)")


# ------------------------------------------------------------------------- evidence
@dataclass
class Evidence:
    log_evidence: float
    log_evidence_laplace: float
    #: posterior mode (prior x likelihood) and its log density
    map_value: float
    log_prior_at_fit: float


def log_evidence(profile: list[tuple[float, float]], prior: Prior, bounds: tuple[float, float]) -> Evidence:
    """log of the integral of prior x exp(-chi2/2) over ``bounds``, chi2 interpolated on ``profile``.

    ``profile`` holds (x, chi2) pairs the fit evaluated (at least 3 distinct x).  The χ²
    curve between them is a monotone cubic (PCHIP): it cannot invent a minimum the fit did
    not see.  Returns the quadrature value and the Laplace approximation at the posterior mode.
    """
    pts = sorted({float(x): float(c) for x, c in profile if np.isfinite(c)}.items())
    if len(pts) < 3:
        raise ValueError("a profile needs at least three evaluated points")
    x, c = np.array(pts).T
    lo, hi = max(bounds[0], x[0]), min(bounds[1], x[-1])
    grid = np.linspace(lo, hi, QUADRATURE_POINTS)
    chi2 = interpolate.PchipInterpolator(x, c)(grid)
    logp = prior.log_pdf(grid)
    integrand = -0.5 * chi2 + logp
    finite = np.isfinite(integrand)
    if not finite.any():
        return Evidence(-math.inf, -math.inf, math.nan, -math.inf)
    peak = float(np.max(integrand[finite]))
    w = np.where(finite, np.exp(integrand - peak), 0.0)
    log_z = peak + math.log(max(float(integrate.trapezoid(w, grid)), 1e-300))
    k = int(np.argmax(np.where(finite, integrand, -np.inf)))
    # Laplace: curvature of -log(posterior) at the mode by finite differences on the grid
    h = grid[1] - grid[0]
    laplace = math.nan
    # (over +-0.5 % of the range: a PCHIP's second derivative jumps at its knots)
    step = max(2, grid.size // 200)
    if step <= k <= grid.size - 1 - step and np.all(finite[k - step:k + step + 1]):
        curv = -(integrand[k + step] - 2 * integrand[k] + integrand[k - step]) / (step * h) ** 2
        if curv > 0:
            laplace = peak + 0.5 * math.log(2 * math.pi / curv)
    return Evidence(log_z, laplace, float(grid[k]), float(logp[k]))


def posterior_probabilities(log_evidences: dict[str, float], chi2_null: float,
                            null_prior: float = NULL_PRIOR) -> dict[str, float]:
    """Posterior probability of the null (key ``"none"``) and of every effect model."""
    names = [n for n, v in log_evidences.items() if np.isfinite(v)]
    log_post = {"none": math.log(null_prior) - 0.5 * chi2_null}
    if names:
        each = math.log((1.0 - null_prior) / len(names))
        log_post.update({n: each + log_evidences[n] for n in names})
    total = special.logsumexp(list(log_post.values()))
    out = {n: float(math.exp(v - total)) for n, v in log_post.items()}
    for n in log_evidences:
        out.setdefault(n, 0.0)
    return out


def prior_interval(effect, case: Case) -> Optional[tuple[float, float]]:
    """The prior's central 95 % interval (the effect's plausible range)."""
    return prior_for(effect, case).interval95
