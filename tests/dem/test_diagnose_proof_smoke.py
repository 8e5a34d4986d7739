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


#: The resolve stage of the CI version: two candidates, one DEM value each besides the baseline
#: (a linear emulator), both runs at once - two smoke runs of DEM.
RESOLVE = ["--resolve", "--effect", "air_drag", "--effect", "wall_friction", "--resolve-top", "2",
           "--resolve-points", "1", "--jobs", "2"]


def test_concealed_drag_is_named_and_recovered(runs, tmp_path):
    base, drag, _ = runs
    d = _diagnose(drag, base, tmp_path / "d", "--confirm-dem", *RESOLVE)
    assert d["verdict"] == "air_drag" or any("air_drag" in g for g in d["indistinguishable"])
    assert not any(line.startswith("Unexplained") for line in d["summary"])
    # the DEM stage: both candidates run in DEM, refitted on their emulated responses; the
    # concealed drag (strength 2) lies in the DEM fit's 95 % interval, or within a factor
    # 1.25 of it (the emulator is a line through the baseline and the screening's value)
    r = d["resolve"]
    assert r["screening_verdict"] in ("air_drag", "ambiguous")
    dem = {c["effect"]: c for c in r["candidates"]}
    assert set(dem) == {"air_drag", "wall_friction"}
    # the null and one value each, plus one value beyond the edge for a refit that stopped at
    # its emulator's edge (at most one round: resolve.EXTEND_ROUNDS)
    extended = {w["effect"]: w for w in r["extended"]}
    for e, c in dem.items():
        assert len(c["values_run"]) == (3 if e in extended else 2), c["values_run"]
        assert c["emulator"] == ("quadratic" if e in extended else "linear")
        if e in extended:
            assert extended[e]["value"] in c["values_run"]
    assert r["edge_extension"] == []  # nothing left to extend after the round
    lo, hi = dem["air_drag"]["interval"]
    assert lo <= 2.0 <= hi or 2.0 / 1.25 <= dem["air_drag"]["value"] <= 2.0 * 1.25
    assert dem["air_drag"]["chi2"] < dem["air_drag"]["chi2_baseline"]
    assert sum(r["probabilities"].values()) == pytest.approx(1.0)
    assert r["verdict"] == d["verdict"]
    # the report shows the DEM stage: its verdict beside the screening's, one row per candidate
    # with the DEM refit's chi-square (baseline run and fitted) as diagnosis.json has them
    from chutecli.report.html import _num

    html = (tmp_path / "d" / "report.html").read_text()
    table = html.split('id="diagnosis-resolve"', 1)[1].split("</section>", 1)[0]
    assert f"<td class=\"text\">{r['screening_verdict']}</td>" in table and f"<b>{r['verdict']}</b>" in table
    rows = table.split('id="resolve-candidates"', 1)[1].split("</table>", 1)[0].split("<tr>")[2:]
    assert len(rows) == len(dem)
    for row, c in zip(rows, r["candidates"]):
        assert row.startswith(f"<td class=\"text\">{c['effect']}</td>")
        assert f">{_num(c['chi2_baseline'])}<" in row and f">{_num(c['chi2'])}<" in row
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
    # the same resolve as jobs for a cluster, then collected: the emitted commands name the
    # same runs; with the finished runs put in place, --collect gives the local result
    emitted = tmp_path / "e"
    _diagnose(drag, base, emitted, *RESOLVE[:-2], "--emit-jobs")
    jobs = (emitted / "resolve" / "op0" / "jobs.txt").read_text().splitlines()
    assert sorted(j.split()[4] for j in jobs) == ["cases/air_drag_1.yaml", "cases/wall_friction_1.yaml"]
    assert (emitted / "resolve" / "op0" / "slurm_array.sh").is_file()
    shutil.copytree(tmp_path / "d" / "resolve" / "op0" / "runs", emitted / "resolve" / "op0" / "runs")
    collected = _diagnose(drag, base, tmp_path / "e", *RESOLVE[:-2], "--collect")
    if not r["extended"]:
        assert collected["resolve"]["verdict"] == r["verdict"]
        assert collected["resolve"]["candidates"] == r["candidates"]
        assert collected["resolve"]["edge_extension"] == []
    else:  # the cluster's jobs had no extension: --collect names the value the local run added
        assert [(w["effect"], w["value"]) for w in collected["resolve"]["edge_extension"]] == [
            (w["effect"], w["value"]) for w in r["extended"]]


def test_null_recording_gives_none(runs, tmp_path):
    base, _, null = runs
    d = _diagnose(null, base, tmp_path / "n")
    assert d["verdict"] == "none", d["summary"]
