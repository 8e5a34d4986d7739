"""The case-file loader: valid cases load, every class of bad input names file, key and expectation."""

from __future__ import annotations

import math
import re

import pytest

from chutecli.calibrate.sweep import design_from_file, plan_sweep
from chutecli.errors import CaseError
from chutecli.predict.transfer import check_reachable
from chutecli.spec.loader import case_from_mapping, load_case
from tests.conftest import CASES, set_key


#: YAML files under cases/sweeps/ are sweep designs (runs over a base case), not cases
SWEEP_DESIGNS = sorted((CASES / "sweeps").glob("*.yaml"))


@pytest.mark.parametrize("path", sorted(set(CASES.rglob("*.yaml")) - set(SWEEP_DESIGNS)),
                         ids=lambda p: str(p.relative_to(CASES)))
def test_every_shipped_case_loads(path):
    case = load_case(path)
    assert case.name
    assert case.source == str(path)


@pytest.mark.parametrize("path", SWEEP_DESIGNS, ids=lambda p: p.name)
def test_every_shipped_sweep_design_plans_on_its_base_case(path):
    # each design names its base case in its header ("Base case: cases/....yaml")
    base = re.search(r"Base case: (cases/\S+\.yaml)", path.read_text())
    assert base, f"{path.name} names no base case"
    case = load_case(CASES.parent / base.group(1))
    runs = design_from_file(path, case)
    assert len(plan_sweep(case, runs).runs) == len(runs) > 0


def test_paper_case_values(paper_case_dict):
    case = case_from_mapping(paper_case_dict, "x.yaml")
    assert case.feed_conveyor.belt_radius_m == pytest.approx(0.156)
    assert case.feed_conveyor.mass_flow_kgs == pytest.approx(5000 / 3600)
    # tan(15.75 deg), the paper's Polystone wall friction angle
    assert case.liner("polystone").wall_friction == pytest.approx(math.tan(math.radians(15.75)), abs=5e-4)
    assert case.hood.point(0.0) == pytest.approx((0.41, -0.36))
    cx, cz = case.spoon.centre_m
    assert case.spoon.point(90.0) == pytest.approx((cx, cz - 0.5))  # the spoon's bottom, below its centre


BAD = [
    # (dotted key, value, key path in the message, words expected in the message)
    ("hood.radius", 0.6, "hood.radius", "unknown key"),
    ("hood.radius_m", "big", "hood.radius_m", "expected a number, got 'big'"),
    ("hood.radius_m", -0.66, "hood.radius_m", "greater than or equal to 0.01"),
    ("material.particle_density_kgm3", None, "material.particle_density_kgm3", "missing"),
    ("feed_conveyor.belt_speed_mps", -2.0, "feed_conveyor.belt_speed_mps", "greater than or equal to 0.05"),
    ("liners.polystone.wall_friction", 1.7, "liners.polystone.wall_friction", "1.5"),
    ("material.particle_friction", -0.1, "material.particle_friction", "expected a value greater than or equal to 0, got -0.1"),
    ("hood.liner", "steel", "hood.liner", "unknown liner 'steel'"),
    ("hood.theta_end_deg", 80, "hood", "decreasing"),
    ("material.restraint", 80, "material.restraint", "less than or equal to 1"),
    ("material.terminal_velocity_method", "stokes", "material.terminal_velocity_method", "pettyjohn"),
    ("chute_flow.hood_entry.theta_deg", 85, "chute_flow.hood_entry.theta_deg", "on the hood's arc"),
    ("recordings", [{"zone": "hood", "file": "recordings/nope.csv"}], "recordings[0].file", "file not found"),
    ("recordings", [{"zone": "roof", "file": "recordings/uow_hood_2mps_5tph.csv"}], "recordings[0].zone", "hood"),
]


@pytest.mark.parametrize("key,value,where,words", BAD, ids=[b[0] + "=" + str(b[1])[:12] for b in BAD])
def test_bad_input_names_file_key_and_expectation(paper_case_dict, write_case, key, value, where, words):
    path = write_case(set_key(paper_case_dict, key, value))
    with pytest.raises(CaseError) as info:
        load_case(path)
    err = info.value
    assert err.file == str(path)
    assert err.key == where
    assert words in err.message
    assert "\n" not in str(err)


def test_hood_the_stream_cannot_reach(paper_case_dict, write_case):
    data = set_key(paper_case_dict, "chute_flow.hood_entry", None)
    data = set_key(data, "hood.centre_m", [1.5, -0.36])  # hood moved 1.75 m downstream
    case = load_case(write_case(data))  # the loader imports no physics: the reach is predict's check
    with pytest.raises(CaseError) as info:
        check_reachable(case)
    assert info.value.key == "hood"
    assert "cannot reach the hood" in info.value.message


def test_yaml_syntax_error(write_case):
    path = write_case("name: x\nmaterial: [unclosed\n")
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert "not valid YAML at line" in info.value.message


def test_duplicate_keys_are_refused(write_case):
    path = write_case("name: a\nname: b\n")
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert "duplicate key 'name'" in info.value.message


def test_top_level_must_be_a_mapping(write_case):
    with pytest.raises(CaseError) as info:
        load_case(write_case("- 1\n- 2\n"))
    assert "mapping" in info.value.message


def test_yaml_is_read_safely(write_case):
    path = write_case("name: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(CaseError) as info:
        load_case(path)
    assert "not valid YAML" in info.value.message


def test_missing_file():
    with pytest.raises(CaseError) as info:
        load_case("no/such/case.yaml")
    assert info.value.message == "file not found"


def test_size_distribution_must_sum_to_one(paper_case_dict):
    data = set_key(paper_case_dict, "material.particle_diameter_m", None)
    data["material"]["size_distribution"] = [{"diameter_m": 0.004, "mass_fraction": 0.5}]
    with pytest.raises(CaseError) as info:
        case_from_mapping(data, "x.yaml")
    assert info.value.key == "material"
    assert "add up to 1" in info.value.message


def test_size_distribution_mean(paper_case_dict):
    data = set_key(paper_case_dict, "material.particle_diameter_m", None)
    # Table 1: 85.37 % in 4.00-4.75 mm, range 2.36-4.75 mm
    data["material"]["size_distribution"] = [
        {"diameter_m": 0.004375, "mass_fraction": 0.8537},
        {"diameter_m": 0.00318, "mass_fraction": 0.1463},
    ]
    case = case_from_mapping(data, "x.yaml")
    assert case.material.mean_diameter_m == pytest.approx(0.004375 * 0.8537 + 0.00318 * 0.1463)


def test_a_case_or_recordings_file_above_the_size_limit_is_one_line(tmp_path):
    """16 MiB is read, one byte more is refused before it is parsed (exit 2, one line),
    for the case file and for a recordings file it names."""
    import yaml
    from click.testing import CliRunner

    from chutecli.cli.main import cli
    from chutecli.spec.files import MAX_FILE_BYTES

    def check(path):
        res = CliRunner().invoke(cli, ["check", str(path)])
        lines = res.output.strip().splitlines()
        assert res.exit_code == 2 and len(lines) == 1, res.output
        return lines[0]

    big_case = tmp_path / "big.yaml"
    text = (CASES / "uow_hood_2mps_5tph.yaml").read_text()
    big_case.write_text(text + "#" * (MAX_FILE_BYTES + 1 - len(text.encode())))
    assert check(big_case) == f"Error: {big_case}: file too large ({MAX_FILE_BYTES + 1} bytes; at most {MAX_FILE_BYTES} are read)"

    big_csv = tmp_path / "big.csv"
    csv = (CASES / "recordings" / "uow_hood_2mps_5tph.csv").read_text()
    big_csv.write_text(csv + "#" * (MAX_FILE_BYTES + 1 - len(csv.encode())))
    data = yaml.safe_load(text)
    data["recordings"][0]["file"] = str(big_csv)
    case = tmp_path / "case.yaml"
    case.write_text(yaml.safe_dump(data))
    assert f"{big_csv}: file too large" in check(case)
    big_csv.write_text(csv + "#" * (MAX_FILE_BYTES - len(csv.encode())))  # exactly the limit: read
    assert CliRunner().invoke(cli, ["check", str(case)]).exit_code == 0
