"""Dump parsing and engine-output parsing on files recorded from a real LIGGGHTS run
(tests/data/smoke_run/README.md says how they were made)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from chutecli.dem.dumps import DumpError, dump_files, iter_frames, read_dump
from chutecli.dem.engine import EngineProfile, Progress, describe_failure
from chutecli.io import check_output_folder
from chutecli.errors import EngineError, OutputExistsError
from tests.conftest import ROOT

RUN = ROOT / "tests" / "data" / "smoke_run"


def test_dump_columns_come_from_the_header():
    (frame,) = read_dump(RUN / "particles_21540.dump")
    assert frame.timestep == 21540
    assert list(frame.columns) == ["id", "type", "x", "y", "z", "vx", "vy", "vz", "radius", "mass"]
    assert frame.n_atoms == len(np.unique(frame["id"])) > 1000
    # every particle's mass is ρ 4/3 π r³ of the smoke case (919.2 kg/m³, 10 mm), to the dump's 6 digits
    assert np.allclose(frame["mass"], 919.2 * 4 / 3 * math.pi * frame["radius"] ** 3, rtol=1e-5)
    assert np.allclose(frame["radius"], 0.005)
    assert set(np.unique(frame["type"])) == {1.0, 2.0}  # free and restrained populations
    lo, hi = frame.box_lo, frame.box_hi
    for axis, name in enumerate("xyz"):
        assert np.all((frame[name] >= lo[axis]) & (frame[name] <= hi[axis]))
    with pytest.raises(DumpError, match="no column 'omegax'"):
        frame["omegax"]


def test_restrained_share_matches_the_case():
    """80 % restraint by mass: the restrained type's share of the particles is 0.8
    within the binomial scatter of ~2000 draws (3 sigma = 0.027)."""
    (frame,) = read_dump(RUN / "particles_21540.dump")
    share = np.mean(frame["type"] == 2)
    assert share == pytest.approx(0.8, abs=0.027)


def test_truncated_dump_is_refused(tmp_path):
    text = (RUN / "particles_10770.dump").read_text().splitlines()
    broken = tmp_path / "broken.dump"
    broken.write_text("\n".join(text[:-5]) + "\n")
    with pytest.raises(DumpError, match="does not hold 1772 rows of 10 numbers"):
        list(iter_frames(broken))
    notdump = tmp_path / "x.dump"
    notdump.write_text("hello\n")
    with pytest.raises(DumpError, match="not a LIGGGHTS dump"):
        list(iter_frames(notdump))


def test_progress_reads_the_real_screen_output():
    manifest = json.loads((RUN / "run.json").read_text())
    progress = Progress(duration_s=manifest["duration_s"])
    moved = 0
    for line in (RUN / "screen.log").read_text().splitlines(keepends=True):
        moved += progress.feed(line)
    assert moved > 50
    assert progress.sim_time_s == pytest.approx(manifest["duration_s"], rel=1e-3)
    assert progress.atoms == manifest["final_atoms"]
    assert progress.inserted_kg == pytest.approx(manifest["inserted_kg"])
    assert progress.delivered_kg == pytest.approx(manifest["delivered_kg"])
    # check/timestep/gran's Rayleigh fraction is the deck's own
    assert progress.rayleigh_fraction == pytest.approx(manifest["timestep_fraction"], rel=1e-6)
    assert progress.errors == []
    assert describe_failure(RUN, progress, 0) is None
    assert "ETA" in progress.line()


def test_error_lines_are_reported():
    progress = Progress(duration_s=1.0)
    progress.feed("ERROR: Unknown command: foo (../input.cpp:253)\n")
    assert describe_failure(Path("."), progress, 1) == "ERROR: Unknown command: foo (../input.cpp:253)"


def test_missing_engine_says_how_to_install(monkeypatch):
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.delenv("CHUTE_LIGGGHTS", raising=False)
    with pytest.raises(EngineError, match="apt-get install liggghts"):
        EngineProfile.find()
    monkeypatch.setenv("CHUTE_LIGGGHTS", "/no/such/liggghts")
    with pytest.raises(EngineError, match="CHUTE_LIGGGHTS"):
        EngineProfile.find()
    with pytest.raises(EngineError, match="--liggghts"):
        EngineProfile.find("/no/such/binary")


def test_mpi_argument_list(tmp_path):
    hosts = tmp_path / "hosts"
    hosts.write_text("localhost slots=2\n")
    p = EngineProfile(Path("/usr/bin/liggghts"), 2, Path("/usr/bin/mpirun"), hosts)
    argv = p.argv("in.transfer")
    assert argv[0] == "/usr/bin/mpirun" and argv[-3:] == ["/usr/bin/liggghts", "-in", "in.transfer"]
    assert argv[argv.index("-np") + 1] == "2" and argv[argv.index("--hostfile") + 1] == str(hosts)
    assert ("--allow-run-as-root" in argv) == (os.geteuid() == 0)
    assert EngineProfile(Path("/usr/bin/liggghts")).argv("d") == ["/usr/bin/liggghts", "-in", "d"]


def test_run_directory_is_never_silently_overwritten(tmp_path):
    (tmp_path / "old.txt").write_text("earlier result")
    with pytest.raises(OutputExistsError, match="--overwrite"):
        check_output_folder(tmp_path, overwrite=False)
    assert (tmp_path / "old.txt").read_text() == "earlier result"


# --------------------------------------------------------------------------- binary dumps
BIN_RUN = RUN.parent / "smoke_run_bin"


def test_binary_dump_holds_the_text_dumps_frame_at_full_precision():
    """Same frame from one real run in both formats; the text rounds to 6 significant
    digits, hence the tolerance (relative 1e-5, absolute 1e-9 for zeros)."""
    (binary,) = list(iter_frames(BIN_RUN / "particles_4000.bin"))
    (text,) = read_dump(BIN_RUN / "particles_4000.dump")
    assert binary.timestep == text.timestep == 4000
    assert binary.n_atoms == text.n_atoms == 650
    assert list(binary.columns) == list(text.columns)
    for name in text.columns:
        np.testing.assert_allclose(binary[name], text[name], rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(binary.box_lo, text.box_lo, rtol=1e-5)


def test_binary_dump_without_column_names_or_truncated_is_a_one_line_error(tmp_path):
    data = (BIN_RUN / "particles_4000.bin").read_bytes()
    lone = tmp_path / "particles_4000.bin"
    lone.write_bytes(data)
    with pytest.raises(DumpError, match="columns.txt"):
        list(iter_frames(lone))
    (tmp_path / "columns.txt").write_text("id x y z\n")
    with pytest.raises(DumpError, match="10 columns, 4 named"):
        list(iter_frames(lone))
    (tmp_path / "columns.txt").write_text((BIN_RUN / "columns.txt").read_text())
    lone.write_bytes(data[: len(data) // 2])
    with pytest.raises(DumpError, match="truncated"):
        list(iter_frames(lone))


def test_dump_files_prefer_binary_and_fall_back_to_text(tmp_path):
    for name in ("particles_20.dump", "particles_3.dump"):
        (tmp_path / name).write_text("")
    assert [p.name for p in dump_files(tmp_path)] == ["particles_3.dump", "particles_20.dump"]
    (tmp_path / "particles_7.bin").write_bytes(b"")
    assert [p.name for p in dump_files(tmp_path)] == ["particles_7.bin"]
