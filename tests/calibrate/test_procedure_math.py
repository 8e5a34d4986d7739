"""The calibration maths: interpolation, least-squares fits, inversion, sensitivity,
the uncertainty-weighted combination.  Property tests state the invariants the
paper's procedure relies on."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from chutecli.calibrate.procedure import (
    analyse_quantity,
    bracket_values,
    check_parameter,
    combine_estimates,
    fit_response,
    solve_parameter,
)
from chutecli.errors import CaseError
from chutecli.spec.loader import load_case
from tests.conftest import CASES

SLUMP = CASES / "calibration" / "uow_pellets_slump.yaml"

values = st.floats(min_value=0.01, max_value=10.0, allow_nan=False)
params = st.floats(min_value=0.0, max_value=1.0, allow_nan=False)


def test_two_runs_interpolate_linearly_as_the_paper_did():
    # heap diameter 0.30 m at 0 % and 0.20 m at 100 % restraint, measured 0.237 m: 63 %
    fit = fit_response([0.0, 1.0], [0.30, 0.20])
    assert fit.kind == "interpolation"
    p, inside = solve_parameter(fit, 0.237)
    assert p == pytest.approx(0.63, abs=1e-12) and inside
    assert fit.slope(0.5) == pytest.approx(-0.1)
    assert fit.change_over_bracket() == pytest.approx(0.1)


def test_auto_fit_kinds():
    # more than two values: straight lines between neighbours (an adaptive bracket's samples)
    assert fit_response([0, 0.5, 1], [1, 2, 3.5]).kind == "local"
    assert fit_response([0, 0.3, 0.6, 1], [1, 2, 3.5, 3.9]).kind == "local"
    assert fit_response([0, 0.5, 1], [1, 2, 3.5], "linear").kind == "linear"
    assert fit_response([0, 0.5, 1], [1, 2, 3.5], "quadratic").kind == "quadratic"
    with pytest.raises(ValueError):
        fit_response([0, 1], [1, 2], "quadratic")
    with pytest.raises(ValueError):
        fit_response([0, 0], [1, 2])
    with pytest.raises(ValueError):
        fit_response([0, 1], [1, float("nan")])


def test_least_squares_line_matches_the_normal_equations():
    p = np.array([0.0, 0.25, 0.5, 1.0])
    q = np.array([0.31, 0.27, 0.26, 0.20])
    fit = fit_response(p, q, "linear")
    a = np.vstack([p, np.ones_like(p)]).T
    slope, intercept = np.linalg.lstsq(a, q, rcond=None)[0]
    assert fit.coefficients == pytest.approx((slope, intercept), rel=1e-10)
    assert fit.residual_rms == pytest.approx(np.sqrt(np.mean((q - a @ [slope, intercept]) ** 2)), rel=1e-10)


def test_quadratic_root_inside_the_bracket_and_extrapolation_flagged():
    # q = 1 + p^2 on [0, 1]: q = 1.25 at p = 0.5 (the root -0.5 lies outside)
    fit = fit_response([0, 0.25, 0.5, 1.0], [1.0, 1.0625, 1.25, 2.0], "quadratic")
    p, inside = solve_parameter(fit, 1.25)
    assert p == pytest.approx(0.5, abs=1e-9) and inside
    # the vertex sits at the bracket's end: the change over the bracket is 1
    assert fit.change_over_bracket() == pytest.approx(1.0, abs=1e-9)
    # beyond the simulated range: the nearest real root, flagged outside
    p, inside = solve_parameter(fit, 2.44)
    assert p == pytest.approx(1.2, abs=1e-9) and not inside
    # never reached: no root
    assert solve_parameter(fit, 0.5) == (None, False)


def test_flat_response_cannot_be_inverted():
    assert solve_parameter(fit_response([0, 1], [0.2, 0.2]), 0.25) == (None, False)


def test_combine_is_inverse_variance_weighted():
    p, s = combine_estimates([0.6, 0.7], [0.1, 0.2])
    assert p == pytest.approx((0.6 / 0.01 + 0.7 / 0.04) / (1 / 0.01 + 1 / 0.04))
    assert s == pytest.approx(1 / math.sqrt(1 / 0.01 + 1 / 0.04))
    with pytest.raises(ValueError):
        combine_estimates([0.5], [0.0])


def test_insensitive_quantity_is_flagged_and_left_out():
    # heap time 1.00 s at 0 % and 1.02 s at 100 %, measured to ±0.05 s: cannot tell
    res = analyse_quantity("heap_time_s", 1.01, 0.05, [0.0, 1.0], [1.00, 1.02])
    assert not res.determinable and "cannot determine" in res.note
    assert res.sensitivity == pytest.approx(0.02)
    res = analyse_quantity("heap_diameter_m", 0.237, 0.005, [0.0, 1.0], [0.30, 0.20])
    assert res.determinable and res.parameter == pytest.approx(0.63)
    # parameter uncertainty: measurement uncertainty over the sensitivity
    assert res.parameter_uncertainty == pytest.approx(0.005 / 0.1)


def test_missing_simulation_is_reported():
    res = analyse_quantity("discharge_time_s", 1.0, 0.05, [0.0, 1.0], [float("nan"), 1.1])
    assert res.fit is None and "fewer than two" in res.note


@given(p0=params, p1=params, q0=values, q1=values, pick=st.sampled_from([0, 1]))
def test_measured_equal_to_a_bracket_run_returns_that_bracket_value(p0, p1, q0, q1, pick):
    assume(abs(p1 - p0) > 1e-3 and abs(q1 - q0) > 1e-3)
    fit = fit_response([p0, p1], [q0, q1])
    target_p, target_q = (p0, q0) if pick == 0 else (p1, q1)
    p, inside = solve_parameter(fit, target_q)
    assert inside and p == pytest.approx(target_p, abs=1e-9)


@given(q0=values, q1=values, t=st.floats(min_value=0.0, max_value=1.0))
def test_interpolated_parameter_is_monotone_in_the_measurement(q0, q1, t):
    """Between the two runs, a larger measured value moves the parameter the same way the
    simulated quantity moves with it (monotone), and stays inside the bracket."""
    assume(abs(q1 - q0) > 1e-3)
    fit = fit_response([0.0, 1.0], [q0, q1])
    m1 = q0 + t * (q1 - q0)
    m2 = q0 + min(1.0, t + 0.1) * (q1 - q0)
    p1, in1 = solve_parameter(fit, m1)
    p2, in2 = solve_parameter(fit, m2)
    assert in1 and in2
    assert p2 >= p1 - 1e-12
    assert p1 == pytest.approx(t, abs=1e-9)


@settings(max_examples=50)
@given(a=st.floats(min_value=-2, max_value=2), b=st.floats(min_value=-2, max_value=2),
       c=st.floats(min_value=-2, max_value=2), p=params)
def test_quadratic_fit_inverts_its_own_values(a, b, c, p):
    """A parabola sampled at four points is fitted exactly; solving for its value at p
    inside the bracket gives back a parameter where the parabola takes that value."""
    grid = np.array([0.0, 0.3, 0.7, 1.0])
    q = a * grid**2 + b * grid + c
    fit = fit_response(grid, q, "quadratic")
    assume(abs(fit.slope(p)) > 1e-2)
    target = a * p**2 + b * p + c
    root, inside = solve_parameter(fit, target)
    assert inside
    assert fit(root) == pytest.approx(target, abs=1e-8)


@given(est=st.lists(params, min_size=1, max_size=5), s=st.lists(st.floats(0.01, 1.0), min_size=5, max_size=5))
def test_combined_value_lies_between_the_estimates(est, s):
    p, sigma = combine_estimates(est, s[: len(est)])
    assert min(est) - 1e-12 <= p <= max(est) + 1e-12
    assert sigma <= min(s[: len(est)]) + 1e-12  # more estimates never make it less certain


def test_parameters_and_brackets():
    case = load_case(SLUMP)
    assert check_parameter(case, "material.restraint") == (0.0, 1.0)
    assert check_parameter(case, "liners.acrylic.wall_friction") == (0.0, 1.5)
    assert bracket_values(case, "material.restraint", None) == [0.0, 1.0]
    assert bracket_values(case, "material.particle_friction", [0.5, 0.2, 0.9]) == [0.2, 0.5, 0.9]
    with pytest.raises(CaseError) as info:
        check_parameter(case, "liners.glass.wall_friction")
    assert info.value.key == "liners.glass.wall_friction" and "unknown liner" in info.value.message
    with pytest.raises(CaseError) as info:
        check_parameter(case, "material.bulk_density_kgm3")
    assert info.value.key == "material.bulk_density_kgm3"
    with pytest.raises(CaseError) as info:
        bracket_values(case, "material.particle_friction", None)
    assert "--values" in info.value.message
    with pytest.raises(CaseError) as info:
        bracket_values(case, "material.restraint", [0.0, 1.2])
    assert info.value.key == "material.restraint" and "0..1" in info.value.message
    with pytest.raises(CaseError):
        bracket_values(case, "material.restraint", [0.5, 0.5])


# --------------------------------------------------------------------------- replicates, adaptive bracket (issue 14)
def test_replicate_means_and_pooled_spread():
    from chutecli.calibrate.procedure import replicate_means

    ps, means, counts, spread, dof = replicate_means([0, 0, 0, 1, 1, 2], [1, 2, 3, 5, 7, None])
    assert ps == [0, 1] and means == [2, 6] and counts == [3, 2]
    # pooled: (1 + 0 + 1 + 1 + 1) / (2 + 1) = 4/3
    assert spread == pytest.approx(math.sqrt(4 / 3)) and dof == 3
    assert replicate_means([0, 1], [1, 2])[3:] == (0.0, 0)


def test_spread_enters_the_uncertainty_and_the_flag():
    """σ² = u² + s² (1 + 1/n): a quantity whose change over the bracket is larger than its
    measurement uncertainty but not than its run-to-run spread cannot determine it."""
    p = [0, 0, 0, 1, 1, 1]
    q = analyse_quantity("heap_height_m", 0.02, 0.001, p, [0.018, 0.022, 0.020, 0.021, 0.025, 0.023], "auto")
    assert q.run_spread == pytest.approx(0.002) and q.spread_dof == 4 and q.n_runs == 3
    assert q.total_uncertainty == pytest.approx(math.sqrt(0.001**2 + 0.002**2 * (1 + 1 / 3)))
    assert q.change_over_bracket == pytest.approx(0.003)
    assert q.determinable and q.parameter_uncertainty == pytest.approx(q.total_uncertainty / 0.003)
    noisy = analyse_quantity("heap_height_m", 0.02, 0.001, p, [0.015, 0.025, 0.020, 0.018, 0.028, 0.023], "auto")
    assert not noisy.determinable and "run-to-run spread" in noisy.note


def test_local_fit_crossings_ambiguity_and_extrapolation():
    from chutecli.calibrate.procedure import LocalFit

    fit = fit_response([0, 0.25, 0.5], [0.0, 0.232, 0.203])
    assert isinstance(fit, LocalFit)
    assert fit.slope(0.1) == pytest.approx(0.928) and fit.slope(0.4) == pytest.approx(-0.116)
    assert fit.crossings(0.21) == pytest.approx([0.21 / 0.928, 0.25 + 0.022 / 0.116])
    q = analyse_quantity("heap_diameter_m", 0.21, 0.005, [0, 0.25, 0.5], [0.0, 0.232, 0.203])
    assert not q.determinable and "uniquely" in q.note and len(q.ambiguous) == 2
    # one crossing, but the falling branch comes within the uncertainty (0.2055 vs 0.2028 ± 0.005):
    # still ambiguous - the recovery study's slump at 0.4 (docs/calibration.md#recovery)
    q = analyse_quantity("heap_diameter_m", 0.2028, 0.005, [0, 0.125, 0.25, 0.5], [0.0, 0.2168, 0.2144, 0.2055])
    assert len(fit_response([0, 0.125, 0.25, 0.5], [0.0, 0.2168, 0.2144, 0.2055]).crossings(0.2028)) == 1
    assert not q.determinable and len(q.ambiguous) == 2 and q.ambiguous[1] > 0.4
    # a monotone response: one stretch, determinable
    q = analyse_quantity("heap_height_m", 0.03, 0.0025, [0, 0.25, 0.5], [0.0, 0.0308, 0.0346])
    assert q.determinable and q.ambiguous == []
    p, inside = solve_parameter(fit_response([0, 0.25, 0.5], [1.0, 2.0, 4.0]), 5.0)
    assert not inside and p == pytest.approx(0.5 + 1.0 / 8.0)  # the upper segment extended
    # beyond a peak inside the bracket (the diameter of a slump): no value gives it
    assert solve_parameter(fit_response([0, 0.125, 0.25, 0.5], [0.0, 0.217, 0.214, 0.205]), 0.235) == (None, False)
    # below the lower end, the response falling towards it: extended below the bracket
    p, inside = solve_parameter(fit_response([0.125, 0.25, 0.5], [3.7, 9.4, 13.9]), 0.86)
    assert not inside and p == pytest.approx(0.125 - (3.7 - 0.86) / ((9.4 - 3.7) / 0.125))


def test_correlated_combination():
    from chutecli.calibrate.procedure import combine_correlated

    p, s = combine_correlated([0.2, 0.3], [0.05, 0.1], np.diag([0.05**2, 0.1**2]))
    assert (p, s) == pytest.approx(combine_estimates([0.2, 0.3], [0.05, 0.1]))
    # fully correlated errors: no gain from the second estimate, s = the weighted mean of the sigmas
    full = np.outer([0.05, 0.1], [0.05, 0.1])
    w = np.array([1 / 0.05**2, 1 / 0.1**2]) / (1 / 0.05**2 + 1 / 0.1**2)
    assert combine_correlated([0.2, 0.3], [0.05, 0.1], full)[1] == pytest.approx(float(w @ [0.05, 0.1]))


def test_coverage_factor_and_seeds():
    from chutecli.calibrate.procedure import coverage_factor, replicate_seed

    assert coverage_factor(0) == pytest.approx(1.959964, rel=1e-6)
    assert coverage_factor(10) == pytest.approx(2.228139, rel=1e-6)  # Student's t, 97.5 %, 10 dof
    assert replicate_seed(32452843, 0) == 32452843
    seeds = [replicate_seed(2**31 - 1002, i) for i in range(5)]
    assert len(set(seeds)) == 5 and all(10_001 <= s <= 2**31 - 1001 for s in seeds)


def test_resolvable_change_per_segment():
    """Two quantities: on a segment, slopes a, b over uncertainties σa, σb resolve
    k / sqrt((a/σa)² + (b/σb)²); a flat segment resolves nothing from that quantity."""
    from chutecli.calibrate.procedure import coverage_factor, resolvable_change

    p = [0, 0.5, 1]
    qa = analyse_quantity("heap_height_m", 0.02, 0.001, p, [0.01, 0.02, 0.02])
    qb = analyse_quantity("heap_diameter_m", 0.2, 0.005, p, [0.25, 0.2, 0.15])
    segs = resolvable_change([qa, qb])
    k = coverage_factor(0)
    assert [s["from"] for s in segs] == [0, 0.5]
    assert segs[0]["smallest_resolvable_change"] == pytest.approx(k / math.hypot(0.02 / 0.001, 0.1 / 0.005))
    assert segs[1]["smallest_resolvable_change"] == pytest.approx(k / (0.1 / 0.005))
    assert segs[1]["by_quantity"]["heap_height_m"] == math.inf


def test_an_estimate_beyond_the_bracket_belongs_to_its_end_segment():
    """Refining and the resolvable change take the end segment next to an estimate that
    lies beyond the bracket (not the best segment elsewhere)."""
    from chutecli.calibrate.procedure import _segment_at

    segs = [{"from": 0, "to": 0.25}, {"from": 0.25, "to": 0.5}]
    assert _segment_at(segs, 0.53) is segs[1] and _segment_at(segs, -0.1) is segs[0]
    assert _segment_at(segs, 0.1) is segs[0] and _segment_at(segs, 0.3) is segs[1]


def test_interpolation_bound_holds_a_convex_response_and_vanishes_on_a_line():
    """q = 1/p (a spread radius's run-out) sampled at 0.0625, 0.125, 0.25, 0.5: the chord
    through 0.0625 and 0.125 answers 0.109 for the value at p = 0.1; the bound from the
    neighbouring chord (0.125-0.25 extended, clipped to the segment) reaches back to 0.0625
    and so holds the true 0.1.  On a straight response the chords agree: no term."""
    from chutecli.calibrate.procedure import interpolation_bound

    ps = [0.0625, 0.125, 0.25, 0.5]
    fit = fit_response(ps, [1 / p for p in ps])
    p_lin, inside = solve_parameter(fit, 10.0)
    assert inside and p_lin == pytest.approx(0.0625 + 6 / 8 * 0.0625, rel=1e-12)
    w = interpolation_bound(fit, 10.0, p_lin)
    assert w == pytest.approx(p_lin - 0.0625, rel=1e-12)
    assert p_lin - w <= 0.1 <= p_lin + w
    line = fit_response(ps, [3 - 2 * p for p in ps])
    p_line, _ = solve_parameter(line, 2.6)
    assert interpolation_bound(line, 2.6, p_line) == pytest.approx(0.0, abs=1e-12)
    assert interpolation_bound(fit, 20.0, 0.03) == 0.0  # beyond the bracket: flagged as extrapolated instead


def test_unresolved_stretches_merge_neighbouring_segments_above_a_tenth_of_the_span():
    from chutecli.calibrate.procedure import unresolved_stretches

    segments = [{"from": a, "to": b, "smallest_resolvable_change": r}
                for a, b, r in ((0, 0.125, 0.01), (0.125, 0.25, 0.03), (0.25, 0.375, 0.2), (0.375, 0.5, 0.3))]
    out = unresolved_stretches(segments, span=0.5)
    assert out == [{"from": 0.25, "to": 0.5, "smallest_resolvable_change": 0.2, "target": 0.05,
                    "segments": [[0.25, 0.375, 0.2], [0.375, 0.5, 0.3]]}]
    everywhere = unresolved_stretches(segments, span=0.5, share=0.01)
    assert len(everywhere) == 1 and (everywhere[0]["from"], everywhere[0]["to"]) == (0, 0.5)
    assert everywhere[0]["smallest_resolvable_change"] == 0.01 and len(everywhere[0]["segments"]) == 4
    assert unresolved_stretches(segments, span=0.5, share=1.0) == []


def test_a_response_reaching_the_measurement_twice_within_one_noisy_stretch_is_ambiguous():
    """A slump's diameter: 0 without a heap, then 217 mm, falling slowly to 205 mm.  A
    measured 210 mm is reached on the steep rise (0.121) and again at 0.41; within the
    noise the whole of 0.12-0.5 agrees, so the steep crossing's tiny uncertainty would be
    a false precision: the quantity determines nothing uniquely."""
    from chutecli.calibrate.procedure import analyse_quantity

    ps = [0.0, 0.125, 0.25, 0.375, 0.5]
    res = analyse_quantity("heap_diameter_m", 0.21, 0.005, ps, [0.0, 0.2168, 0.2144, 0.2119, 0.2055])
    assert not res.determinable and "uniquely" in res.note and len(res.ambiguous) == 2


def test_parameter_uncertainty_covers_the_stretch_the_measurement_allows():
    """On a straight response the stretch within σ is p ± σ/|slope| (the uncertainty stays
    that); where the response flattens beside the crossing the stretch is wider, and so is
    the uncertainty."""
    from chutecli.calibrate.procedure import analyse_quantity, consistent_stretch

    ps = [0.0, 0.25, 0.5]
    straight = analyse_quantity("heap_height_m", 0.02, 0.001, ps, [0.01, 0.02, 0.03])
    assert straight.parameter == pytest.approx(0.25) and straight.parameter_uncertainty == pytest.approx(0.025, rel=1e-3)
    # steep to 0.25 (slope 0.12: σ/|slope| = 0.008), then flat within σ of 0.0295 to 0.5
    flat = analyse_quantity("heap_height_m", 0.0295, 0.001, ps, [0.0, 0.030, 0.0305])
    assert flat.parameter == pytest.approx(0.0295 / 0.12, rel=1e-9)
    lo, hi = consistent_stretch(flat.fit, 0.0295, 0.001, flat.parameter)
    assert hi == pytest.approx(0.5) and lo == pytest.approx(0.0285 / 0.12, abs=1e-3)
    # the stretch's half-width replaces σ/|slope|; the straight line's own error comes on top
    assert flat.parameter_uncertainty == pytest.approx(math.hypot(0.5 * (hi - lo), flat.interpolation_uncertainty), rel=1e-9)
    assert flat.parameter_uncertainty > 10 * 0.001 / 0.12


def test_consistency_chi_square_of_agreeing_and_disagreeing_estimates():
    """Three independent estimates with sigma 0.1: the chi-square about their mean is
    sum ((x - mean) / sigma)^2 on 2 degrees of freedom; values one sigma apart agree
    (p = exp(-chi2/2) for 2 dof), one standing 0.6 away (the hopper's angle of repose in the
    recovery study, 1.09 against 0.40 and 0.47) does not."""
    from chutecli.calibrate.procedure import consistency

    cov = np.diag([0.1**2] * 3)
    chi2, dof, p = consistency([0.4, 0.5, 0.45], cov)
    assert dof == 2
    assert chi2 == pytest.approx(((0.05 / 0.1) ** 2) * 2)
    assert p == pytest.approx(math.exp(-chi2 / 2))
    assert p > 0.05
    chi2, _, p = consistency([0.4, 0.47, 1.09], cov)
    assert p < 0.05
    # an error shared by every estimate moves them together and leaves their disagreement as it was
    shared = cov + 0.2**2 * np.ones((3, 3))
    assert consistency([0.4, 0.5, 0.45], shared)[0] == pytest.approx(consistency([0.4, 0.5, 0.45], cov)[0])
    # one estimate: nothing to disagree with
    assert consistency([0.3], np.array([[0.01]])) == (0.0, 0, 1.0)
    with pytest.raises(ValueError):
        consistency([0.3, 0.4], np.eye(3))
