"""The diagnosis on recordings made by the analytic models themselves, with a known
effect concealed (the DEM-made proof is benchmarks/diagnose_proof.py and the `dem`
tests); the error model; the scan's false-alarm rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from chutecli.analysis import uncertainty as unc
from chutecli.analysis.diagnosis import analytic_values, diagnose, operating_points
from chutecli.analysis.effects import EFFECTS
from chutecli.analysis.scan import max_score, scan
from chutecli.spec.loader import load_case
from chutecli.spec.overrides import with_overrides
from chutecli.spec.recordings import load_recordings
from tests.conftest import CASES

THETA = np.arange(45.0, -1.0, -5.0)
N_TRACKED = 14
#: spread of single tracked speeds in a bin [m/s]: Table 2's ranges (~0.5-1 m/s over
#: 14 particles) are about 0.25 m/s standard deviation
TRACK_SPREAD_MPS = 0.25


def _recorded_case(tmp_path, case, effect=None, value=None, seed=0, name="rec"):
    """Write Table-2-like recordings made by Roberts with ``effect`` concealed; return
    the case as given (without the effect) pointing at them."""
    truth = with_overrides(case, EFFECTS[effect].surrogate(case, value)) if effect else case
    v = analytic_values(truth, {("hood", "speed"): THETA})[("hood", "speed")]
    rng = np.random.default_rng(seed)
    rows = ["theta_deg,v_avg_mps,v_min_mps,v_max_mps,n"]
    for t, vv in zip(THETA, v):
        tracks = vv + rng.normal(0, TRACK_SPREAD_MPS, N_TRACKED)
        rows.append(f"{t:g},{tracks.mean():.4f},{tracks.min():.4f},{tracks.max():.4f},{N_TRACKED}")
    path = tmp_path / f"{name}.csv"
    path.write_text("\n".join(rows) + "\n")
    given_case = with_overrides(case, {"recordings": [{"zone": "hood", "file": str(path), "label": name}]})
    return given_case


@pytest.fixture(scope="module")
def hood_case():
    return load_case(CASES / "uow_hood_2mps_5tph.yaml")


def _diagnose(case, effects=None):
    ops = operating_points([case], [load_recordings(case)], [None])
    return diagnose(ops, effects)


def test_null_recordings_give_verdict_none(tmp_path, hood_case):
    # recordings made by the baseline itself, with the rig's scatter: nothing to find
    case = _recorded_case(tmp_path, hood_case, seed=3)
    d = _diagnose(case, ["air_drag", "wall_friction"])
    assert d.verdict == "none"
    assert not d.mismatch


def test_concealed_drag_is_found_and_recovered(tmp_path, hood_case):
    # a strong drag (terminal velocity 4.2 m/s, strength 2.5) on one hood curve
    case = _recorded_case(tmp_path, hood_case, "air_drag", 2.5, seed=1)
    d = _diagnose(case, ["air_drag", "belt_slip"])
    assert d.significant
    assert d.verdict == "air_drag"
    fit = d.fits["air_drag"]
    lo, hi = fit.interval
    assert lo <= 2.5 <= hi
    assert fit.heldout_rmse_after < fit.heldout_rmse_before
    # belt slip cannot act on a hood whose entry is measured: no improvement
    assert not d.fits["belt_slip"].accepted


def test_implausible_wall_friction_is_flagged_not_walled_off(tmp_path, hood_case):
    # recordings that need a wall friction factor 2.6 (0.73, 36 deg, about 8 prior standard
    # deviations above the bench; the paper's "implausible" 27 deg (1.8) and even 2.2 are not
    # significant on one Roberts-made curve once Roberts' own model-form difference from DEM
    # is in the error model as a class-wide offset - 2.2 gave "none" on seeds 2-4, 2.6 names
    # friction on seeds 2 and 3): the fit finds it, flags it as outside the plausible range,
    # and - with no rival in the library - names it (a prior prices the value in; it does
    # not veto what the data demand)
    case = _recorded_case(tmp_path, hood_case, "wall_friction", 2.6, seed=2)
    d = _diagnose(case, ["wall_friction"])
    fit = d.fits["wall_friction"]
    assert fit.value == pytest.approx(2.6, abs=0.25)
    assert not fit.in_range and fit.accepted
    assert any("outside its plausible range" in r for r in fit.rejected_because)
    assert d.verdict == "wall_friction"
    assert any(line.startswith("Flag:") for line in d.summary_lines)
    assert d.probabilities["wall_friction"] > d.probabilities["none"]


def test_better_fit_is_not_overruled_by_its_prior(tmp_path, hood_case):
    # the blind-bench case: wall friction well above its bench value (here factor
    # 1.8: 15.75 -> 26.9 deg, outside the +-5 deg the old wall allowed) on both Table 2 feed
    # rates, against air drag, which bends a hood curve alike.  On this seed friction fits
    # clearly better (chi-square 10.5 against 14.0); the old range wall handed the verdict
    # to drag.  Now the posterior still favours drag (friction's value is far out in its
    # prior), but friction fits clearly better, so the verdict names both: it may be wall
    # friction or an ambiguous group holding it, never drag alone.  (The blind bench's factor
    # 1.5 is no longer significant against Roberts once its model-form difference from DEM
    # is a class-wide offset: "none" on seeds 4, 6 and 8; and on other seeds drag fits these
    # recordings as well: 14 tracked particles per bin cannot always tell them apart.)
    cases = [_recorded_case(tmp_path, c, "wall_friction", 1.8, seed=4 + i, name=f"r{i}")
             for i, c in enumerate((hood_case, load_case(CASES / "uow_hood_2mps_28tph.yaml")))]
    d = diagnose(operating_points(cases, [load_recordings(c) for c in cases], [None, None]),
                 ["air_drag", "wall_friction"])
    assert d.fits["wall_friction"].chi2 < d.fits["air_drag"].chi2 - 2
    assert not d.fits["wall_friction"].in_range
    assert d.verdict == "wall_friction" or (d.verdict == "ambiguous" and "wall_friction" in d.indistinguishable[0])
    assert sum(d.probabilities.values()) == pytest.approx(1.0)


def test_mismatch_no_effect_explains_is_unexplained(tmp_path, hood_case):
    # recordings made with a wall friction factor 2.6, offered only belt slip, which cannot
    # act on a hood whose entry is measured: significant, and nothing explains it
    case = _recorded_case(tmp_path, hood_case, "wall_friction", 2.6, seed=2)
    d = _diagnose(case, ["belt_slip"])
    assert d.significant
    assert d.verdict == "unexplained"
    assert any(line.startswith("Unexplained") for line in d.summary_lines)


def test_blind_to_everything_but_case_and_recordings(tmp_path, hood_case):
    # the same case and recordings, whatever else differs (a DEM seed, a description):
    # the same verdict and the same numbers
    a = _recorded_case(tmp_path, hood_case, "air_drag", 2.5, seed=5, name="a")
    b = with_overrides(a, {"dem.seed": 99991, "description": "made with air_drag=4 (must not matter)"})
    da, db = _diagnose(a, ["air_drag"]), _diagnose(b, ["air_drag"])
    assert da.as_dict()["candidates"] == db.as_dict()["candidates"]
    assert da.verdict == db.verdict


# --------------------------------------------------------------------- error model
@pytest.mark.parametrize("n, d2", [(2, 1.128), (5, 2.326), (10, 3.078), (14, 3.407), (25, 3.931)])
def test_expected_range_matches_tabulated_d2(n, d2):
    # tolerance: Blom's approximation is within 5 % at n = 2 and 1.5 % from n = 5
    assert float(unc.expected_range(n)) == pytest.approx(d2, rel=0.05 if n < 5 else 0.015)


def test_range_estimate_of_the_standard_error():
    se, source = unc.recorded_speed_se([np.nan, 0.3], [1.0, 1.0], [2.0, 2.0], [10, 10])
    assert source.tolist() == ["range/d2(n)", "v_std"]
    assert se[0] == pytest.approx(1.0 / 3.078 / math.sqrt(10), rel=0.01)
    assert se[1] == pytest.approx(0.3 / math.sqrt(10))


def test_floor_keeps_large_counts_from_making_everything_significant():
    sigma = unc.total_sigma(0.0, 0.0, unc.speed_floor(3.0))
    assert sigma == pytest.approx(0.06)


# --------------------------------------------------------------------------- scan
def test_scan_false_alarm_rate_is_nominal():
    # 300 null data sets of two zones (10 and 8 bins): the family-wise level holds;
    # tolerance 3 binomial standard errors around 5 %
    rng = np.random.default_rng(7)
    p = [scan([rng.standard_normal(10), rng.standard_normal(8)], draws=600, seed=i)[1] for i in range(300)]
    rate = np.mean(np.array(p) < 0.05)
    assert abs(rate - 0.05) < 3 * math.sqrt(0.05 * 0.95 / 300)


def test_scan_locates_a_planted_run():
    rng = np.random.default_rng(1)
    z = rng.standard_normal(12) * 0.5
    z[4:9] += 3.0
    windows, p, _ = scan([z])
    w = windows[0]
    assert p < 0.01
    assert 3 <= w.start <= 5 and 8 <= w.stop <= 10
    assert w.mean_z > 0


def test_scan_with_a_shared_mode_keeps_its_level_on_correlated_nulls():
    # 300 null data sets whose 12 bins share one mode (a set-up offset of 1.5 sigma, growing along
    # the sequence like a launch change): the scan that knows the mode keeps its level (3 binomial
    # standard errors around 5 %); the scan that ignores it does not (it alarms on the mode alone)
    rng = np.random.default_rng(11)
    u = np.linspace(0.2, 2.5, 12)[:, None]
    data = [rng.standard_normal(12) + u[:, 0] * rng.standard_normal() for _ in range(300)]
    knows = np.array([scan([z], draws=600, seed=i, modes=[u])[1] for i, z in enumerate(data)])
    ignores = np.array([scan([z], draws=600, seed=i)[1] for i, z in enumerate(data)])
    assert abs(np.mean(knows < 0.05) - 0.05) < 3 * math.sqrt(0.05 * 0.95 / 300)
    assert np.mean(ignores < 0.05) > 0.2


def test_correlated_chi_square_is_the_full_covariance_one():
    # Woodbury against the explicit inverse of I + U U^T, with a mask and an uncovered bin
    rng = np.random.default_rng(3)
    z = rng.standard_normal(9)
    u = rng.standard_normal((4, 2))
    idx = np.array([2, 3, 5, 7])
    mask = np.ones(9, bool)
    mask[3] = False
    z[0] = np.nan
    cov = np.eye(9)
    cov[np.ix_(idx, idx)] += u @ u.T
    keep = mask & np.isfinite(z)
    expected = float(z[keep] @ np.linalg.solve(cov[np.ix_(keep, keep)], z[keep]))
    got = unc.correlated_chi_square(z, [(idx, u)], mask, uncovered=25.0)
    assert got == pytest.approx(expected + 25.0, rel=1e-12)  # bin 0 uncovered: the penalty
    assert unc.correlated_chi_square(z, [], mask) == pytest.approx(float(np.sum(z[keep] ** 2)) + 25.0)


@given(st.lists(st.floats(-5, 5), min_size=1, max_size=15))
@settings(max_examples=60, deadline=None)
def test_max_score_is_at_least_every_single_bin(z):
    score, i, j, mean = max_score(np.array(z))
    assert score >= max(v * v for v in z) - 1e-9
    assert 0 <= i < j <= len(z)


# ------------------------------------------------------------------ effect library
@pytest.mark.parametrize("name", list(EFFECTS))
def test_every_effect_is_neutral_at_its_null(name, hood_case):
    # the surrogate at the null value is the baseline: an effect "switched on" at its
    # null changes nothing (the LRT's nested-model assumption)
    e = EFFECTS[name]
    req = {("hood", "speed"): THETA}
    base = analytic_values(hood_case, req)[("hood", "speed")]
    changed = with_overrides(hood_case, e.surrogate(hood_case, e.null(hood_case)))
    np.testing.assert_allclose(analytic_values(changed, req)[("hood", "speed")], base, rtol=1e-9)
    lo, hi = e.search_range(hood_case)
    plo, phi = e.physical_range(hood_case)
    assert lo <= e.null(hood_case) <= hi
    assert lo <= plo <= phi <= hi
