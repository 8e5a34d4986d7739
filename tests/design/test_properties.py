"""Properties of ``chute design`` over many briefs, each searched on a quick budget.

The budget (``design.search``: 8 generations of 5 per variable, 5 Nelder-Mead evaluations per
variable, one Pareto row; about 2.4 s of CPU a design on the rig at one operating point) only makes the search
find less often; nothing asserted is weakened by it: a design returned is checked in full,
by the loader (``chute check``) and by every rule read again at every operating point from
the file written, and an infeasible answer must name a rule that its compromise really
breaks, by the amount it breaks it.  No tolerance but the message's 3 significant figures.
"""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from chutecli.cli.main import cli
from chutecli.design.layout import operating_points
from chutecli.design.outputs import designed_case_text
from chutecli.design.search import DesignInfeasible, design_transfer, evaluate, infeasible_message
from chutecli.spec.loader import load_case
from tests.conftest import CASES

BRIEF = CASES / "design" / "uow_rig.yaml"
QUICK = {"generations": 8, "population": 5, "pareto_points": 1, "polish_per_variable": 5}
#: Each rule's key in design.rules, the rule names it bounds, and the lowest value the model allows.
TIGHTENABLE = {
    "max_impact_angle_deg": (("hood_impact_angle", "spoon_impact_angle"), 1.0),
    "max_depth_over_width": (("hood_thin_stream", "spoon_thin_stream"), 0.01),
    "belt_speed_band": (("exit_vs_belt_speed",), 0.01),
    "max_landing_angle_deg": (("landing_angle",), 1.0),
    "max_bounce_diameters": (("spoon_bounce",), 0.1),
}
#: No shrinking: each example is a search of seconds, and a failing brief is reported as drawn.
PROPERTY = settings(max_examples=5, deadline=None, derandomize=True, phases=[Phase.explicit, Phase.generate],
                    suppress_health_check=[HealthCheck.too_slow])

briefs = st.fixed_dictionaries({
    "belt_speeds_mps": st.lists(st.sampled_from([2.0, 2.5, 3.0]), min_size=1, max_size=2, unique=True),
    "feed_rates_tph": st.lists(st.sampled_from([5.0, 12.0, 28.0]), min_size=1, max_size=1),
    "receiving_mps": st.floats(2.6, 3.6),
    "seed": st.integers(0, 1000),
})


def brief_mapping(draw: dict, **rules) -> dict:
    data = yaml.safe_load(BRIEF.read_text())
    data["design"]["envelope"] = {"belt_speeds_mps": draw["belt_speeds_mps"], "feed_rates_tph": draw["feed_rates_tph"]}
    data["design"]["search"] = {**QUICK, "seed": draw["seed"]}
    data["design"]["rules"] = rules
    data["receiving_conveyor"]["belt_speed_mps"] = draw["receiving_mps"]
    return data


def designed_or_refused(data: dict):
    """(result, message, designed file's text) as ``chute design`` makes them from a brief file;
    message is None when a design keeping every rule was returned (and the text is written)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "brief.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        brief = load_case(path, check_recordings=False)
        try:
            result = design_transfer(brief)
        except DesignInfeasible as exc:  # a stage no stream gets through at all: said, not quantified
            assert re.search(r"design\.(hood|spoon): no (hood|spoon) found that every", str(exc)), str(exc)
            return None, str(exc), None
        message = infeasible_message(result)
        return result, message, designed_case_text(result) if message is None else None


def assert_names_a_broken_rule(result, message: str) -> None:
    """The message's rule is broken by the compromise, at the value and by the amount it says."""
    m = re.search(r"keep every rule: ([a-z_]+) (at .*|[-0-9.e+]+)", message)
    assert m, message
    rule = m.group(1)
    if rule == "stream_path":
        assert any(result.chosen.failures), message
        return
    m = re.search(rf"{rule} ([-0-9.e+]+)(?: [a-z ]+)? against (<=|>=) ([-0-9.e+]+)(?: [a-z ]+)? "
                  r"\(missed by ([-0-9.e+]+)", message)
    assert m, message
    reading, _ = result.chosen.worst()[rule]
    assert not reading.ok
    assert float(m.group(1)) == float(f"{reading.value:.3g}")
    assert float(m.group(3)) == float(f"{reading.limit:.3g}")
    assert float(m.group(4)) == float(f"{abs(reading.value - reading.limit):.3g}")


def assert_passes_check_and_its_rules(text: str) -> None:
    """The designed file loads (``chute check``, exit 0) and keeps every rule at every operating point."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "designed.yaml"
        path.write_text(text)
        check = CliRunner().invoke(cli, ["check", str(path)])
        assert check.exit_code == 0, check.output
        case = load_case(path)
    again = evaluate(case, case.hood, case.spoon, operating_points(case))
    assert not any(again.failures), again.failures
    assert again.feasible, again.shortfalls()
    for readings in again.readings:  # every point, not only the worst
        assert all(r.ok for r in readings), [r for r in readings if not r.ok]
    for whole in (again.space, again.clearance, again.interference):
        assert whole is None or not math.isfinite(whole.value) or whole.ok, whole


@PROPERTY
@given(draw=briefs)
def test_a_design_returned_passes_check_and_its_own_rules_or_names_the_rule_it_misses(draw):
    result, message, text = designed_or_refused(brief_mapping(draw))
    if message is None:
        assert_passes_check_and_its_rules(text)
    elif result is not None:
        assert_names_a_broken_rule(result, message)


@settings(PROPERTY, max_examples=4)
@given(draw=briefs, key=st.sampled_from(sorted(TIGHTENABLE)), share=st.floats(0.3, 0.95))
def test_tightening_a_rule_never_yields_a_design_that_breaks_it(draw, key, share):
    """Tightened below the loose design's own worst value, so the loose design would break it."""
    loose, message, _ = designed_or_refused(brief_mapping(draw))
    if message is not None:
        return  # nothing to tighten from
    names, lowest = TIGHTENABLE[key]
    worst = max(loose.chosen.worst()[n][0].value for n in names if n in loose.chosen.worst())
    tight = max(lowest, round(share * worst, 4))
    result, message, text = designed_or_refused(brief_mapping(draw, **{key: tight}))
    if message is None:
        assert_passes_check_and_its_rules(text)
        for n in names:
            reading, _ = result.chosen.worst()[n]
            assert reading.limit == pytest.approx(tight) and reading.value <= tight
    elif result is not None:
        assert_names_a_broken_rule(result, message)


@settings(PROPERTY, max_examples=2)
@given(draw=briefs, depth=st.floats(0.01, 0.02))
def test_an_impossible_rule_is_named_with_its_amount(draw, depth):
    """A thin-stream limit of 1-2 % of the width: the rig's streams are 4-17 % deep, so no design exists."""
    result, message, _ = designed_or_refused(brief_mapping(draw, max_depth_over_width=depth))
    assert message is not None
    if result is not None:
        assert_names_a_broken_rule(result, message)
