"""Measured-quantity files: CSV and YAML read alike; every bad file is one CaseError
naming the file and the row or key."""

from __future__ import annotations

import pytest

from chutecli.calibrate.measured import load_measured, write_measured_csv
from chutecli.calibrate.measure import BenchMeasurement
from chutecli.errors import CaseError
from tests.conftest import CASES

GOOD_CSV = "# a comment\nquantity,value,uncertainty\nheap_diameter_m,0.21,0.005\nheap_height_m,0.035,0.0025\n"


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_and_yaml_forms_read_alike(tmp_path):
    a = load_measured(write(tmp_path, "m.csv", GOOD_CSV), "slump")
    b = load_measured(write(tmp_path, "m.yaml", "heap_diameter_m: {value: 0.21, uncertainty: 0.005}\n"
                                                "heap_height_m: {value: 0.035, uncertainty: 0.0025}\n"), "slump")
    c = load_measured(write(tmp_path, "l.yaml", "source: a rig\nmeasured:\n"
                                                "  - {quantity: heap_diameter_m, value: 0.21, uncertainty: 0.005}\n"
                                                "  - {quantity: heap_height_m, value: 0.035, uncertainty: 0.0025}\n"), "slump")
    for m in (a, b, c):
        assert m["heap_diameter_m"].value == 0.21 and m["heap_height_m"].uncertainty == 0.0025 and len(m) == 2
    assert c.notes == {"source": "a rig"}


@pytest.mark.parametrize("name", ["uow_pellets_slump_measured.csv", "uow_pellets_hopper_measured.csv"])
def test_shipped_measured_files_load(name):
    test = "slump" if "slump" in name else "hopper"
    m = load_measured(CASES / "calibration" / name, test)
    assert {q.quantity for q in m} >= {"heap_diameter_m", "heap_height_m", "heap_time_s"}


@pytest.mark.parametrize("text, where, words", [
    ("quantity,value\nheap_diameter_m,0.2\n", "line 1", "header"),
    ("quantity,value,uncertainty\nheap_radius_m,0.2,0.01\n", "line 2", "unknown quantity 'heap_radius_m'"),
    ("quantity,value,uncertainty\nheap_diameter_m,abc,0.01\n", "line 2", "expected a number for value"),
    ("quantity,value,uncertainty\nheap_diameter_m,0.2,0\n", "line 2", "uncertainty > 0"),
    ("quantity,value,uncertainty\nheap_diameter_m,0.2,\n", "line 2", "missing uncertainty"),
    ("quantity,value,uncertainty\nheap_diameter_m,0.2,0.01\nheap_diameter_m,0.3,0.01\n", "line 3", "given twice"),
    ("quantity,value,uncertainty\nheap_diameter_m,0.2\n", "line 2", "expected 3 cells"),
    ("quantity,value,uncertainty\n", "", "no measured quantity"),
    ("# nothing\n", "", "no header"),
])
def test_bad_csv_is_one_line_naming_the_row(tmp_path, text, where, words):
    with pytest.raises(CaseError) as info:
        load_measured(write(tmp_path, "m.csv", text), "slump")
    assert info.value.key == where and words in info.value.message
    assert "\n" not in str(info.value)


def test_discharge_time_is_a_hopper_quantity(tmp_path):
    path = write(tmp_path, "m.csv", "quantity,value,uncertainty\ndischarge_time_s,1.1,0.08\n")
    assert load_measured(path, "hopper")["discharge_time_s"].value == 1.1
    with pytest.raises(CaseError) as info:
        load_measured(path, "slump")
    assert "for the slump test" in info.value.message


@pytest.mark.parametrize("text, key", [
    ("heap_diameter_m: 0.2\n", "heap_diameter_m"),
    ("heap_diameter_m: {value: 0.2, uncertainty: 0.01, units: m}\n", "heap_diameter_m.units"),
    ("measured:\n  - {quantity: heap_diameter_m, value: -1, uncertainty: 0.01}\n", "[0]"),
    ("- 1\n- 2\n", "[0]"),
    ("heap_diameter_m: {value: 0.2, uncertainty: 0.01\n", ""),
])
def test_bad_yaml_names_the_key(tmp_path, text, key):
    with pytest.raises(CaseError) as info:
        load_measured(write(tmp_path, "m.yaml", text), "slump")
    assert info.value.key == key


def test_missing_file_and_wrong_suffix(tmp_path):
    with pytest.raises(CaseError) as info:
        load_measured(tmp_path / "nope.csv", "slump")
    assert "file not found" in str(info.value)
    with pytest.raises(CaseError) as info:
        load_measured(write(tmp_path, "m.txt", GOOD_CSV), "slump")
    assert ".csv or .yaml" in str(info.value)


def test_simulated_measurement_round_trips(tmp_path):
    result = BenchMeasurement("hopper", "runs/x", {"heap_diameter_m": 0.159, "heap_height_m": 0.035, "heap_time_s": 1.2,
                                                    "discharge_time_s": 1.1}, 0.19, 0.194, {}, True, 0.0)
    path = write_measured_csv(result, tmp_path / "sim.csv", command="chute bench hopper x")
    text = path.read_text()
    assert text.startswith("# SIMULATED")
    m = load_measured(path, "hopper")
    assert m["discharge_time_s"].value == 1.1 and m["heap_diameter_m"].uncertainty == 0.005


def test_profile_gives_the_angle_of_repose(tmp_path):
    from chutecli.calibrate.measured import PROFILE_ANGLE_FLOOR_DEG, load_measured, with_profile

    path = tmp_path / "p.csv"
    # a 20 deg cone, 50 mm either side, a flat top of 10 mm: exact, so the floor is the uncertainty
    rows = [(x / 1000, min(0.05 * 0.36397, (0.05 - abs(x) / 1000) * 0.36397)) for x in range(-50, 51, 2)]
    path.write_text("# edge points\nx_m,z_m\n" + "".join(f"{x:g},{z:.9g}\n" for x, z in rows))
    csv = tmp_path / "m.csv"
    csv.write_text("quantity,value,uncertainty\nheap_height_m,0.02,0.002\n")
    m = with_profile(load_measured(csv, "slump"), path)
    assert m["angle_of_repose_deg"].value == pytest.approx(20.0, abs=1e-3)
    assert m["angle_of_repose_deg"].uncertainty == PROFILE_ANGLE_FLOOR_DEG and "51 edge points" in m.notes["profile"]
    twice = tmp_path / "twice.csv"
    twice.write_text("quantity,value,uncertainty\nangle_of_repose_deg,20,1\n")
    with pytest.raises(CaseError, match="given in"):
        with_profile(load_measured(twice, "slump"), path)


@pytest.mark.parametrize("text, where, words", [
    ("x,z\n0,0\n", "line 1", "expected the header x_m,z_m"),
    ("x_m,z_m\n0,abc\n", "line 2", "expected two numbers"),
    ("x_m,z_m\n0,-0.01\n", "line 2", "z_m >= 0"),
    ("x_m,z_m\n0,0.02\n0.01,0.01\n", "", "give no angle of repose"),
])
def test_bad_profile_is_one_line_naming_the_line(tmp_path, text, where, words):
    from chutecli.calibrate.measured import load_profile

    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(CaseError) as info:
        load_profile(path)
    assert info.value.key == where and words in info.value.message
