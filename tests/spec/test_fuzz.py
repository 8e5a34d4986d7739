"""Property tests: no input makes the case loader or the recordings reader fail other than
with a one-line :class:`CaseError`, and a case the loader accepts runs through the
models (reach check, Roberts flow, every trajectory method) without an uncaught exception.

Seeds are fixed (``derandomize=True``): the same examples every run, so CI cannot pass by
luck.  ``make test`` runs about 2,400 examples in all; the ``slow`` copies (``make
slow``) run ten times as many.
"""

from __future__ import annotations

import copy
import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from chutecli.errors import CaseError
from chutecli.predict.trajectory import study_trajectories
from chutecli.predict.transfer import check_reachable, predict_flow
from chutecli.spec.loader import case_from_mapping, load_case
from chutecli.spec.recordings import read_recording
from tests.conftest import CASES
from tests.fuzz_trees import parent, walk

SEEDS = [yaml.safe_load((CASES / name).read_text()) for name in
         ("uow_hood_2mps_5tph.yaml", "uow_spoon_2mps.yaml", "uow_trajectory_5mps.yaml", "smoke_hood.yaml")]
for seed in SEEDS:
    seed.pop("recordings", None)  # the reader has its own tests below; paths would be relative here


numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.sampled_from([0, 0.0, -0.0, 5e-4, 1e-12, 1e30, 1e308, -1.0, 2**63, 360, -360, 180, 90, 1e-300]),
    st.integers(min_value=-(2**70), max_value=2**70),
)
anything = st.one_of(
    numbers, st.booleans(), st.none(), st.text(max_size=30),
    st.lists(numbers, max_size=3), st.dictionaries(st.text(max_size=8), numbers, max_size=2),
)


@st.composite
def mutants(draw):
    """A shipped case with one to three keys changed, deleted or added."""
    data = copy.deepcopy(SEEDS[draw(st.integers(0, len(SEEDS) - 1))])
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in walk(data) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        node = parent(data, path)
        action = draw(st.sampled_from(["number", "number", "number", "anything", "delete", "add"]))
        if action == "delete":
            del node[path[-1]]
        elif action == "add" and isinstance(node, dict):
            node[draw(st.text(max_size=12))] = draw(anything)
        else:
            node[path[-1]] = draw(numbers if action == "number" else anything)
    return data


def _one_line(err: CaseError) -> None:
    assert "\n" not in str(err) and "\r" not in str(err)


def run_everything(data) -> None:
    """Load; if accepted, everything a command computes must run or refuse with a CaseError."""
    try:
        case = case_from_mapping(data, "fuzz.yaml")
    except CaseError as err:
        _one_line(err)
        return
    try:
        check_reachable(case)
        if case.hood is not None or case.spoon is not None:
            flow = predict_flow(case)
            flow.table()
            flow.summary()
        study = study_trajectories(case)
        study.table()
    except CaseError as err:
        _one_line(err)


FAST = settings(derandomize=True, max_examples=1500, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(FAST, max_examples=15000)


@FAST
@given(mutants())
def test_mutated_cases_load_and_run_or_refuse(data):
    run_everything(data)


@pytest.mark.slow
@SLOW
@given(mutants())
def test_mutated_cases_load_and_run_or_refuse_long(data):
    run_everything(data)


yaml_text = st.one_of(
    st.text(max_size=200),
    st.builds(lambda d: "a: " + "[" * d + "]" * d, st.integers(0, 600)),
    st.builds(lambda d: "a:\n" + "".join("  " * (i + 1) + f"k{i}:\n" for i in range(d)) + "  " * (d + 1) + "1\n",
              st.integers(0, 120)),
    st.builds(lambda t: yaml.safe_dump(t), st.recursive(st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=5)),
                                                        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
                                                        max_leaves=20)),
)


def _load_text(tmp_path_factory, text: str) -> None:
    path = tmp_path_factory.mktemp("y") / "case.yaml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        load_case(path)
    except CaseError as err:
        _one_line(err)


@settings(FAST, max_examples=400)
@given(yaml_text)
def test_any_yaml_text_is_a_case_or_a_one_line_error(tmp_path_factory, text):
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return
    _load_text(tmp_path_factory, text)


HEADER = "theta_deg,v_avg_mps,v_min_mps,v_max_mps,n"
cells = st.one_of(numbers.map(repr), st.sampled_from(["", "-", "nan", "inf", "x", "1e999", " 3 ", "0", "-1"]),
                  st.integers(0, 50).map(str), st.floats(0, 90).map(lambda v: f"{v:.1f}"))
rows = st.lists(st.lists(cells, min_size=4, max_size=6).map(",".join), max_size=12)


def read_any(tmp_path_factory, header: str, body: list[str]) -> None:
    path = tmp_path_factory.mktemp("r") / "rec.csv"
    path.write_text("\n".join([header, *body]) + "\n")
    try:
        data, notes = read_recording(path, "hood", (0.0, 70.0))
    except CaseError as err:
        _one_line(err)
        return
    if hasattr(data, "theta_deg"):  # every kept bin measured something and lies on the arc, once
        assert len(set(data.theta_deg.tolist())) == data.theta_deg.size
        assert all(0 <= t <= 70 for t in data.theta_deg)
        assert not any(n == 0 for n in data.n if not math.isnan(n))


@settings(FAST, max_examples=500)
@given(st.sampled_from([HEADER, HEADER + ",v_std_mps", "track_id,t_s,x_m,z_m", "x_m,z_lower_m,z_upper_m", "a,b"]), rows)
def test_any_recordings_file_is_read_or_refused_in_one_line(tmp_path_factory, header, body):
    read_any(tmp_path_factory, header, body)


@pytest.mark.slow
@settings(FAST, max_examples=5000)
@given(st.sampled_from([HEADER, HEADER + ",v_std_mps", "track_id,t_s,x_m,z_m"]), rows)
def test_any_recordings_file_is_read_or_refused_in_one_line_long(tmp_path_factory, header, body):
    read_any(tmp_path_factory, header, body)
