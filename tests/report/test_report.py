"""The comparison report: `chute compare` end to end, its files, its numbers and its escaping."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.predict.transfer import predict_flow
from chutecli.report.views import roberts_centroid
from chutecli.spec.loader import load_case
from tests.conftest import CASES, HOOD_5TPH, set_key

HOOD_28TPH = CASES / "uow_hood_2mps_28tph.yaml"
SMOKE = CASES / "smoke_hood.yaml"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def hood_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "out"
    res = run("compare", HOOD_5TPH, HOOD_28TPH, "--out", out, "--mu-e", 0.303, "--mu-e", 0.551, "--dem", "NONE", "--dem", "none")
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def dem_report(tmp_path_factory):
    """The one real DEM run of this module (smoke case, about 20 s), through --run-dem."""
    if shutil.which("liggghts") is None:
        pytest.skip("LIGGGHTS is not installed (make setup installs it)")
    out = tmp_path_factory.mktemp("dem_report") / "out"
    res = run("compare", SMOKE, "--out", out, "--run-dem", "--mu-e", 0.303)
    assert res.exit_code == 0, res.output
    return out


def test_outputs_and_summary_numbers(hood_report):
    html = (hood_report / "report.html").read_text()
    pngs = sorted(p.name for p in hood_report.glob("*.png"))
    assert pngs == ["case1_geometry.png", "case1_hood_velocity.png", "case2_geometry.png", "case2_hood_velocity.png"]
    assert html.count("<img ") == len(pngs)
    for name in ("comparison.csv", "case1_inputs.csv", "case1_errors.csv", "case1_bins.csv", "case1_checks.csv",
                 "case2_errors.csv", "summary.json"):
        assert (hood_report / name).is_file(), name
    summary = json.loads((hood_report / "summary.json").read_text())
    table = pd.read_csv(hood_report / "comparison.csv")
    assert len(summary["comparison"]) == len(table) == 6  # 2 cases x 3 Roberts variants (hood recordings only)
    row = next(r for r in summary["comparison"] if r["case"] == "UOW hood, 2 m/s, 5 t/h" and r["method"] == "Roberts, μE = 0.303")
    assert row["exit_error_pct"] == pytest.approx(8.8, abs=0.15)  # the paper's +8.8 % (see test_comparison)
    csv_row = table[(table.case == row["case"]) & (table.method == row["method"])].iloc[0]
    assert csv_row.exit_error_pct == pytest.approx(row["exit_error_pct"], rel=1e-5)  # CSV keeps 6 digits
    assert f"{row['exit_error_pct']:+.1f}" in html  # and the report shows it, to a tenth of a percent
    checks = {c["name"] for c in summary["cases"][0]["checks"]}
    assert {"exit_vs_belt_speed", "hood_thin_stream", "hood_stall", "spoon_bounce"} <= checks
    assert "range-based estimate" in html and "range/4" in html


def test_report_is_self_contained(hood_report):
    html = (hood_report / "report.html").read_text()
    assert not re.search(r"(src|href)\s*=\s*[\"']?(https?:|//|file:)", html, re.I)
    assert "<link" not in html and "url(" not in html and "@import" not in html
    assert len(re.findall(r'<img src="data:image/png;base64,', html)) == 4


def test_case_text_is_escaped(write_case, paper_case_dict, tmp_path):
    data = set_key(paper_case_dict, "name", "<script>alert(1)</script>")
    data = set_key(data, "description", "a & b <b>bold</b>")
    data = set_key(data, "recordings.0.label", "<img src=x onerror=alert(2)>")
    path = write_case(data)
    out = tmp_path / "xss"
    res = run("compare", path, "--out", out)
    assert res.exit_code == 0, res.output
    html = (out / "report.html").read_text()
    assert "<script>alert(1)</script>" not in html and "<img src=x" not in html and "<b>bold" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "&lt;img src=x onerror=alert(2)&gt;" in html and "a &amp; b" in html
    assert html.count("<script>") == 1  # only the report's own plot check


@pytest.mark.parametrize("args, message", [
    (["--dem", "NONE"], "once per case"),
    (["--dem", "NONE", "--dem", "NONE", "--run-dem"], "not both"),
    (["--dem", "NONE", "--dem", "/no/such/dir"], "DEM result directory not found"),
    (["--mu-e", "0"], "--mu-e"),
    (["--mu-e", "2"], "--mu-e"),
])
def test_bad_options_exit_2_and_write_nothing(tmp_path, args, message):
    out = tmp_path / "bad"
    res = run("compare", HOOD_5TPH, HOOD_28TPH, "--out", out, *args)
    assert res.exit_code == 2 and message in res.output
    assert not out.exists()


def test_bad_case_is_one_line(write_case, paper_case_dict, tmp_path):
    path = write_case(set_key(paper_case_dict, "hood.radius_m", -1))
    res = run("compare", path, "--out", tmp_path / "x")
    assert res.exit_code == 2 and "hood.radius_m" in res.output and len(res.output.strip().splitlines()) == 1


@pytest.mark.dem
def test_dem_run_and_report(dem_report):
    html = (dem_report / "report.html").read_text()
    summary = json.loads((dem_report / "summary.json").read_text())
    dem_dir = dem_report / "dem_1"
    for name in ("dem_velocity.csv", "dem_trajectory.csv", "summary.json", "run.json"):
        assert (dem_dir / name).is_file()
    rows = [r for r in summary["comparison"] if r["kind"] == "dem"]
    assert rows and rows[0]["zone"] == "hood" and rows[0]["bins"] >= 5
    # the coarse smoke run is no result, but its hood exit lies within 25 % of Table 2's
    assert abs(rows[0]["exit_error_pct"]) < 25
    assert "DEM (dem_1)" in html and "mass balance" in html
    pngs = list(dem_report.glob("*.png"))
    # geometry with particles, hood, spoon (DEM only), the DEM liner maps
    assert html.count("<img ") == len(pngs) == 4
    assert 'id="liners"' in html and "No wear life: no wear constant was given" in html


@pytest.mark.dem
def test_liner_section_shows_the_runs_peaks_belt_and_an_escaped_wear_basis(dem_report, tmp_path):
    # The section's numbers are the DEM run's summary.json and Roberts' liner loads, printed to
    # 3 significant figures; the wear life is thickness / (k x peak wear power) to the same 3
    # figures; the user's --wear-source reaches the page escaped, like the case text.
    from chutecli.report.liner_report import YEAR_S

    out = tmp_path / "wear"
    res = run("compare", SMOKE, "--out", out, "--dem", dem_report / "dem_1", "--wear-constant", 2e-12,
              "--liner-thickness", 0.01, "--wear-source", "<script>alert(3)</script> & a guess")
    assert res.exit_code == 0, res.output
    html = (out / "report.html").read_text()
    assert "<script>alert(3)" not in html and "&lt;script&gt;alert(3)&lt;/script&gt; &amp; a guess" in html
    dem = json.loads((dem_report / "dem_1" / "summary.json").read_text())
    section = json.loads((out / "summary.json").read_text())["cases"][0]["liners"]
    rows = {r["mesh"]: r for r in section["liners"]}
    for mesh, peaks in dem["liners"]["peaks"].items():
        row = rows[mesh]
        assert row["pressure"] == f"{peaks['normal_pressure_pa']['peak']:.3g}"
        assert f"θ = {peaks['normal_pressure_pa']['theta_deg']:.1f}°" in row["pressure_at"]
        wear = peaks["wear_power_wm2"]["peak"]
        if wear > 0:
            life = 0.01 / (2e-12 * wear)
            expected = f"{life / YEAR_S:.3g} years" if life >= YEAR_S else f"{life / 3600:.3g} h"
            assert row["life"] == expected, mesh
        assert f"<td>{row['pressure']}</td>" in html
    flow = predict_flow(load_case(SMOKE)).liner_loads()
    analytic = {r["zone"]: r for r in section["analytic"]}
    assert analytic["hood"]["impact"] == f"{flow['hood']['impact_pressure_pa']:.3g}"
    belt = dict(section["belt"])
    offset = dem["belt_load"]["centroid_offset_m"]
    assert belt["centroid offset from the centre line (+ left of travel)"].startswith(f"{1000 * offset:.1f} mm")
    assert f"{100 * dem['belt_load']['spill_share']:.1f} %" in html


@pytest.mark.dem
def test_dem_directory_given_per_case_with_none(dem_report, tmp_path):
    out = tmp_path / "mixed"
    res = run("compare", SMOKE, HOOD_28TPH, "--out", out, "--dem", dem_report / "dem_1", "--dem", "NONE")
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases"][0]["dem"] is not None and summary["cases"][1]["dem"] is None
    assert any(r["kind"] == "dem" for r in summary["cases"][0]["errors"])
    assert not any(r["kind"] == "dem" for r in summary["cases"][1]["errors"])


def test_a_stream_deeper_than_its_arc_is_drawn_inside_it():
    # a spoon running to 160 deg: near its stall Roberts' stream (depth = q / v) grows deeper than
    # the spoon's radius; the 3-D view's centroid used to be drawn at a negative radius (an internal
    # error in compare and diagnose, fuzz seed 2029).
    case = load_case(HOOD_5TPH)
    case = case.model_copy(update={"spoon": case.spoon.model_copy(update={"theta_end_deg": 160.0})})
    flow = predict_flow(case)
    assert np.nanmax(flow.spoon.depth_m) > case.spoon.radius_m  # the case this test is about
    points, speeds = roberts_centroid(flow)
    assert len(points) and np.all(np.isfinite(points)) and np.all(np.isfinite(speeds))
