"""Sweep designs: Cartesian products, listed designs in CSV and YAML, validation before running."""

from __future__ import annotations

import pytest

from chutecli.calibrate.sweep import cartesian, design_from_file, plan_sweep
from chutecli.errors import CaseError
from chutecli.spec.loader import load_case
from tests.conftest import CASES

HOOD = CASES / "dem" / "uow_hood_table3_test2.yaml"


def _strip(runs):
    return [{k: v for k, v in r.items() if k != "_line"} for r in runs]


def test_cartesian_first_key_slowest():
    runs = cartesian({"a": [1, 2], "b": [10, 20, 30]})
    assert runs == [{"a": 1, "b": 10}, {"a": 1, "b": 20}, {"a": 1, "b": 30},
                    {"a": 2, "b": 10}, {"a": 2, "b": 20}, {"a": 2, "b": 30}]


def test_yaml_vary_equals_the_factorial_csv(tmp_path):
    y = tmp_path / "f.yaml"
    y.write_text("vary:\n  material.particle_friction: [0.222, 0.966]\n  liners.polystone.wall_friction: [0.282, 0.35, 0.45]\n")
    case = load_case(HOOD)
    assert _strip(design_from_file(y, case)) == _strip(design_from_file(CASES / "sweeps" / "table3_factorial.csv", case))


def test_yaml_runs_and_csv_labels(tmp_path):
    y = tmp_path / "r.yaml"
    y.write_text("runs:\n  - {run: low wall, liners.polystone.wall_friction: 0.3}\n  - {run: low wall, material.restraint: 0.5}\n")
    plan = plan_sweep(load_case(HOOD), design_from_file(y, load_case(HOOD)))
    assert [r.id for r in plan.runs] == ["low_wall_1", "low_wall_2"]  # safe, unique folder names
    assert plan.keys == ["liners.polystone.wall_friction", "material.restraint"]
    assert plan.runs[0].case.liner("polystone").wall_friction == 0.3 and plan.runs[0].case.material.restraint == 0.8
    plan = plan_sweep(load_case(HOOD), design_from_file(CASES / "sweeps" / "table3.csv", load_case(HOOD)))
    assert [r.id for r in plan.runs] == ["test1", "test2", "test3", "test4", "test5"]
    t1 = plan.runs[0].case
    assert (t1.material.particle_friction, t1.liner("polystone").wall_friction, t1.material.restraint) == (0.35, 0.282, 1.0)
    assert "test1" in t1.name


def test_empty_csv_cell_keeps_the_case_value(tmp_path):
    d = tmp_path / "d.csv"
    d.write_text("material.restraint,liners.polystone.wall_friction\n0.5,\n,0.4\n")
    plan = plan_sweep(load_case(HOOD), design_from_file(d, load_case(HOOD)))
    assert plan.runs[0].case.liner("polystone").wall_friction == 0.282 and plan.runs[1].case.material.restraint == 0.8


@pytest.mark.parametrize("text, key", [
    ("runs: []\n", "runs"),
    ("vary: {material.restraint: 0.5}\n", "vary.material.restraint"),
    ("runs: [{a: 1}]\nvary: {b: [1]}\n", ""),
    ("runs: [1, 2]\n", "runs[0]"),
])
def test_bad_yaml_designs(tmp_path, text, key):
    y = tmp_path / "d.yaml"
    y.write_text(text)
    with pytest.raises(CaseError) as info:
        design_from_file(y, load_case(HOOD))
    assert info.value.key == key


@pytest.mark.parametrize("text, key", [
    ("material.restraint\n", ""),
    ("material.restraint,material.restraint\n0.5,0.6\n", "line 1"),
    ("material.restraint\n0.5,0.6\n", "line 2"),
])
def test_bad_csv_designs(tmp_path, text, key):
    d = tmp_path / "d.csv"
    d.write_text(text)
    with pytest.raises(CaseError) as info:
        design_from_file(d, load_case(HOOD))
    assert info.value.key == key


def test_dem_plan_checks_every_deck(tmp_path):
    """A DEM sweep renders every run's deck first: an unstable time step in one run stops
    the sweep before any engine starts, naming the key and the run."""
    with pytest.raises(CaseError) as info:
        plan_sweep(load_case(HOOD), [{"dem.timestep_fraction": 0.15}, {"dem.timestep_fraction": 0.45, "_line": "line 3"}],
                   engine="dem")
    assert info.value.key == "dem.timestep_fraction" and "(line 3)" in info.value.message


@pytest.mark.parametrize("name, text, where", [
    ("design.csv", "material.restraint,hood.radius_m\n0.5,0.5\n0.5,1e308\n", "design.csv, line 3"),
    ("design.yaml", "runs:\n  - {material.restraint: 0.5}\n  - {hood.radius_m: 1e308}\n", "design.yaml: runs[1]"),
])
def test_a_bad_run_of_a_design_file_names_the_design_file(tmp_path, name, text, where):
    """The value is the case's key, the run is the design file's: the message names both
    (it said only "(line 3)" beside the case file's name)."""
    d = tmp_path / name
    d.write_text(text)
    with pytest.raises(CaseError) as info:
        plan_sweep(load_case(HOOD), design_from_file(d, load_case(HOOD)))
    assert info.value.key == "hood.radius_m" and info.value.message.endswith(f"({tmp_path / where})")
