"""Every class of damaged DEM run folder through ``chute dem analyse``: one line naming the
file (and the line, for a dump), the documented exit status, no traceback.

Each class is made from the recorded real run (tests/data/smoke_run, see its README),
copied into tmp_path and damaged there.  The undamaged copy analyses cleanly (the first
test), so every failure below is the damage's.  docs/hardening-runs.md counts the classes.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from tests.conftest import ROOT

RUN = ROOT / "tests" / "data" / "smoke_run"
MID, LAST = "particles_10770.dump", "particles_21540.dump"
#: The recorded series holds two frames, so the steady window is given (as synth --dem-from does).
STEADY_FROM = "0.5"


def _recorded(target: Path) -> Path:
    (target / "dumps").mkdir(parents=True)
    shutil.copyfile(RUN / "run.json", target / "run.json")
    for name in (MID, LAST):
        shutil.copyfile(RUN / name, target / "dumps" / name)
    return target


def _analyse(directory: Path):
    return CliRunner().invoke(cli, ["dem", "analyse", str(directory), "--steady-from", STEADY_FROM])


# ---------------------------------------------------------------------------- damage
def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True)


def cut_mid_line(d):
    text = (d / "dumps" / LAST).read_bytes()
    (d / "dumps" / LAST).write_bytes(text[: len(text) // 2 - 7])  # inside a row, mid-number


def cut_in_header(d):
    (d / "dumps" / LAST).write_text("".join(_lines(d / "dumps" / LAST)[:5]))


def _edit_header(d, old, new):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[8] = lines[8].replace(old, new)
    path.write_text("".join(lines))


def renamed_column(d):
    _edit_header(d, " vx ", " v_x ")


def missing_column(d):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[8] = lines[8].replace(" vx ", " ")
    for i in range(9, len(lines)):  # the column goes from every row too: a consistent dump without vx
        fields = lines[i].split()
        del fields[5]
        lines[i] = " ".join(fields) + " \n"
    path.write_text("".join(lines))


def _set_count(d, delta):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[3] = f"{int(lines[3]) + delta}\n"
    path.write_text("".join(lines))


def atom_count_too_high(d):
    _set_count(d, +1)


def atom_count_too_low(d):
    _set_count(d, -1)


def binary_garbage(d):
    (d / "dumps" / LAST).write_bytes(bytes(range(256)) * 40)


def empty_dump(d):
    (d / "dumps" / LAST).write_bytes(b"")


def words_in_numbers(d):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[20] = lines[20].replace(lines[20].split()[3], "abc", 1)
    path.write_text("".join(lines))


def nan_in_numbers(d):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[20] = lines[20].replace(lines[20].split()[4], "nan", 1)
    path.write_text("".join(lines))


def text_before_first_frame(d):
    path = d / "dumps" / LAST
    path.write_text("written by hand\n" + path.read_text())


def bad_box_bounds(d):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[5] = "0.2 -0.2\n"  # low above high
    path.write_text("".join(lines))


def timestep_not_integer(d):
    path = d / "dumps" / LAST
    lines = _lines(path)
    lines[1] = "21540.5\n"
    path.write_text("".join(lines))


def duplicate_particle_id(d):
    path = d / "dumps" / LAST
    lines = _lines(path)
    fields = lines[10].split()
    fields[0] = lines[9].split()[0]
    lines[10] = " ".join(fields) + " \n"
    path.write_text("".join(lines))


def stray_matching_file(d):
    (d / "dumps" / "particles_backup.dump").write_text("a copy kept by hand\n")


def folder_named_like_a_dump(d):
    (d / "dumps" / "particles_99999.dump").mkdir()


def renamed_dump(d):
    (d / "dumps" / LAST).rename(d / "dumps" / "particles_5.dump")


def two_files_one_step(d):
    shutil.copyfile(d / "dumps" / LAST, d / "dumps" / "particles_021540.dump")


def no_dumps_folder(d):
    shutil.rmtree(d / "dumps")


def empty_dumps_folder(d):
    for p in (d / "dumps").iterdir():
        p.unlink()


def no_manifest(d):
    (d / "run.json").unlink()


def empty_manifest(d):
    (d / "run.json").write_text("")


def manifest_not_json(d):
    (d / "run.json").write_text('{"timestep_s": 5e-5,\n  "deck": in.transfer\n}')


def manifest_a_list(d):
    (d / "run.json").write_text("[1, 2, 3]\n")


def manifest_not_utf8(d):
    (d / "run.json").write_bytes(b'{"case_name": "\xff\xfe"}')


def _edit_manifest(d, **changes):
    data = json.loads((d / "run.json").read_text())
    for key, value in changes.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    (d / "run.json").write_text(json.dumps(data))


def manifest_missing_key(d):
    _edit_manifest(d, timestep_s=None)


def manifest_wrong_type(d):
    _edit_manifest(d, timestep_s="fast")


def manifest_negative_timestep(d):
    _edit_manifest(d, timestep_s=-5e-5)


def manifest_bad_arc(d):
    data = json.loads((d / "run.json").read_text())
    data["arcs"]["hood"]["radius_m"] = 0
    (d / "run.json").write_text(json.dumps(data))


def manifest_of_a_bench_run(d):
    shutil.copyfile(ROOT / "tests" / "data" / "bench_runs" / "slump" / "run.json", d / "run.json")


def manifest_is_a_folder(d):
    (d / "run.json").unlink()
    (d / "run.json").mkdir()


def failed_run(d):
    _edit_manifest(d, status="failed", failure="DEM run failed: ERROR: Lost atoms")


#: class -> (damage, exit status, file the message names, line it names or None, words of the message)
DAMAGED: dict[str, tuple[Callable, int, str, int | None, str]] = {
    "dump cut mid-line": (cut_mid_line, 3, f"dumps/{LAST}", None, "the file ends mid-line"),
    "dump cut inside a frame header": (cut_in_header, 3, f"dumps/{LAST}", 6, "found 'the end of the file'"),
    "column renamed": (renamed_column, 3, f"dumps/{LAST}", 9, "dump has no column 'vx'"),
    "column missing": (missing_column, 3, f"dumps/{LAST}", 9, "dump has no column 'vx'"),
    "atom count above the rows": (atom_count_too_high, 3, f"dumps/{LAST}", 10, "its header says"),
    "atom count below the rows": (atom_count_too_low, 3, f"dumps/{LAST}", 10, "its header says"),
    "binary garbage": (binary_garbage, 3, f"dumps/{LAST}", 1, "not a LIGGGHTS dump"),
    "empty dump": (empty_dump, 3, f"dumps/{LAST}", 1, "the file is empty"),
    "words among the numbers": (words_in_numbers, 3, f"dumps/{LAST}", 21, "expected 10 numbers, found"),
    "nan among the numbers": (nan_in_numbers, 3, f"dumps/{LAST}", 21, "not finite"),
    "text before the first frame": (text_before_first_frame, 3, f"dumps/{LAST}", 1, "expected 'ITEM: TIMESTEP'"),
    "box bounds low above high": (bad_box_bounds, 3, f"dumps/{LAST}", 6, "two finite box bounds"),
    "time step not an integer": (timestep_not_integer, 3, f"dumps/{LAST}", 2, "the time step"),
    "a particle id twice": (duplicate_particle_id, 3, f"dumps/{LAST}", 9, "lists a particle id twice"),
    "stray file named like a dump": (stray_matching_file, 3, "dumps/particles_backup.dump", None, "stray file"),
    "folder named like a dump": (folder_named_like_a_dump, 3, "dumps/particles_99999.dump", None, "found a folder"),
    "dump renamed to another step": (renamed_dump, 3, "dumps/particles_5.dump", 2, "the file name says step 5"),
    "two files for one step": (two_files_one_step, 3, f"dumps/{LAST}", None, "two dump files for step"),
    "no dumps folder": (no_dumps_folder, 3, "dumps", None, "dump folder not found"),
    "empty dumps folder": (empty_dumps_folder, 3, "dumps", None, "0 dump frame(s)"),
    "run.json missing": (no_manifest, 3, "", None, "not a chute DEM run (no run.json)"),
    "run.json empty": (empty_manifest, 3, "run.json", 1, "not valid JSON"),
    "run.json not JSON": (manifest_not_json, 3, "run.json", 2, "not valid JSON"),
    "run.json a list": (manifest_a_list, 3, "run.json", None, "expected a JSON object, got list"),
    "run.json not UTF-8": (manifest_not_utf8, 3, "run.json", None, "not UTF-8"),
    "run.json key missing": (manifest_missing_key, 3, "run.json", None, "timestep_s: missing required key"),
    "run.json key of the wrong type": (manifest_wrong_type, 3, "run.json", None, "timestep_s: expected a number"),
    "run.json time step below 0": (manifest_negative_timestep, 3, "run.json", None, "timestep_s: expected a value greater than 0"),
    "run.json arc of radius 0": (manifest_bad_arc, 3, "run.json", None, "arcs.hood.radius_m: expected a value greater than 0"),
    "run.json of a bench run": (manifest_of_a_bench_run, 3, "run.json", None, "not a chute transfer run"),
    "run.json a folder": (manifest_is_a_folder, 3, "", None, "not a chute DEM run (no run.json)"),
    "run that failed": (failed_run, 3, "run.json", None, "the run failed (DEM run failed: ERROR: Lost atoms)"),
}


def test_the_undamaged_copy_analyses(tmp_path):
    res = _analyse(_recorded(tmp_path / "run"))
    assert res.exit_code == 0, res.output
    assert (tmp_path / "run" / "dem_velocity.csv").is_file()


@pytest.mark.parametrize("name", DAMAGED)
def test_damaged_run_is_one_line_with_its_exit_status(tmp_path, name):
    damage, status, file, line, words = DAMAGED[name]
    d = _recorded(tmp_path / "run")
    damage(d)
    res = _analyse(d)
    assert res.exit_code == status, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    where = str(d / file) if file else str(d)
    assert lines[0].startswith(f"Error: {where}{':' + str(line) if line else ''}:"), lines[0]
    assert words in lines[0], lines[0]
    assert not (d / "dem_velocity.csv").exists()  # nothing written for a run that could not be read


def _zero_atom_frame(step: int) -> str:
    return (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n0\nITEM: BOX BOUNDS ff ff ff\n-0.42557 1.13348\n"
            "-0.2 0.2\n-1.36 0.320197\nITEM: ATOMS id type x y z vx vy vz radius mass \n")


def test_a_valid_zero_atom_frame_is_read(tmp_path):
    """A run's first dump, before any particle is inserted, holds no atoms (LIGGGHTS writes
    the header alone): it is a frame like any other and the run analyses."""
    d = _recorded(tmp_path / "run")
    (d / "dumps" / "particles_0.dump").write_text(_zero_atom_frame(0))
    res = _analyse(d)
    assert res.exit_code == 0, res.output


def test_a_run_of_zero_atom_frames_only_says_so(tmp_path):
    """Stated outcome when every frame is empty: the run analyses (exit 0) and says that no
    particle rode the hood or the spoon, with empty tables."""
    d = _recorded(tmp_path / "run")
    for name in (MID, LAST):
        step = int(re.findall(r"\d+", name)[0])
        (d / "dumps" / name).write_text(_zero_atom_frame(step))
    res = _analyse(d)
    assert res.exit_code == 0, res.output
    assert "warning: no particles rode the hood in the steady window" in res.output
    assert "warning: no particles rode the spoon in the steady window" in res.output


def test_count_is_what_the_docs_say():
    text = (ROOT / "docs" / "hardening-runs.md").read_text()
    classes = len(DAMAGED) + 2  # and the two zero-atom outcomes
    assert f"{classes} classes of damaged run" in text


def test_a_new_analysis_replaces_the_particle_files_and_records_them(tmp_path):
    """particles/ is rebuilt whole on every analysis: a frame of an earlier analysis (here a
    wider steady window) or one left by hand does not survive beside the new ones, and
    run.json records each particle file with its SHA-256 under the run's id, as the tables;
    particles.pvd names exactly the new frames."""
    from chutecli.dem.manifest import check_tables, file_sha256, read_manifest
    from chutecli.errors import RunError

    d = _recorded(tmp_path / "run")
    assert _analyse(d).exit_code == 0  # from 0.5 s: both recorded frames (0.60 s and 1.20 s)
    wide = sorted(p.name for p in (d / "particles").iterdir())
    (d / "particles" / "particles_1.vtu").write_text("left by hand\n")
    res = CliRunner().invoke(cli, ["dem", "analyse", str(d), "--steady-from", "0.9"])  # the last frame only
    assert res.exit_code == 0, res.output
    narrow = sorted(p.name for p in (d / "particles").iterdir())
    assert narrow and set(narrow) < set(wide)  # the later window keeps fewer frames; the others are gone
    from chutecli.paraview import read_pvd

    assert [Path(str(e["file"])).name for e in read_pvd(d / "particles.pvd")] == narrow
    manifest = read_manifest(d)
    recorded = {k: v for k, v in manifest.tables.files.items() if k.startswith("particles/")}
    assert manifest.tables.run_id == manifest.run_id
    assert recorded == {f"particles/{n}": file_sha256(d / "particles" / n) for n in narrow}
    assert check_tables(d, manifest, tuple(recorded)) is None
    (d / "particles" / narrow[0]).write_text("edited\n")
    with pytest.raises(RunError, match="changed since run"):
        check_tables(d, manifest, tuple(recorded))
    assert not [p for p in d.iterdir() if p.name.startswith(".")]  # no temporary folder left


def _analysed_without_dumps(d: Path) -> Path:
    """The recorded run analysed (both frames to particles/*.vtu and particles.pvd), then its
    dumps deleted, as a user keeping the tables and particle files of a run does: the report's
    sketch then comes from the last particle file."""
    assert _analyse(_recorded(d)).exit_code == 0
    shutil.rmtree(d / "dumps")
    return d


def test_the_particle_sketch_reads_only_this_runs_particle_files(tmp_path):
    """last_particles reads a particle file only when run.json records it with its SHA-256: the
    recorded last frame reads back (float32: 7 significant digits against the dump's 6); a later
    file left by hand is not in particles.pvd and not read, and without the .pvd (the files then
    taken by their step) it is refused; the mid-run frame's file swapped in under the last frame's
    name is refused, and so is an edited particles.pvd."""
    from chutecli.analysis.dem_tables import last_particles
    from chutecli.dem.dumps import read_dump
    from chutecli.errors import RunError

    d = _analysed_without_dumps(tmp_path / "run")
    x, z, source = last_particles(d)
    frame = read_dump(RUN / LAST)[-1]
    assert source == "particles_21540.vtu"
    np.testing.assert_allclose(x, frame["x"], rtol=1e-6)
    np.testing.assert_allclose(z, frame["z"], rtol=1e-6)
    stray = d / "particles" / "particles_99999.vtu"
    shutil.copyfile(d / "particles" / "particles_21540.vtu", stray)
    assert last_particles(d)[2] == "particles_21540.vtu"
    pvd = (d / "particles.pvd").read_text()
    (d / "particles.pvd").write_text(pvd.replace("particles_10770", "particles_99999"))
    with pytest.raises(RunError, match=r"particles\.pvd: changed since run"):
        last_particles(d)
    (d / "particles.pvd").unlink()
    with pytest.raises(RunError, match=r"particles_99999\.vtu: not a table of run"):
        last_particles(d)
    stray.unlink()
    shutil.copyfile(d / "particles" / "particles_10770.vtu", d / "particles" / "particles_21540.vtu")
    with pytest.raises(RunError, match=r"particles_21540\.vtu: changed since run"):
        last_particles(d)


def test_compare_refuses_a_swapped_particle_file_in_one_line(tmp_path):
    """Through `chute compare --dem`: exit 3, one line naming the file, nothing written."""
    d = _analysed_without_dumps(tmp_path / "run")
    shutil.copyfile(d / "particles" / "particles_10770.vtu", d / "particles" / "particles_21540.vtu")
    out = tmp_path / "cmp"
    res = CliRunner().invoke(cli, ["compare", str(ROOT / "cases" / "smoke_hood.yaml"), "--dem", str(d), "--out", str(out)])
    assert res.exit_code == 3, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {d / 'particles' / 'particles_21540.vtu'}: changed since run")
    assert not out.exists()


def test_a_damaged_particle_file_is_a_run_error_naming_it(tmp_path):
    from chutecli.errors import RunError
    from chutecli.paraview import read_particles

    d = _analysed_without_dumps(tmp_path / "run")
    path = d / "particles" / "particles_21540.vtu"
    raw = path.read_bytes()
    path.write_bytes(raw[: len(raw) // 2])  # cut in the middle of its data
    with pytest.raises(RunError, match=r"particles_21540\.vtu: not a particle VTU file"):
        read_particles(path)
    path.write_text("not xml at all\n")
    with pytest.raises(RunError, match=r"particles_21540\.vtu: not a particle VTU file"):
        read_particles(path)
