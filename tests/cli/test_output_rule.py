"""One output-folder rule for every command, the documented exit statuses, and the
internal-error line (docs/hardening-runs.md)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from click.testing import CliRunner

from chutecli.cli.main import EXIT_STATUSES, cli
from tests.conftest import CASES, HOOD_5TPH

SMOKE = CASES / "smoke_hood.yaml"
SLUMP = CASES / "calibration" / "smoke_slump.yaml"
SLUMP_MEASURED = CASES / "calibration" / "uow_pellets_slump_measured.csv"

#: Every command that writes an output folder, with what it needs besides --out.
WRITERS = {
    "trajectory": ["trajectory", CASES / "uow_trajectory_5mps.yaml"],
    "flow": ["flow", HOOD_5TPH],
    "compare": ["compare", HOOD_5TPH],
    "diagnose": ["diagnose", HOOD_5TPH],
    "synth": ["synth", SMOKE],
    "dem render": ["dem", "render", SMOKE],
    "dem run": ["dem", "run", SMOKE],
    "calibrate": ["calibrate", "slump", SLUMP, "--measured", SLUMP_MEASURED],
    "bench": ["bench", "slump", SLUMP],
    "sweep": ["sweep", HOOD_5TPH, "--vary", "liners.polystone.wall_friction=0.3,0.4"],
    "design": ["design", CASES / "design" / "uow_rig.yaml"],
    "view": ["view", CASES / "dem" / "results" / "uow_hood_table3_test2"],
}


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], prog_name="chute")


def _one_line(res, status: int) -> str:
    assert res.exit_code == status, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    return lines[0]


@pytest.mark.parametrize("command", WRITERS)
@pytest.mark.parametrize("out", ["", "."])
def test_an_empty_out_is_refused_by_every_command(command, out, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = _one_line(_run(*WRITERS[command], "--out", out), 2)
    assert "--out" in line and "expected a folder for the outputs" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", WRITERS)
def test_a_folder_of_results_is_refused_by_every_command(command, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.csv").write_text("an earlier result\n")
    line = _one_line(_run(*WRITERS[command], "--out", out), 2)
    assert f"{out} already holds files" in line and "--overwrite" in line
    assert [p.name for p in out.iterdir()] == ["earlier.csv"]


@pytest.mark.parametrize("command", ["flow", "trajectory", "compare", "dem render"])
@pytest.mark.parametrize("where", ["under a file", "in /proc"])
def test_an_impossible_out_is_one_line_exit_2(command, where, tmp_path):
    (tmp_path / "a_file").write_text("x")
    out = tmp_path / "a_file" / "out" if where == "under a file" else Path("/proc/chute-cannot-write-here")
    line = _one_line(_run(*WRITERS[command], "--out", out), 2)
    assert line.startswith("Error: --out: cannot ")


@pytest.mark.parametrize("command", ["flow", "trajectory", "diagnose"])
def test_overwrite_replaces_the_folder_whole(command, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.csv").write_text("from an earlier version\n")
    res = _run(*WRITERS[command], "--out", out, "--overwrite")
    assert res.exit_code == 0, res.output
    assert not (out / "stale.csv").exists()  # nothing of the earlier folder survives next to the new results
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]  # no temporary sibling left


def test_files_are_created_with_the_users_umask(tmp_path):
    """Every output file gets 0666 & ~umask (mkstemp alone made them 0600)."""
    old = os.umask(0o027)
    try:
        res = _run("flow", HOOD_5TPH, "--out", tmp_path / "out")
    finally:
        os.umask(old)
    assert res.exit_code == 0, res.output
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "out").iterdir()}
    assert modes and set(modes.values()) == {0o640}, modes
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o750


def test_diagnose_writes_nothing_when_it_fails_late(tmp_path, monkeypatch):
    """A failure after the diagnosis (here in the report writer) leaves no partial outputs:
    they are written beside OUT and swapped in only at the end."""
    import chutecli.report.html as html

    def broken(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(html, "write_report", broken)
    out = tmp_path / "out"
    res = _run("diagnose", HOOD_5TPH, "--out", out)
    line = _one_line(res, 1)
    assert line.startswith("Error: internal error: OSError: [Errno 28] No space left on device; details in ")
    assert not out.exists() and list(tmp_path.iterdir()) == []
    Path(line.rsplit("details in ", 1)[1]).unlink()  # the temporary log this test made


def test_an_unexpected_exception_is_an_internal_error_line_with_its_log(tmp_path, monkeypatch):
    import chutecli.predict.transfer as transfer

    def bug(*args, **kwargs):
        raise ZeroDivisionError("division by zero in a place nobody checked")

    monkeypatch.setattr(transfer, "predict_flow", bug)
    res = _run("flow", HOOD_5TPH, "--out", tmp_path / "out")
    line = _one_line(res, 1)
    assert line.startswith("Error: internal error: ZeroDivisionError: division by zero in a place nobody checked; "
                           "details in ")
    log = Path(line.rsplit("details in ", 1)[1])
    assert log.is_file() and "Traceback" in log.read_text() and "predict_flow" not in line
    log.unlink()


def test_an_internal_error_in_a_run_folder_logs_there(tmp_path, monkeypatch):
    """With a folder to hand (dem analyse DIRECTORY), the traceback goes into it."""
    import chutecli.analysis.dem_reduce as dem_reduce

    def bug(*args, **kwargs):
        raise KeyError("arcs")

    monkeypatch.setattr(dem_reduce, "reduce_run", bug)
    line = _one_line(_run("dem", "analyse", tmp_path), 1)
    assert line.endswith(f"details in {tmp_path / 'chute-error.log'}")
    assert "KeyError" in (tmp_path / "chute-error.log").read_text()


def test_exit_statuses_are_documented():
    help_text = " ".join(_run("--help").output.split())
    for code in EXIT_STATUSES:
        assert f"{code} " in help_text
    assert "2 bad input" in help_text and "3 engine or run failure" in help_text and "1 internal error" in help_text
    page = (Path(__file__).resolve().parents[2] / "docs" / "hardening-runs.md").read_text()
    for code in EXIT_STATUSES:
        assert f"| {code} |" in page


def test_usage_errors_are_one_line_exit_2():
    line = _one_line(_run("flow"), 2)
    assert line == "Error: Missing argument 'CASE'. (see 'chute flow --help')"
