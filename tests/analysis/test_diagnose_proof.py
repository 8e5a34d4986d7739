"""Bookkeeping of the proof runner (benchmarks/diagnose_proof.py): confusion matrix, false
alarms, recovered values, from hand-written records (no DEM, no diagnosis run)."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks.diagnose_proof import (
    Job,
    Record,
    ambiguous_group,
    confusion,
    false_alarms,
    markdown,
    plan,
    power_curve,
    record_from_diagnosis,
    records_from_csv,
    scores,
    screening_view,
    strength_80,
    wilson_interval,
    _run_row,
    _write_csv,
)
from chutecli.spec.loader import load_case
from tests.conftest import CASES

EFFECTS = ["air_drag", "wall_friction", "belt_slip"]


def _records() -> list[Record]:
    r = [
        Record("c", "air_drag", "air_drag", value=1.0, recovered=1.1, interval=[0.8, 1.4]),
        Record("c", "air_drag", "ambiguous", group=["air_drag", "wall_friction"], value=1.0, recovered=2.0,
               interval=[1.5, 2.5]),
        Record("c", "air_drag", "none", value=1.0),
        Record("c", "wall_friction", "ambiguous", group=["air_drag", "belt_slip"], value=1.3),
        Record("c", "wall_friction", "belt_slip", value=1.3),
        Record("c", "wall_friction", "failed", value=1.3, error="chute diagnose exited 2"),
        Record("c", "none", "none"),
        Record("c", "none", "none"),
        Record("c", "none", "ambiguous", group=["belt_slip", "air_drag"]),
        Record("c", "none", "wall_friction"),
        Record("c", "none", "failed"),
        Record("c", "none", "something odd"),
    ]
    return r


def test_confusion_counts_ambiguous_in_total_and_by_truth_in_group():
    rows = {row["truth"]: row for row in confusion(_records(), EFFECTS)}
    assert list(rows) == ["air_drag", "wall_friction", "none"]  # effects in order, nulls last
    a = rows["air_drag"]
    assert (a["air_drag"], a["ambiguous"], a["ambiguous (truth in group)"], a["none"], a["runs"]) == (1, 1, 1, 1, 3)
    w = rows["wall_friction"]
    assert (w["ambiguous"], w["ambiguous (truth in group)"], w["belt_slip"], w["failed"], w["runs"]) == (1, 0, 1, 1, 3)
    n = rows["none"]
    # an unknown verdict counts as failed; "none" is never inside an ambiguous group
    assert (n["none"], n["ambiguous"], n["ambiguous (truth in group)"], n["wall_friction"], n["failed"]) == (2, 1, 0, 1, 2)
    for row in rows.values():
        assert sum(row[c] for c in [*EFFECTS, "none", "ambiguous", "failed"]) == row["runs"]


def test_false_alarms_leave_failed_runs_out():
    fa = false_alarms(_records())
    # 5 nulls that ran (one failed; "something odd" ran but is no "none"): 3 alarms
    assert (fa["nulls"], fa["false_alarms"]) == (5, 3) and fa["rate"] == pytest.approx(0.6)
    lo, hi = fa["wilson95"]
    assert 0.2 < lo < 0.6 < hi < 0.95
    assert false_alarms([])["rate"] is None


def test_wilson_interval_reference_values():
    # 0 of 10: (0, 0.2775); 5 of 10: (0.2366, 0.7634) (Wilson 1927; standard tables)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)


def test_scores_and_recovery():
    s = scores(_records())
    assert set(s) == {"air_drag", "wall_friction"}
    a = s["air_drag"]
    assert (a["named"], a["ambiguous_with_truth"], a["missed"], a["wrong"], a["runs"]) == (1, 1, 1, 0, 3)
    assert a["recovered"] == [1.1, 2.0] and (a["covered"], a["with_interval"]) == (1, 2)
    w = s["wall_friction"]
    assert (w["named"], w["ambiguous_with_truth"], w["wrong"], w["failed"]) == (0, 0, 2, 1)
    text = markdown(_records(), EFFECTS, {"whole proof": 12.0})
    assert "| air_drag | 1 | 0 | 0 | 1 | 1 | 1 | 0 | 0 | 3 |" in text
    assert "False alarms on nulls: 3 of 5 (60 %" in text and "whole proof 12 s" in text


def test_record_from_a_diagnosis_json():
    job = Job("c.yaml", "air_drag", 1.0, 2, Path("x"), diagnose_wall_s=3.0)
    diagnosis = {"verdict": "ambiguous", "indistinguishable": [["belt_slip", "cohesion"], ["wall_friction", "air_drag"]],
                 "candidates": [{"effect": "wall_friction", "value": 1.2, "interval": [1.1, 1.3], "delta_bic": -8},
                                {"effect": "air_drag", "value": 0.9, "interval": [0.6, 1.2], "delta_bic": -7.5}]}
    r = record_from_diagnosis(job, diagnosis)
    assert r.group == ["wall_friction", "air_drag"] and r.truth_in_group
    assert (r.recovered, r.interval, r.delta_bic, r.covered) == (0.9, [0.6, 1.2], -7.5, True)
    assert r.diagnose_wall_s == 3.0
    assert ambiguous_group("air_drag", [["belt_slip"]]) == ["belt_slip"] and ambiguous_group("x", []) is None
    failed = record_from_diagnosis(Job("c.yaml", "none", None, 101, Path("y"), error="no such command"), None)
    assert failed.verdict == "failed" and failed.error == "no such command"
    named = record_from_diagnosis(job, {"verdict": "air_drag", "candidates": [], "indistinguishable": []})
    assert named.verdict == "air_drag" and named.recovered is None and named.group is None


def test_plan_seeds_and_cheap_nulls(tmp_path):
    case = load_case(CASES / "diagnose" / "smoke_transfer.yaml")
    jobs = plan(Path("c.yaml"), case, tmp_path, ["air_drag"], {"air_drag": lambda c: 1.0}, seeds=2, nulls=3,
                null_dem_runs=1)
    assert [(j.truth, j.seed) for j in jobs] == [("air_drag", 1), ("air_drag", 2), ("none", 101), ("none", 102),
                                                 ("none", 103)]
    assert [j.dem_from for j in jobs[2:]] == [None, tmp_path / "null_s101" / "dem", tmp_path / "null_s101" / "dem"]
    assert all(j.dem_from is None for j in plan(Path("c.yaml"), case, tmp_path, [], {}, 1, 3, None))


def test_power_curve_80_percent_strength_and_screening_view():
    recs = [Record("c", "air_drag", "air_drag" if i < k else "none", value=v, strength_scale=sc, signal_floors=sig,
                   screening_verdict="ambiguous", screening_group=["air_drag", "cohesion"])
            for sc, v, k, sig in ((0.5, 0.5, 2, 1.0), (1.0, 1.0, 4, 3.0)) for i in range(5)]
    curve = power_curve(recs)["air_drag"]
    assert [(r["strength_scale"], r["named"], r["runs"]) for r in curve] == [(0.5, 2, 5), (1.0, 4, 5)]
    lo, hi = curve[1]["wilson95"]
    assert (lo, hi) == pytest.approx(wilson_interval(4, 5))
    assert strength_80(curve)["strength_scale"] == 1.0
    assert strength_80(curve[:1]) is None
    screened = screening_view(recs)
    assert {r.verdict for r in screened} == {"ambiguous"} and all(r.truth_in_group for r in screened)


def test_plan_cycles_truth_decks_and_scales_strengths(tmp_path):
    case_path = CASES / "diagnose" / "smoke_transfer.yaml"
    case = load_case(case_path)
    jobs = plan(case_path, case, tmp_path, ["air_drag", "wall_friction"], {"air_drag": lambda c: 1.0,
                "wall_friction": lambda c: 1.3}, seeds=3, nulls=2, null_dem_runs=None, scales=(0.5, 1.0),
                decks=("mesh", "timestep"))
    wall = [j for j in jobs if j.truth == "wall_friction"]
    # the value moves from the null (1.0) by the share: 1.15 and 1.3
    assert sorted({round(j.value, 6) for j in wall}) == [1.15, 1.3]
    assert [j.deck for j in wall[:3]] == ["mesh", "timestep", "mesh"]
    perturbed = load_case(wall[0].truth_case)
    assert perturbed.dem.chord_tolerance == 0.25 and perturbed.name == case.name
    assert load_case(wall[1].truth_case).dem.timestep_fraction == pytest.approx(0.5 * case.dem.timestep_fraction)
    assert all(j.deck in ("mesh", "timestep") for j in jobs)


def test_plan_in_pieces_first_seed_first_null_and_folders_named_by_their_own_scale(tmp_path):
    case_path = CASES / "diagnose" / "smoke_transfer.yaml"
    case = load_case(case_path)
    strengths = {"belt_slip": lambda c: 0.9}
    whole = plan(case_path, case, tmp_path, ["belt_slip"], strengths, seeds=3, nulls=4, null_dem_runs=None,
                 scales=(1.0, 2.0), decks=("mesh", "timestep", "insertion"))
    piece = plan(case_path, case, tmp_path, ["belt_slip"], strengths, seeds=3, nulls=4, null_dem_runs=None,
                 scales=(2.0,), decks=("mesh", "timestep", "insertion"), first_seed=3, first_null=3)
    # a piece is the part of the whole plan it names: same folders, values and decks
    key = {(j.out, j.truth, j.seed, j.deck, None if j.value is None else round(j.value, 9)) for j in whole}
    assert {(j.out, j.truth, j.seed, j.deck, None if j.value is None else round(j.value, 9)) for j in piece} <= key
    assert [(j.out.name, j.deck) for j in piece] == [("belt_slip_x2_s3", "insertion"), ("null_s103", "insertion"),
                                                    ("null_s104", "mesh")]
    assert sorted(j.out.name for j in whole if j.truth == "belt_slip")[:3] == ["belt_slip_s1", "belt_slip_s2",
                                                                               "belt_slip_s3"]
    assert {round(j.value, 9) for j in whole if j.truth == "belt_slip"} == {0.9, 0.8}


def test_runs_csv_round_trip_for_merging_earlier_proofs(tmp_path):
    recs = _records() + [Record("c", "air_drag", "ambiguous", group=["air_drag", "cohesion"], value=0.5, seed=2,
                                recovered=0.4, interval=[0.3, 0.6], delta_bic=-3.0, signal_floors=2.0, deck="mesh",
                                strength_scale=0.5, screening_verdict="ambiguous",
                                screening_group=["air_drag", "wall_friction"])]
    _write_csv(tmp_path / "runs.csv", [_run_row(r) for r in recs])
    back = records_from_csv(tmp_path / "runs.csv")
    assert back == recs
    assert false_alarms(back) == false_alarms(recs) and confusion(back, EFFECTS) == confusion(recs, EFFECTS)


def test_reuse_diagnoses_reads_the_folders_diagnosis(tmp_path):
    import json

    from benchmarks import diagnose_proof as dp

    job = Job("c.yaml", "none", None, 101, tmp_path / "null_s101")
    (job.out / "diagnosis").mkdir(parents=True)
    (job.out / "diagnosis" / "diagnosis.json").write_text(json.dumps({"verdict": "none", "candidates": []}))
    dp.REUSE_DIAGNOSES[0] = True
    try:
        _, d = dp.diagnose(job, tmp_path / "base", timeout_s=1.0)  # no chute run: it would fail on the empty folder
    finally:
        dp.REUSE_DIAGNOSES[0] = False
    assert d == {"verdict": "none", "candidates": []}
