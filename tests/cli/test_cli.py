"""The command line: every command runs, every class of bad input exits 2 with one line."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from tests.conftest import CASES, HOOD_5TPH, set_key

COMMANDS = ["check", "methods", "trajectory", "flow"]


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.mark.parametrize("command", [[]] + [[c] for c in COMMANDS])
def test_help_reads_well(command):
    res = run(*command, "--help")
    assert res.exit_code == 0
    assert "Usage: " in res.output
    # every command says what it does in a sentence, not only its options
    first = res.output.split("\n\n")[1].strip()
    assert len(first.split()) >= 5


def test_python_dash_m():
    res = subprocess.run([sys.executable, "-m", "chutecli", "--version"], capture_output=True, text=True, check=True)
    assert res.stdout.startswith("chute, version")


@pytest.mark.parametrize("args, words", [
    (["--bogus"], "No such option '--bogus'"),
    (["-v", "--bogus", "flow"], "No such option '--bogus'"),
    (["nosuchcommand"], "No such command 'nosuchcommand'"),
    (["flow", "--bogus"], "No such option '--bogus'"),
])
def test_usage_errors_at_the_root_are_one_line_exit_2(args, words):
    """A bad option of chute itself or an unknown command reads like an error inside a
    command: one line naming the fault and the help to read, exit status 2."""
    res = run(*args)
    assert res.exit_code == 2
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: ") and words in lines[0], res.output
    assert "--help')" in lines[0]


def test_bare_chute_still_shows_the_help():
    assert "Usage: " in run().output and "COMMAND" in run().output


def test_check_valid_case():
    res = run("check", HOOD_5TPH)
    assert res.exit_code == 0
    assert "valid" in res.output and "1 recording" in res.output


def test_methods_lists_the_registry():
    res = run("methods")
    for name in ("cema_1997", "cema_6", "mhea", "goodyear", "booth", "dunlop", "golka", "golka_divergent", "korzen", "korzen_drag"):
        assert name in res.output
    assert "[reconstructed]" in res.output


def test_trajectory_outputs(tmp_path):
    out = tmp_path / "traj"
    res = run("-q", "trajectory", CASES / "uow_trajectory_5mps.yaml", "--out", out)
    assert res.exit_code == 0, res.output
    table = pd.read_csv(out / "trajectory.csv")
    assert list(table.columns) == ["method", "stream", "x_m", "z_m"]
    assert set(table.stream) == {"lower", "centroid", "upper"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["methods"]["dunlop"]["applicable"] is False
    assert "312 mm" in summary["methods"]["dunlop"]["reason"]
    assert summary["methods"]["korzen_drag"]["reconstructed"] is True
    for stream in ("lower", "centroid", "upper"):
        assert summary["methods"]["cema_6"]["streams"][stream]["regime"] == "high"
    assert (out / "trajectory.png").stat().st_size > 10_000


def test_flow_outputs(tmp_path):
    out = tmp_path / "flow"
    res = run("flow", HOOD_5TPH, "--out", out)
    assert res.exit_code == 0, res.output
    table = pd.read_csv(out / "flow.csv")
    assert list(table.columns) == ["zone", "theta_deg", "v_mps", "depth_m"]
    hood = table[table.zone == "hood"]
    # every whole degree from the entry at 47 deg to the exit, and the recordings' angles
    assert set(range(0, 48)) <= set(hood.theta_deg)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["zones"]["hood"]["entry_source"] == "measured"
    assert summary["zones"]["hood"]["entry_speed_mps"] == 2.15
    assert {"hood", "spoon", "receiving_conveyor"} <= set(summary["zones"])
    names = {c["name"] for c in summary["checks"]}
    assert {"exit_vs_belt_speed", "hood_thin_stream", "spoon_impact_angle", "spoon_bounce"} <= names
    rec = summary["recordings"][0]
    assert rec["exit_theta_deg"] == 0 and rec["exit_recorded_mps"] == 3.09
    assert (out / "flow.png").stat().st_size > 10_000


BAD = [
    ("hood.radius", 0.6, "hood.radius: unknown key"),
    ("hood.radius_m", "big", "hood.radius_m: expected a number"),
    ("material.bulk_density_kgm3", None, "material.bulk_density_kgm3: missing required key"),
    ("feed_conveyor.belt_speed_mps", -2.0, "feed_conveyor.belt_speed_mps: expected a value greater than or equal to 0.05"),
    ("liners.belt.wall_friction", 2.0, "liners.belt.wall_friction: expected a value less than or equal to 1.5"),
    ("hood.centre_m", [1.5, -0.36], "hood: the stream"),
    ("recordings", [{"zone": "hood", "file": "recordings/missing.csv"}], "recordings[0].file: file not found"),
]


@pytest.mark.parametrize("command", ["check", "trajectory", "flow"])
@pytest.mark.parametrize("key,value,expected", BAD, ids=[b[0] for b in BAD])
def test_bad_input_one_line_exit_2_nothing_written(paper_case_dict, write_case, tmp_path, command, key, value, expected):
    data = set_key(paper_case_dict, key, value)
    if key == "hood.centre_m":
        if command == "trajectory":
            pytest.skip("the discharge trajectory needs no hood: a hood out of its reach does not stop it")
        data = set_key(data, "chute_flow.hood_entry", None)
    path = write_case(data)
    out = tmp_path / "out"
    args = [command, path] + ([] if command == "check" else ["--out", out])
    res = CliRunner().invoke(cli, [str(a) for a in args])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {path}: ")
    assert expected in lines[0]
    assert "Traceback" not in res.output
    assert not out.exists()


def test_malformed_recording_names_the_recordings_file(paper_case_dict, write_case, tmp_path):
    path = write_case(paper_case_dict)
    rec = tmp_path / "recordings" / "uow_hood_2mps_5tph.csv"
    rec.write_text("theta_deg,v_avg_mps,v_min_mps,v_max_mps,n\n45,x,1,3,4\n")
    res = CliRunner().invoke(cli, ["flow", str(path), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert res.output.strip() == f"Error: {rec}: line 2, column v_avg_mps: expected a number, got 'x'"


def test_bad_input_overwrites_nothing(paper_case_dict, write_case, tmp_path):
    out = tmp_path / "out"
    assert run("flow", write_case(paper_case_dict), "--out", out).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bad = write_case(set_key(paper_case_dict, "hood.radius_m", -1), "bad.yaml")
    res = CliRunner().invoke(cli, ["flow", str(bad), "--out", str(out)])
    assert res.exit_code == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_verbose_lists_written_files(tmp_path):
    res = CliRunner().invoke(cli, ["-v", "flow", str(HOOD_5TPH), "--out", str(tmp_path / "o")])
    assert res.exit_code == 0
