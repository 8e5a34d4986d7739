"""Priors of the effects, the evidence integral and the verdict rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from chutecli.analysis.effects import EFFECTS
from chutecli.analysis.priors import Prior, log_evidence, posterior_probabilities, prior_for
from chutecli.analysis.verdict import Candidate, decide
from chutecli.spec.loader import load_case
from tests.conftest import CASES


@pytest.fixture(scope="module")
def case():
    return load_case(CASES / "uow_hood_2mps_5tph.yaml")


@pytest.mark.parametrize("name", list(EFFECTS))
def test_every_prior_is_a_density_with_its_stated_95_percent(case, name):
    # integrated over a range wide enough to hold the whole prior: 1 within 1e-3 (quadrature
    # on 20001 points of a smooth density); the stated interval holds 95 % within 0.5 point
    prior = prior_for(EFFECTS[name], case)
    lo, hi = {"air_drag": (1e-6, 40.0), "wall_friction": (1e-6, 12.0), "cohesion": (0.0, 500.0),
              "stream_depth": (0.0, 3.0), "belt_slip": (0.0, 1.0), "rolling_resistance": (0.0, 1.0)}[name]
    x = np.linspace(lo, hi, 20001)
    assert integrate.trapezoid(prior.pdf(x), x) == pytest.approx(1.0, abs=1e-3)
    a, b = prior.interval95
    inner = np.linspace(a, b, 20001)
    assert integrate.trapezoid(prior.pdf(inner), inner) == pytest.approx(0.95, abs=0.005)
    # the plausible range an effect reports is this interval
    assert EFFECTS[name].physical_range(case) == pytest.approx((a, b))


def test_wall_prior_centres_on_the_bench_angle(case):
    prior = prior_for(EFFECTS["wall_friction"], case)
    lo, hi = prior.interval95
    mu = case.liner(case.hood.liner).wall_friction
    phi = math.degrees(math.atan(mu))
    assert math.degrees(math.atan(lo * mu)) == pytest.approx(phi - 1.96 * 2.5, abs=1e-6)
    assert math.degrees(math.atan(hi * mu)) == pytest.approx(phi + 1.96 * 2.5, abs=1e-6)


def test_evidence_of_a_quadratic_profile_matches_the_closed_form():
    # chi2 = (x - m)^2 / s^2 with a normal prior N(0, t): Z = N(m; 0, sqrt(s^2 + t^2)) * s * sqrt(2 pi)
    m, s, t = 0.7, 0.2, 0.5
    prior = Prior(lambda x: -0.5 * (np.asarray(x) / t) ** 2 - math.log(t * math.sqrt(2 * math.pi)), (-1, 1), "test")
    v = s**2 + t**2
    exact = -0.5 * m**2 / v - 0.5 * math.log(2 * math.pi * v) + math.log(s * math.sqrt(2 * math.pi))
    # PCHIP through the evaluated points is not exact on a parabola: with points a quarter
    # of the likelihood's width apart the log evidence is within 0.01, with points as far
    # apart as a fit's coarse grid (its whole width, as between the grid and the refined
    # minimum) within 0.05 - a 5 % error on a probability, far below the odds that decide.
    # The Laplace value (reported as a check) needs the curvature, which a coarse PCHIP
    # gets wrong at its knots: it is tested on the fine profile only.
    for n, tol in ((161, 0.01), (41, 0.05)):
        xs = np.linspace(-4, 4, n)
        ev = log_evidence([(x, (x - m) ** 2 / s**2) for x in xs], prior, (-4, 4))
        assert ev.log_evidence == pytest.approx(exact, abs=tol)
        if n == 161:
            assert ev.log_evidence_laplace == pytest.approx(exact, abs=tol)


def test_probabilities_sum_to_one_and_null_wins_without_a_signal():
    p = posterior_probabilities({"a": -5.0 - 1.0, "b": -5.0 - 2.0}, chi2_null=10.0)
    assert sum(p.values()) == pytest.approx(1.0)
    assert p["none"] > p["a"] > p["b"]


def _c(name, chi2, prob, ok=True):
    return Candidate(name, chi2, prob, ok)


def test_verdict_kinds():
    assert decide(False, [_c("a", 1, 0.9)], 0.05).verdict == "none"
    assert decide(True, [_c("a", 10, 0.9, ok=False)], 0.05).verdict == "unexplained"
    assert decide(True, [_c("a", 10, 0.2)], 0.8).verdict == "unexplained"
    assert decide(True, [_c("a", 10, 0.9), _c("b", 11, 0.05)], 0.05).verdict == "a"


def test_a_clearly_better_fit_is_never_left_aside_for_a_more_probable_rival():
    # "b" fits clearly better (chi2 lower by 5) but is less likely a priori, so the posterior
    # favours "a": the verdict names both, never "a" alone
    v = decide(True, [_c("a", 20, 0.7), _c("b", 15, 0.25)], 0.05)
    assert v.verdict == "ambiguous" and v.groups == [["a", "b"]]
    assert "fit(s) clearly better" in v.reason


def test_close_posterior_odds_are_ambiguous():
    v = decide(True, [_c("a", 10, 0.5), _c("b", 10.5, 0.3)], 0.01)
    assert v.verdict == "ambiguous" and set(v.groups[0]) == {"a", "b"}
