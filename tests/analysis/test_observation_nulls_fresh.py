"""The pre-registered fresh observation nulls (cases/observe/results/fresh_preregistration.md): the
recorded verdicts in nulls_fresh.md are what the pre-registered criteria give on the recorded
readings (nulls_fresh.csv, written by ``benchmarks/observation_nulls.py --set fresh`` from real DEM
runs), the definition they were judged with is still the frozen one, and the criteria's boundary is
where the pre-registration puts it."""

from __future__ import annotations

import pandas as pd

from benchmarks.observation_nulls import (FRESH_RUNS, FRESH_SEEDS, FROZEN_SETUP, FROZEN_WIDTH_FLOOR_M,
                                          fresh_criteria)
from chutecli.analysis import uncertainty as unc
from tests.conftest import ROOT

RESULTS = ROOT / "cases" / "observe" / "results"


def test_recorded_fresh_verdicts_are_the_pre_registered_criteria_on_the_recorded_readings():
    # "null" is an expectation here, not a missing value
    frame = pd.read_csv(RESULTS / "nulls_fresh.csv", keep_default_na=False, na_values=["", "nan", "NaN"])
    recorded = (RESULTS / "nulls_fresh.md").read_text()
    assert set(frame.truth) <= set(FRESH_RUNS)
    assert (frame.groupby(["setup_term", "truth"]).seed.nunique() == FRESH_SEEDS).all()
    for line in fresh_criteria(frame):
        assert line in recorded


def test_the_error_model_is_still_the_frozen_definition():
    # the fresh set was judged with these; a changed term would need another fresh set
    setup = unc.structural_terms()["structural"]["setup"]
    assert {k: setup[k] for k in FROZEN_SETUP} == FROZEN_SETUP
    assert unc.ENVELOPE_WIDTH_FLOOR_M == FROZEN_WIDTH_FLOOR_M


def _frame(mismatching_runs: int, runs: int = 15) -> pd.DataFrame:
    """Scan p-values of `runs` null runs x 3 readings, the first `mismatching_runs` mismatching in
    2 of their 3 readings (a scoring boundary, not a result)."""
    rows = []
    for r in range(runs):
        for seed in range(1, FRESH_SEEDS + 1):
            p = 0.01 if r < mismatching_runs and seed <= 2 else 0.5
            rows.append({"setup_term": "recorded", "truth": f"run{r}", "expected": "null", "seed": seed,
                         "z_centre_scan_p": p, "z_width_scan_p": 0.5, "verdict": "none"})
    return pd.DataFrame(rows)


def test_two_mismatching_runs_of_fifteen_pass_three_fail():
    # Wilson 95 % lower limit: 2 of 15 runs 3.7 % and 4 of 45 readings 3.5 % (<= 5 %): pass;
    # 3 of 15 runs 7.0 %: fail (the pre-registration's example said "at most 1", an arithmetic slip
    # noted in docs/observation-model.md; the rule is the lower limit, and the result meets both)
    assert "**C1 centre line: PASS**" in "\n".join(fresh_criteria(_frame(2)))
    assert "**C1 centre line: FAIL**" in "\n".join(fresh_criteria(_frame(3)))
