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


def test_edge_extension_adds_one_span_beyond_the_emulator_edge_the_fit_stopped_at():
    """The decision on the proof's recorded case (cases/diagnose/results/proof_hard/runs.csv, belt_slip
    0.8, seed 1): one DEM value at the screening's 0.907 besides the null 1.0, so the emulator reached
    0.907 - 0.25 x 0.093 = 0.884 and the refit stopped there (recorded value 0.8841, interval
    0.8841-0.949). The extension runs one span (0.093) beyond 0.907: 0.814."""
    from chutecli.analysis.resolve import EXTRAPOLATION_SHARE, edge_extension

    xs = [1.0, 0.907287]
    lo = 0.907287 - EXTRAPOLATION_SHARE * (1.0 - 0.907287)
    assert lo == pytest.approx(0.88411, abs=1e-4)
    x = edge_extension(xs, lo, (lo, 1.0), (0.5, 1.0))
    assert x == pytest.approx(0.907287 - (1.0 - 0.907287))
    # the same at the upper end (wall friction fitted past its values 1.0, 1.3, 1.45)
    xs = [1.0, 1.3, 1.45]
    hi = 1.45 + EXTRAPOLATION_SHARE * 0.45
    assert edge_extension(xs, hi, (0.8875, hi), (0.2, 3.0)) == pytest.approx(1.9)
    # inside the window: nothing to add
    assert edge_extension(xs, 1.3, (0.8875, hi), (0.2, 3.0)) is None
    assert edge_extension(xs, hi - 0.02 * (hi - 0.8875), (0.8875, hi), (0.2, 3.0)) is None


def test_edge_extension_is_clipped_to_the_search_range_and_not_run_at_its_end():
    from chutecli.analysis.resolve import edge_extension

    # the emulator would reach past the search range's top: clipped to it
    assert edge_extension([0.4, 1.4], 1.65, (0.15, 1.65), (0.0, 2.0)) == pytest.approx(2.0)
    # the fit stopped at the search range's own end (slip 1.0 = no slip; K_v 2): nothing beyond to run
    assert edge_extension([1.0, 0.907, 0.86], 1.0, (0.825, 1.0), (0.5, 1.0)) is None
    assert edge_extension([0.4, 1.6, 2.0], 2.0, (0.1, 2.0), (0.0, 2.0)) is None
    # a value already run is not run again; no span, no emulator
    assert edge_extension([0.0, 2.0], 0.0, (0.0, 2.5), (0.0, 2.0)) is None
    assert edge_extension([1.0], 1.0, (1.0, 1.0), (0.2, 3.0)) is None


def test_run_resolve_adds_the_edge_value_once_for_every_operating_point(tmp_path, monkeypatch):
    """The wiring of the extension round (DEM replaced by a record of what would run): a refit at
    its emulator's edge gets one run per operating point at the decided value, named after the
    effect's next run number, written into resolve_plan.json; the stage is refitted once and not
    extended again (EXTEND_ROUNDS = 1), even when the refit stays at the edge."""
    import json

    from chutecli.analysis import resolve
    from chutecli.analysis.diagnosis import diagnose, operating_points
    from chutecli.spec.loader import load_case
    from chutecli.spec.recordings import load_recordings
    from tests.conftest import CASES

    cases = [load_case(CASES / f) for f in ("uow_hood_2mps_5tph.yaml", "uow_hood_2mps_28tph.yaml")]
    d = diagnose(operating_points(cases, [load_recordings(c) for c in cases], [None, None]))
    assert d.significant
    executed = []
    monkeypatch.setattr(resolve, "_execute", lambda d, out, runs, to_run, *a, **k: executed.append(
        [(r.effect, r.value, r.op, r.run_id) for r in to_run]))
    calls = []

    def fake_collect(d, out):
        calls.append(json.loads((out / resolve.PLAN).read_text()))
        return {"verdict": "air_drag", "candidates": [], "edge_extension":
                [{"effect": "air_drag", "value": 3.5, "fit": 2.9}]}  # still at the edge after the round

    monkeypatch.setattr(resolve, "collect_resolve", fake_collect)
    r = resolve.run_resolve(d, tmp_path / "resolve", profile=None, top=2, points=2)
    assert len(executed) == 2 and len(calls) == 2  # the first round, then one extension round only
    first = executed[0]
    k = 1 + sum(1 for e, _, op, _ in first if e == "air_drag" and op == d.ops[0].index)
    assert executed[1] == [("air_drag", 3.5, op.index, f"air_drag_{k}") for op in d.ops]
    assert [w["value"] for w in calls[1]["extended"]] == [3.5] and calls[0]["extended"] == []
    assert {x["run_id"] for x in calls[1]["runs"]} >= {f"air_drag_{k}"}
    assert r["extended"][0]["effect"] == "air_drag" and r["extended"][0]["round"] == 1
