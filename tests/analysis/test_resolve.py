"""The resolve stage's pure parts: which candidates, which DEM values, the emulator (the DEM
runs themselves are tested for real in tests/dem/test_diagnose_proof_smoke.py)."""

from __future__ import annotations

import numpy as np
import pytest

from chutecli.analysis.diagnosis import EffectFit
from chutecli.analysis.resolve import Emulator, resolve_values


def _fit(value, null=1.0, lo=0.2, hi=3.0):
    return EffectFit("wall_friction", "f", "-", True, null_value=null, value=value, search_range=(lo, hi))


def test_resolve_values_span_the_fit_from_the_null_and_stay_in_range():
    assert resolve_values(_fit(1.4), 1) == [1.4]
    assert resolve_values(_fit(1.4), 2) == pytest.approx([1.4, 1.6])
    assert resolve_values(_fit(0.6), 3) == pytest.approx([0.6, 0.4, 0.2])
    # clipped at the search bound, duplicates dropped
    assert resolve_values(_fit(2.8), 3) == pytest.approx([2.8, 3.0])


def test_emulator_is_exact_for_lines_and_parabolas_and_knows_its_range():
    x = np.array([0.0, 1.0])
    y = np.array([[1.0, 2.0, np.nan], [3.0, 2.5, 1.0]])
    em = Emulator(x, y)
    assert em.kind == "linear"
    assert em(0.5)[:2] == pytest.approx([2.0, 2.25])
    assert em.covered.tolist() == [True, True, False]  # a bin one run does not reach
    assert (em.lo, em.hi) == pytest.approx((-0.25, 1.25))
    x3 = np.array([0.0, 1.0, 2.0])
    q = Emulator(x3, np.array([[v * v - v + 2.0] for v in x3]))
    assert q.kind == "quadratic" and q(1.5)[0] == pytest.approx(1.5**2 - 1.5 + 2.0)


def test_refit_on_an_emulator_recovers_the_value_its_responses_were_made_with():
    """The refit of the resolve stage (held-out groups and all) on a line through two responses
    made by the analytic surrogate (not DEM: this checks the refit, not DEM behaviour) of Table 2
    with air drag concealed at strength 1: the fit returns the value the responses put in (to a
    profile grid step), a lower chi-square than the baseline, and held-out RMSEs."""
    from chutecli.analysis.diagnosis import Predictor, diagnose, operating_points
    from chutecli.analysis.resolve import _fit_on_emulator, dem_sigma
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings
    from tests.conftest import CASES

    cases = [load_case(CASES / f) for f in ("uow_hood_2mps_5tph.yaml", "uow_hood_2mps_28tph.yaml")]
    d = diagnose(operating_points(cases, [load_recordings(c) for c in cases], [None, None]), ["air_drag"])
    predict = Predictor(d.ops, d.obs)
    base, drag = predict({"air_drag": 0.0}), predict({"air_drag": 2.0})
    em = Emulator(np.array([0.0, 2.0]), np.vstack([base, drag]))
    truth = 0.5 * (base + drag)  # the emulator's own response at strength 1
    obs = d.obs.assign(observed=truth)
    d.obs = obs
    mask = np.isfinite(base) & np.isfinite(drag)
    fit = _fit_on_emulator(d, "air_drag", em, mask, base, dem_sigma(d))
    step = (fit["range"][1] - fit["range"][0]) / 400
    assert fit["value"] == pytest.approx(1.0, abs=step)
    assert fit["chi2"] < fit["chi2_baseline"]
    assert np.isfinite(fit["heldout_rmse_before"]) and fit["heldout_rmse_after"] < fit["heldout_rmse_before"]
