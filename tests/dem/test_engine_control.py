"""Engine control: the wall-clock watchdog, the --timeout values refused, engine paths made
absolute, "not executable" said apart from "not found", failure messages naming only the
logs that exist, and a failed --overwrite run that leaves the earlier run whole.

Tests that claim engine behaviour run the real LIGGGHTS; the watchdog and the logs-named
tests use a tiny shell script that prints nothing (they claim nothing about DEM).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.dem.engine import DECK_NAME, EngineProfile, Progress
from chutecli.errors import EngineError, OptionError
from tests.conftest import CASES

SMOKE = CASES / "smoke_hood.yaml"
needs_liggghts = pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed")


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], prog_name="chute")


def _one_line(res, status):
    assert res.exit_code == status, res.output
    lines = [line for line in res.output.strip().splitlines() if not line.startswith("[")]  # progress bar lines
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    return lines[0]


def _script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return path


def test_the_watchdog_stops_an_engine_that_prints_nothing(tmp_path):
    """A 1 s limit stops a silent 60 s process within the stop sequence's first step
    (SIGINT, 5 s grace): the engine's own wall time (start to stop, in the manifest) is under
    6 s, where the old check waited for output; the command as a whole ends long before the
    process's 60 s (its render time before the engine starts is not what is tested here)."""
    silent = _script(tmp_path / "silent_engine", "exec sleep 60")
    out = tmp_path / "run"
    t0 = time.monotonic()
    res = _run("dem", "run", SMOKE, "--out", out, "--liggghts", silent, "--timeout", 1, "--no-analyse")
    wall = time.monotonic() - t0
    line = _one_line(res, 3)
    assert "ran past its 1 s timeout and was stopped" in line
    assert f"logs kept in {out}" in line
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["wall_time_s"] < 6.0, manifest["wall_time_s"]
    assert wall < 30.0, wall
    assert manifest["status"] == "failed" and "timeout" in manifest["failure"]
    assert manifest["failure"].endswith(f"logs kept in {out}")  # where it is, not the temporary folder it was made in


@pytest.mark.parametrize("command", [
    ["dem", "run", SMOKE], ["bench", "slump", CASES / "calibration" / "smoke_slump.yaml"],
    ["calibrate", "slump", CASES / "calibration" / "smoke_slump.yaml", "--measured",
     CASES / "calibration" / "uow_pellets_slump_measured.csv"],
    ["sweep", SMOKE, "--vary", "material.restraint=0.5,0.6", "--model", "dem"], ["synth", SMOKE],
    ["compare", SMOKE, "--run-dem"], ["diagnose", SMOKE, "--confirm-dem"],
], ids=lambda c: " ".join(map(str, c[:2])).replace(str(CASES) + "/", ""))
def test_every_engine_command_takes_the_same_timeout(command, tmp_path):
    line = _one_line(_run(*command, "--out", tmp_path / "r", "--timeout", "nan"), 2)
    assert "--timeout" in line and "expected a finite number of seconds > 0, got nan" in line
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("value", ["nan", "-1", "0", "inf", "-inf"])
def test_a_timeout_must_be_finite_and_positive(value, tmp_path):
    line = _one_line(_run("dem", "run", SMOKE, "--out", tmp_path / "r", "--timeout", value), 2)
    assert "--timeout" in line and "expected a finite number of seconds > 0" in line
    assert not (tmp_path / "r").exists()
    with pytest.raises(OptionError):
        EngineProfile.find(timeout_s=float(value))


def test_failure_names_only_the_logs_that_exist(tmp_path):
    """An engine that dies before opening log.liggghts: the message names screen.log only."""
    dying = _script(tmp_path / "dying_engine", "exit 7")
    line = _one_line(_run("dem", "run", SMOKE, "--out", tmp_path / "r", "--liggghts", dying), 3)
    assert "the engine exited with status 7" in line
    assert "screen.log" in line and "log.liggghts" not in line


def test_not_executable_is_not_not_found(tmp_path):
    plain = tmp_path / "liggghts_copy"
    plain.write_text("not a program\n")
    with pytest.raises(EngineError, match="is not executable"):
        EngineProfile.find(plain)
    with pytest.raises(EngineError, match="does not exist"):
        EngineProfile.find(tmp_path / "missing" / "liggghts")
    with pytest.raises(EngineError, match="is a folder"):
        EngineProfile.find(tmp_path)


def test_a_non_executable_file_on_path_is_named(tmp_path, monkeypatch):
    (tmp_path / "liggghts").write_text("not a program\n")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CHUTE_LIGGGHTS", raising=False)
    with pytest.raises(EngineError, match=f"found at {tmp_path / 'liggghts'} but it is not executable"):
        EngineProfile.find()


@needs_liggghts
def test_a_relative_engine_path_runs_from_the_run_folder(tmp_path, monkeypatch):
    """`--liggghts bin/liggghts` given in one folder starts the real engine in the run folder
    (another one): the path is made absolute before the run."""
    (tmp_path / "bin").mkdir()
    os.symlink(shutil.which("liggghts"), tmp_path / "bin" / "liggghts")
    monkeypatch.chdir(tmp_path)
    profile = EngineProfile.find("bin/liggghts")
    assert profile.executable.is_absolute() and profile.executable.is_file()
    run_dir = tmp_path / "elsewhere"
    run_dir.mkdir()
    (run_dir / DECK_NAME).write_text("units si\nnot_a_command 1 2 3\n")
    progress = Progress(duration_s=1.0)
    profile.run(run_dir, DECK_NAME, progress)
    screen = (run_dir / "screen.log").read_text()
    assert "LIGGGHTS" in screen and "not_a_command" in screen  # the engine itself ran and read the deck


@needs_liggghts
@pytest.mark.dem
def test_a_failed_overwrite_leaves_the_earlier_run_whole(tmp_path):
    """The real engine stopped by --timeout while re-running into a folder of results: the
    folder still holds the earlier run (its manifest, its tables, which still check out as
    its own), the failed run is in OUT.failed with its logs, and compare --dem reads the
    earlier run while refusing the failed one."""
    from tests.analysis.test_synth import recorded_run_dir

    out = recorded_run_dir(tmp_path / "run")
    assert _run("dem", "analyse", out, "--steady-from", 0.5).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    res = _run("dem", "run", SMOKE, "--out", out, "--overwrite", "--timeout", 3)
    line = _one_line(res, 3)
    failed = out.with_name("run.failed")
    assert line.endswith(f"logs kept in {failed} ({out} still holds the earlier result)"), line
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert "LIGGGHTS" in (failed / "screen.log").read_text()
    assert json.loads((failed / "run.json").read_text())["status"] == "failed"
    assert not (failed / "dem_velocity.csv").exists()
    report = tmp_path / "report"
    ok = _run("compare", CASES / "smoke_hood.yaml", "--out", report, "--dem", out)
    assert ok.exit_code == 0, ok.output
    refused = _one_line(_run("compare", CASES / "smoke_hood.yaml", "--out", tmp_path / "r2", "--dem", failed), 2)
    assert "not a DEM result: missing dem_velocity.csv" in refused


def test_tables_not_of_the_manifests_run_are_refused(tmp_path):
    """A table changed after its run wrote it, or copied from another run, is refused by
    compare --dem and diagnose --dem (exit 3), naming the table."""
    from tests.analysis.test_synth import recorded_run_dir

    runs = []
    for name in ("a", "b"):
        d = recorded_run_dir(tmp_path / name)
        assert _run("dem", "analyse", d, "--steady-from", 0.5 if name == "a" else 0.8).exit_code == 0
        runs.append(d)
    a, b = runs
    shutil.copyfile(b / "dem_velocity.csv", a / "dem_velocity.csv")  # b's table next to a's manifest
    for command in ("compare", "diagnose"):
        line = _one_line(_run(command, CASES / "smoke_hood.yaml", "--out", tmp_path / f"o_{command}", "--dem", a), 3)
        assert line.startswith(f"Error: {a / 'dem_velocity.csv'}: changed since run ")
    summary = json.loads((b / "summary.json").read_text())
    manifest = json.loads((b / "run.json").read_text())
    assert summary["run_id"] == manifest["run_id"] == manifest["tables"]["run_id"]
    manifest["tables"]["run_id"] = "0" * 32  # the tables recorded under another run
    (b / "run.json").write_text(json.dumps(manifest))
    line = _one_line(_run("compare", CASES / "smoke_hood.yaml", "--out", tmp_path / "o3", "--dem", b), 3)
    assert f"the tables belong to run {'0' * 32}, not to this run" in line
