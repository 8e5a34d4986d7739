"""chute flow's suggestion when the stream misses an arc: where the arc would have to be.

Each suggestion is applied to the case and the flow run again: the stream then meets the
arc where the message said, to the 0.1 deg the message prints.
"""

from __future__ import annotations

import re

import pytest

from chutecli.errors import CaseError
from chutecli.predict.transfer import predict_flow
from chutecli.spec.loader import case_from_mapping
from tests.conftest import set_key


def _missed(data):
    with pytest.raises(CaseError) as info:
        predict_flow(case_from_mapping(data, "x.yaml"))
    return info.value.message


def test_a_span_that_catches_the_stream_is_suggested_and_works(paper_case_dict):
    data = set_key(paper_case_dict, "spoon.theta_start_deg", 40)  # the stream meets the circle at 23 deg
    data = set_key(data, "spoon.converging", None)
    message = _missed(data)
    m = re.search(r"an arc from ([-0-9.]+) to ([-0-9.]+) deg would catch it at θ = ([-0-9.]+) deg", message)
    assert m, message
    fixed = set_key(set_key(data, "spoon.theta_start_deg", float(m.group(1))), "spoon.theta_end_deg", float(m.group(2)))
    spoon = predict_flow(case_from_mapping(fixed, "x.yaml")).spoon
    assert spoon.entry_theta_deg == pytest.approx(float(m.group(3)), abs=0.05)


def test_a_centre_that_meets_the_stream_is_suggested_and_works(paper_case_dict):
    data = set_key(paper_case_dict, "spoon.centre_m", [2.5, -0.615])  # far past the stream: never meets it
    message = _missed(data)
    assert "never meets the spoon's circle" in message
    m = re.search(r"spoon.centre_m: \[([-0-9.]+), ([-0-9.]+)\] would meet it at θ = ([-0-9.]+) deg", message)
    assert m, message
    fixed = set_key(data, "spoon.centre_m", [float(m.group(1)), float(m.group(2))])
    spoon = predict_flow(case_from_mapping(fixed, "x.yaml")).spoon
    assert spoon.entry_theta_deg == pytest.approx(float(m.group(3)), abs=0.05)
    # 8 deg past the arc's start, the rig's spoons' rule (the centre is rounded to 1 mm)
    assert spoon.entry_theta_deg == pytest.approx(15 + 8, abs=0.5)
