"""A small version of the diagnosis proof, for real: LIGGGHTS makes the baseline and a
recording with air drag concealed; `chute diagnose` sees only the case handed on and its
recordings (the full proof: benchmarks/diagnose_proof.py, results in docs/diagnosis.md)."""

from __future__ import annotations

import json
import shutil

import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from tests.conftest import CASES

TRANSFER = CASES / "diagnose" / "smoke_transfer.yaml"

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("proof")
    base, drag, null = root / "base", root / "drag", root / "null"
    r = CliRunner()
    for args in (["dem", "run", str(TRANSFER), "--out", str(base)],
                 ["synth", str(TRANSFER), "--out", str(drag), "--effect", "air_drag=2.0", "--seed", "4"],
                 # a null: the baseline run itself, sampled the way the rig records with its own seed
                 ["synth", str(TRANSFER), "--out", str(null), "--dem-from", str(base), "--seed", "9"]):
        res = r.invoke(cli, ["-q", *args])
        assert res.exit_code == 0, res.output
    return base, drag, null


def _diagnose(case_dir, base, out, *extra):
    res = CliRunner().invoke(cli, ["diagnose", str(case_dir / "case.yaml"), "--dem", str(base), "--out", str(out), *extra])
    assert res.exit_code == 0, res.output
    return json.loads((out / "diagnosis.json").read_text())


def test_concealed_drag_is_named_and_recovered(runs, tmp_path):
    base, drag, _ = runs
    d = _diagnose(drag, base, tmp_path / "d", "--confirm-dem")
    assert d["verdict"] == "air_drag" or any("air_drag" in g for g in d["indistinguishable"])
    fit = {c["effect"]: c for c in d["candidates"]}["air_drag"]
    # strength 2 (terminal velocity 4.7 m/s) concealed; the DEM's drag and the surrogate's
    # differ in detail, so the check is that the 95 % interval holds it or the estimate is
    # within a factor 1.5
    lo, hi = fit["interval"]
    assert lo <= 2.0 <= hi or 2.0 / 1.5 <= fit["value"] <= 2.0 * 1.5
    assert fit["heldout_rmse_after"] < fit["heldout_rmse_before"]
    # DEM re-run with the fitted drag in the deck: closer to the recordings than without
    # (only a single named effect is confirmed; an ambiguous verdict leaves nothing to run)
    c = d["confirmation"]
    if d["verdict"] == "air_drag":
        assert c["effect"] == "air_drag" and c["improved"] is True
        assert "fix drag all addforce" in (tmp_path / "d" / "dem_air_drag_op0" / "in.transfer").read_text()
    else:
        assert c is None


def test_null_recording_gives_none(runs, tmp_path):
    base, _, null = runs
    d = _diagnose(null, base, tmp_path / "n")
    assert d["verdict"] == "none", d["summary"]
