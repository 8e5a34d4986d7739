"""``chute design`` end to end on the rig's brief, at one operating point and a small search.

The search is cut to the property tests' quick budget (tests/design/test_properties.py, under
1 s of CPU a design); the full envelope and search are benchmarks (docs/design.md).  What is checked is exact, not toleranced: a design is read
back from the file written and predicted again by chute flow's own code.
"""

from __future__ import annotations

import copy
import re

import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.design.layout import operating_points
from chutecli.design.search import evaluate
from chutecli.predict.transfer import predict_flow
from chutecli.spec.loader import load_case
from tests.conftest import CASES
from tests.design.test_properties import QUICK

BRIEF = CASES / "design" / "uow_rig.yaml"


def small_brief(**rules) -> dict:
    data = yaml.safe_load(BRIEF.read_text())
    data["design"]["envelope"] = {"belt_speeds_mps": [3.0], "feed_rates_tph": [5]}
    data["design"]["search"] = {**QUICK, "pareto_points": 2}
    data["design"]["rules"] = rules
    return data


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("design")
    brief = folder / "brief.yaml"
    brief.write_text(yaml.safe_dump(small_brief(), sort_keys=False))
    result = CliRunner().invoke(cli, ["design", str(brief), "--out", str(folder / "out")])
    return folder / "out", result


def test_design_writes_a_case_that_chute_check_accepts(designed):
    out, result = designed
    assert result.exit_code == 0, result.output
    for name in ("designed.yaml", "checks.csv", "side_by_side.csv", "pareto.csv", "summary.json", "design.png",
                 "speeds.png"):
        assert (out / name).is_file(), name
    check = CliRunner().invoke(cli, ["check", str(out / "designed.yaml")])
    assert check.exit_code == 0, check.output
    text = (out / "designed.yaml").read_text()
    assert "hood_impact_angle" in text and "exit_vs_belt_speed" in text  # each value says which rule set it


def test_the_design_keeps_its_own_rules_read_back_from_the_file(designed):
    out, _ = designed
    case = load_case(out / "designed.yaml")
    again = evaluate(case, case.hood, case.spoon, operating_points(case))
    assert not any(again.failures)
    assert all(r.ok for readings in again.readings for r in readings), again.shortfalls()
    assert again.space.ok


def test_flow_checks_of_the_file_use_the_design_rules(designed):
    out, _ = designed
    case = load_case(out / "designed.yaml")
    point = case.model_copy(update={"feed_conveyor": case.feed_conveyor.model_copy(
        update={"belt_speed_mps": 3.0, "feed_rate_tph": 5.0})})
    checks = {c.name: c for c in predict_flow(point).checks}
    assert "landing_angle" in checks  # only a case with design.rules states a landing angle
    assert all(c.ok for c in checks.values()), [c.message for c in checks.values() if not c.ok]


def test_an_infeasible_request_names_the_rule_and_by_how_much(tmp_path):
    brief = tmp_path / "brief.yaml"
    brief.write_text(yaml.safe_dump(small_brief(max_depth_over_width=0.01), sort_keys=False))
    result = CliRunner().invoke(cli, ["design", str(brief), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    line = result.output.strip().splitlines()[-1]
    m = re.search(r"keep every rule: ([a-z_]+) ([-0-9.e+]+)(?: [a-z ]+)? against (<=|>=) ([-0-9.e+]+)(?: [a-z ]+)? "
                  r"\(missed by ([-0-9.e+]+)\)", line)
    assert m, line
    assert float(m.group(5)) == pytest.approx(abs(float(m.group(2)) - float(m.group(4))), rel=2e-2)  # 3 figures each
    checks = pd.read_csv(tmp_path / "out" / "checks.csv")
    designed = checks[checks.geometry == "designed"]
    assert not designed[designed.rule == m.group(1)].ok.all()  # the rule named is broken in the compromise
    thin = designed[designed.rule.str.endswith("thin_stream")]
    assert len(thin) and not thin.ok.any()  # and the impossible one is among the broken
    assert (tmp_path / "out" / "compromise.yaml").is_file() or (tmp_path / "out" / "compromise.txt").is_file()
    assert not (tmp_path / "out" / "designed.yaml").exists()


def test_a_brief_without_design_section_is_refused(tmp_path):
    data = copy.deepcopy(small_brief())
    del data["design"]
    brief = tmp_path / "brief.yaml"
    brief.write_text(yaml.safe_dump(data, sort_keys=False))
    result = CliRunner().invoke(cli, ["design", str(brief), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "design: missing" in result.output
    assert not (tmp_path / "out").exists()


def test_the_hood_end_angle_is_searched_between_its_bounds(monkeypatch, tmp_path):
    """design.hood.theta_end_max_deg lets chute choose the hood's end angle with the spoon, between
    theta_end_deg and it in HOOD_END_STEP_DEG steps (docs/design.md).  Every design the spoon stage
    evaluates is recorded: a search that ignored the bound would evaluate only the fixed end (one end
    angle); one that overran it would evaluate an end outside [10, 25] deg.  The design returned ends
    at an angle that was evaluated, on the step grid, inside the bounds; exact, no tolerance."""
    from chutecli.design import search

    data = small_brief()
    data["design"]["hood"] = {**data["design"]["hood"], "theta_end_deg": 10.0, "theta_end_max_deg": 25.0}
    del data["hood"], data["spoon"]  # no given geometry: its own end (0 deg) would be evaluated beside the design
    path = tmp_path / "brief.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    brief = load_case(path, check_recordings=False)
    ends = []
    real = search.evaluate

    def recording(case, hood, spoon, *args, **kwargs):
        if hood is not None and spoon is not None:
            ends.append(hood.theta_end_deg)
        return real(case, hood, spoon, *args, **kwargs)

    monkeypatch.setattr(search, "evaluate", recording)
    result = search.design_transfer(brief)
    tried = set(ends)
    assert len(tried) > 1, f"the spoon stage tried only the hood end {tried}: theta_end_max_deg ignored"
    assert min(tried) >= 10.0 and max(tried) <= 25.0, sorted(tried)
    assert all((e / search.HOOD_END_STEP_DEG).is_integer() for e in tried), sorted(tried)
    end = result.chosen.hood.theta_end_deg
    assert end in tried and 10.0 <= end <= 25.0
    assert len(result.stage_x["spoon"]) == 5  # the end angle is the spoon stage's fifth variable


def test_a_fixed_hood_end_angle_is_kept(tmp_path):
    """Without theta_end_max_deg the hood ends where design.hood.theta_end_deg says (the counterpart of the
    test above: the end angle is a variable only when the brief makes it one)."""
    from chutecli.design import search

    data = small_brief()
    data["design"]["hood"] = {**data["design"]["hood"], "theta_end_deg": 10.0}
    path = tmp_path / "brief.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    result = search.design_transfer(load_case(path, check_recordings=False))
    assert result.chosen.hood.theta_end_deg == 10.0
    assert len(result.stage_x["spoon"]) == 4


def test_a_design_searched_on_a_fitted_friction_writes_it_into_the_designed_file(tmp_path):
    """--verify-dem's revision searches again with Roberts on a constant equivalent friction fitted to DEM
    (chutecli/design/verify.py, revised_brief); the revised designed.yaml must carry that friction, or
    `chute flow` on it predicts a different transfer from the one designed (the first revised run's file
    had dropped it).  Exact: the value read back is the value searched on."""
    from chutecli.design.outputs import designed_case_text
    from chutecli.design.search import design_transfer
    from chutecli.design.verify import Revision, revised_brief

    path = tmp_path / "brief.yaml"
    path.write_text(yaml.safe_dump(small_brief(), sort_keys=False))
    brief = load_case(path, check_recordings=False)
    rev = Revision(["3 m/s, 5 t/h"], [-0.2], [0.1], 0.3286535, [2.95])
    result = design_transfer(revised_brief(brief, rev))
    written = tmp_path / "designed.yaml"
    written.write_text(designed_case_text(result))
    assert load_case(written, check_recordings=False).chute_flow.equivalent_friction == pytest.approx(0.3286535, rel=1e-6)
