"""`chute diagnose` through the command line: outputs, bad input, and blindness."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.spec.loader import load_case
from chutecli.spec.overrides import write_case
from tests.analysis.test_diagnosis import _recorded_case
from tests.conftest import CASES


@pytest.fixture(scope="module")
def drag_case(tmp_path_factory):
    """A case file whose recordings were made by Roberts with strong air drag, beside a
    truth.json that says so (which the diagnosis must never open)."""
    d = tmp_path_factory.mktemp("synthetic")
    case = _recorded_case(d, load_case(CASES / "uow_hood_2mps_5tph.yaml"), "air_drag", 2.5, seed=11)
    path = write_case(case, d / "case.yaml", header="synthetic recordings", recordings_from=d)
    (d / "truth.json").write_text(json.dumps({"effect": "air_drag", "value": 2.5}))
    return path


def test_diagnose_writes_verdict_json_and_report(drag_case, tmp_path):
    out = tmp_path / "diag"
    res = CliRunner().invoke(cli, ["diagnose", str(drag_case), "--out", str(out), "--effect", "air_drag",
                                   "--effect", "wall_friction"])
    assert res.exit_code == 0, res.output
    data = json.loads((out / "diagnosis.json").read_text())
    assert data["verdict"] in ("air_drag", "ambiguous")
    for key in ("mismatch", "candidates", "indistinguishable"):
        assert key in data
    m = data["mismatch"][0]
    assert {"zone", "operating_point", "start", "end", "p_value", "direction"} <= set(m)
    assert m["direction"] == "simulation too fast"
    c = {c["effect"]: c for c in data["candidates"]}["air_drag"]
    for key in ("parameter", "value", "interval", "range", "delta_bic", "heldout_rmse_before", "heldout_rmse_after"):
        assert key in c
    html = (out / "report.html").read_text()
    assert "Diagnosis: verdict" in html
    assert "verdict" in res.output.splitlines()[-1]


def test_unknown_effect_is_a_one_line_error(drag_case, tmp_path):
    res = CliRunner().invoke(cli, ["diagnose", str(drag_case), "--out", str(tmp_path / "x"), "--effect", "magic"])
    assert res.exit_code == 2
    assert "magic" in res.output and "air_drag" in res.output
    assert "Traceback" not in res.output
    assert not (tmp_path / "x").exists()


def test_dem_count_must_match_cases(drag_case, tmp_path):
    res = CliRunner().invoke(cli, ["diagnose", str(drag_case), str(drag_case), "--out", str(tmp_path / "x"),
                                   "--dem", "somewhere"])
    assert res.exit_code == 2
    assert "once per case" in res.output


def test_reads_only_the_case_and_its_recordings(drag_case, tmp_path):
    # every file the diagnosis opens for reading, recorded by an audit hook: inside the
    # case's folder only the case file and its recordings; never truth.json
    opened: list[str] = []
    state = {"on": False}

    def hook(event, args):
        if state["on"] and event == "open" and isinstance(args[0], (str, Path)):
            mode = args[1] if len(args) > 1 and isinstance(args[1], str) else "r"
            if "r" in mode or mode == "":
                opened.append(str(Path(args[0]).resolve()))

    sys.addaudithook(hook)
    out = tmp_path / "diag"
    state["on"] = True
    try:
        res = CliRunner().invoke(cli, ["diagnose", str(drag_case), "--out", str(out), "--effect", "air_drag"])
    finally:
        state["on"] = False
    assert res.exit_code == 0, res.output
    folder = drag_case.parent.resolve()
    inside = {p for p in opened if p.startswith(str(folder))}
    assert inside <= {str(drag_case.resolve()), str((folder / "rec.csv").resolve())}, inside
    assert not any(p.endswith("truth.json") for p in opened)
    # and nothing from the project's own cases or results is consulted
    assert not any("/cases/" in p and not p.startswith(str(folder)) for p in opened)


def test_diagnose_refuses_a_single_bin_in_one_line(paper_case_dict, write_case, tmp_path):
    """One bin cannot be told from the rig's scatter: exit 2, one line, nothing written."""
    (tmp_path / "recordings" / "one.csv").write_text("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,2.2,1.66,2.66,14\n")
    data = dict(paper_case_dict, recordings=[{"zone": "hood", "file": "recordings/one.csv"}])
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["diagnose", str(write_case(data)), "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "zone hood: 1 usable bin(s)" in lines[0]
    assert not out.exists()


def test_frictionless_liners_make_wall_friction_untestable(paper_case_dict, write_case, tmp_path):
    """A bench wall friction of 0 is valid input; the wall-friction effect is a factor on it
    and cannot act, so it is reported untestable (found by the fuzz campaign: it divided by
    zero in the effect's prior)."""
    from tests.conftest import set_key

    data = set_key(paper_case_dict, "liners.polystone.wall_friction", 0.0)
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["diagnose", str(write_case(data)), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "wall friction (the chute liners' bench wall friction is 0, and a factor on it cannot act)" in res.output
    fits = {c["effect"]: c for c in json.loads((out / "diagnosis.json").read_text())["candidates"]}
    assert fits["wall_friction"]["applicable"] is False
