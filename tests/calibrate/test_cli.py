"""The calibrate, bench and sweep commands: exit codes, one-line messages, no overwrite,
and the sweep's emitted jobs run as they are written and collect to the local result."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from tests.conftest import CASES

SLUMP = CASES / "calibration" / "uow_pellets_slump.yaml"
MEASURED = CASES / "calibration" / "uow_pellets_slump_measured.csv"
HOOD = CASES / "dem" / "uow_hood_table3_test2.yaml"
TABLE3 = CASES / "sweeps" / "table3.csv"
FACTORIAL = CASES / "sweeps" / "table3_factorial.csv"


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def one_line_error(res, code=2):
    assert res.exit_code == code, res.output
    lines = [line for line in res.output.strip().splitlines() if line.strip()]
    assert lines[-1].startswith("Error: ") and "Traceback" not in res.output
    return lines[-1]


@pytest.mark.parametrize("command", [["calibrate"], ["calibrate", "slump"], ["calibrate", "hopper"], ["bench"], ["sweep"]])
def test_help_reads_well(command):
    res = run(*command, "--help")
    assert res.exit_code == 0 and "Usage: " in res.output
    assert len(res.output.split("\n\n")[1].split()) >= 5


@pytest.mark.parametrize("text, words", [
    ("quantity,value,uncertainty\nheap_radius_m,0.2,0.01\n", "line 2: unknown quantity 'heap_radius_m'"),
    ("quantity,value,uncertainty\nheap_diameter_m,0.2,-1\n", "line 2: expected uncertainty > 0"),
    ("quantity;value;uncertainty\n", "line 1: expected the header"),
])
def test_bad_measured_file_is_one_line_and_writes_nothing(tmp_path, text, words):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    out = tmp_path / "out"
    line = one_line_error(run("calibrate", "slump", SLUMP, "--measured", bad, "--out", out))
    assert str(bad) in line and words in line
    assert not out.exists()


def test_missing_measured_file(tmp_path):
    line = one_line_error(run("calibrate", "slump", SLUMP, "--measured", tmp_path / "none.csv", "--out", tmp_path / "o"))
    assert "file not found" in line


@pytest.mark.parametrize("args, words", [
    (["--parameter", "material.bulk_density_kgm3"], "material.bulk_density_kgm3: cannot be calibrated"),
    (["--parameter", "liners.glass.wall_friction"], "liners.glass.wall_friction: unknown liner 'glass'"),
    (["--parameter", "material.particle_friction"], "give the bracketing values with --values"),
    (["--values", "0,1.5"], "material.rolling_friction: expected values in 0..1"),
    (["--parameter", "material.restraint", "--values", "0,1.5"], "material.restraint: expected values in 0..1"),
])
def test_bad_parameter_or_bracket_names_the_key(tmp_path, args, words):
    out = tmp_path / "out"
    line = one_line_error(run("calibrate", "slump", SLUMP, "--measured", MEASURED, "--out", out, *args))
    assert words in line
    assert not out.exists()


def test_values_must_be_numbers(tmp_path):
    res = run("calibrate", "slump", SLUMP, "--measured", MEASURED, "--out", tmp_path / "o", "--values", "0,high")
    assert res.exit_code == 2 and "--values" in res.output


def test_existing_output_is_not_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    keep = out / "calibration.json"
    keep.write_text("{}")
    line = one_line_error(run("calibrate", "slump", SLUMP, "--measured", MEASURED, "--out", out))
    assert "--overwrite" in line and keep.read_text() == "{}"


def test_bench_bad_set_key_names_it(tmp_path):
    line = one_line_error(run("bench", "slump", SLUMP, "--out", tmp_path / "b", "--set", "material.restraint=1.7"))
    assert "material.restraint" in line and "less than or equal to 1" in line
    assert not (tmp_path / "b").exists()


def test_missing_engine_is_one_line(tmp_path):
    line = one_line_error(run("bench", "slump", SLUMP, "--out", tmp_path / "b", "--liggghts", tmp_path / "no_liggghts"), 3)
    assert "LIGGGHTS not found" in line


# ---------------------------------------------------------------------------- sweep
def test_bad_vary_key_names_the_key_path_and_writes_nothing(tmp_path):
    out = tmp_path / "s"
    line = one_line_error(run("sweep", HOOD, "--vary", "material.particle_fricton=0.2,0.3", "--out", out))
    assert "material.particle_fricton: unknown key" in line
    line = one_line_error(run("sweep", HOOD, "--vary", "liners.polystone.wall_friction=0.3,2.0", "--out", out))
    assert "liners.polystone.wall_friction" in line and "1.5" in line
    assert not out.exists()


def test_bad_design_row_names_key_and_line(tmp_path):
    design = tmp_path / "d.csv"
    design.write_text("run,material.restraint\na,0.5\nb,1.4\n")
    line = one_line_error(run("sweep", HOOD, "--design", design, "--out", tmp_path / "s"))
    assert "material.restraint" in line and f"({design}, line 3)" in line


def test_sweep_usage_errors(tmp_path):
    assert run("sweep", HOOD, "--out", tmp_path / "s").exit_code == 2  # neither --vary nor --design
    assert run("sweep", HOOD, "--vary", "material.restraint=0.5", "--design", TABLE3, "--out", tmp_path / "s").exit_code == 2
    assert run("sweep", HOOD, "--vary", "material.restraint", "--out", tmp_path / "s").exit_code == 2
    assert run("sweep", "--collect", tmp_path, HOOD).exit_code == 2
    line = one_line_error(run("sweep", "--collect", tmp_path))
    assert "not a chute sweep folder" in line


def test_table3_factorial_with_roberts(tmp_path):
    """Roberts over the paper's Table 3 factors: wall friction slows the exit, particle
    friction does not enter the continuum model at all (the paper's DEM: 'little to no
    effect')."""
    out = tmp_path / "s"
    res = run("sweep", HOOD, "--design", FACTORIAL, "--out", out)
    assert res.exit_code == 0, res.output
    t = pd.read_csv(out / "sweep.csv")
    assert len(t) == 6 and set(t.status) == {"ok"}
    assert list(t.columns[:3]) == ["run", "material.particle_friction", "liners.polystone.wall_friction"]
    for mu_p, g in t.groupby("material.particle_friction"):
        v = g.sort_values("liners.polystone.wall_friction").hood_exit_v_mps.to_numpy()
        assert v[0] > v[1] > v[2]
    by_wall = t.groupby("liners.polystone.wall_friction").hood_exit_v_mps
    assert (by_wall.max() - by_wall.min()).max() < 1e-12
    for name in ("hood_exit_v_mps.png", "hood_entry_v_mps.png", "velocity_hood.png", "sweep_velocity.csv", "sweep_plan.json"):
        assert (out / name).is_file(), name
    prof = pd.read_csv(out / "sweep_velocity.csv")
    assert set(prof.run) == set(t.run) and set(prof.zone) == {"hood"}
    # a second sweep into the same folder is refused and leaves it as it was
    before = (out / "sweep.csv").read_text()
    line = one_line_error(run("sweep", HOOD, "--vary", "material.restraint=0.5", "--out", out))
    assert "--overwrite" in line and (out / "sweep.csv").read_text() == before
    assert run("sweep", HOOD, "--vary", "material.restraint=0.5", "--out", out, "--overwrite").exit_code == 0
    assert len(pd.read_csv(out / "sweep.csv")) == 1


def test_parallel_local_sweep_equals_serial(tmp_path):
    args = ["sweep", HOOD, "--vary", "liners.polystone.wall_friction=0.282,0.35,0.45", "--model", "roberts"]
    assert run(*args, "--out", tmp_path / "a").exit_code == 0
    assert run(*args, "--out", tmp_path / "b", "--jobs", "2").exit_code == 0
    a, b = (pd.read_csv(tmp_path / x / "sweep.csv") for x in "ab")
    pd.testing.assert_frame_equal(a, b)
    assert list(a.run) == ["run_001", "run_002", "run_003"]


def test_emitted_jobs_run_anywhere_and_collect_to_the_local_result(tmp_path):
    """--emit-jobs writes self-contained commands (run from the sweep folder, here copied
    elsewhere as another machine would hold it) and a SLURM array script; --collect
    gathers them into the same sweep.csv as a local run."""
    jobs = tmp_path / "jobs"
    design = tmp_path / "two.csv"
    design.write_text("".join(TABLE3.read_text().splitlines(keepends=True)[:-3]))  # tests 1 and 2 (each job starts Python)
    res = run("sweep", HOOD, "--design", design, "--out", jobs, "--emit-jobs")
    assert res.exit_code == 0, res.output
    lines = (jobs / "jobs.txt").read_text().splitlines()
    assert len(lines) == 2 and all(line.startswith("chute -q flow cases/") for line in lines)
    slurm = (jobs / "slurm_array.sh").read_text()
    assert "#SBATCH --array=1-2" in slurm and 'sed -n "${SLURM_ARRAY_TASK_ID}p" jobs.txt' in slurm
    assert not (jobs / "runs").exists() or not any((jobs / "runs").iterdir())  # nothing ran
    elsewhere = tmp_path / "node" / "sweep"
    shutil.copytree(jobs, elsewhere)
    env = dict(os.environ, PATH=str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", ""))
    procs = [subprocess.Popen(["bash", "-c", line], cwd=elsewhere, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
             for line in lines]  # the jobs are independent: run them at once, as the array would
    for p in procs:
        output, _ = p.communicate(timeout=300)
        assert p.returncode == 0, output
    res = run("sweep", "--collect", elsewhere)
    assert res.exit_code == 0, res.output
    assert run("sweep", HOOD, "--design", design, "--out", tmp_path / "local").exit_code == 0
    assert (elsewhere / "runs" / "test1" / "flow.png").is_file()  # what chute flow writes besides the tables
    pd.testing.assert_frame_equal(pd.read_csv(elsewhere / "sweep.csv"), pd.read_csv(tmp_path / "local" / "sweep.csv"))


def test_collect_reports_missing_runs(tmp_path):
    jobs = tmp_path / "jobs"
    assert run("sweep", HOOD, "--design", TABLE3, "--out", jobs, "--emit-jobs").exit_code == 0
    res = run("sweep", "--collect", jobs)
    assert res.exit_code == 3 and "5 of 5 run(s) failed" in res.output
    t = pd.read_csv(jobs / "sweep.csv")
    assert set(t.status) == {"missing"}


# ---------------------------------------------------------------------------- calibrate's folder swap
BENCH_RUNS = Path(__file__).resolve().parents[1] / "data" / "bench_runs"


def _earlier_calibration(out: Path) -> dict[str, str]:
    """An earlier calibration folder's files (what a failed new one must leave as they are)."""
    (out / "runs" / "restraint_0").mkdir(parents=True)
    files = {"calibration.json": '{"earlier": true}\n', "calibration.csv": "quantity\n",
             "runs/restraint_0/screen.log": "earlier run\n"}
    for name, text in files.items():
        (out / name).write_text(text)
    return files


def test_failed_calibration_leaves_the_earlier_folder_whole(tmp_path):
    """A real engine failure inside the calibration (the engine exits 1 at once: /bin/false
    as --liggghts) with --overwrite: exit 3, the earlier OUT unchanged file for file, the
    failed attempt kept in OUT.failed and the message saying so."""
    out = tmp_path / "out"
    out.mkdir()
    files = _earlier_calibration(out)
    res = run("calibrate", "slump", SLUMP, "--measured", MEASURED, "--out", out, "--overwrite", "--liggghts", "/bin/false")
    line = one_line_error(res, 3)
    assert f"{out}.failed" in line and "still holds the earlier result" in line
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == sorted(files)
    assert all((out / name).read_text() == text for name, text in files.items())
    assert (out.parent / "out.failed" / "runs").is_dir()
    assert not list(tmp_path.glob(".out.*"))  # no temporary folder left beside OUT


def test_reanalyse_reads_the_runs_in_out_and_stores_them_relative(tmp_path):
    """--reanalyse over the recorded real slump run (the same run at both bracket values,
    so no quantity can determine the parameter: a result, exit 2 as the measurements cannot
    determine it, see test_undetermined_by_the_runs_is_a_run_failure for exit 3): the new
    calibration.json names its runs relative to OUT, the runs stay in OUT, the earlier
    outputs are replaced, nothing is left beside OUT."""
    from chutecli.calibrate.procedure import run_folders

    out = tmp_path / "out"
    for name in ("restraint_0", "restraint_1"):
        shutil.copytree(BENCH_RUNS / "slump", out / "runs" / name)
    (out / "calibration.json").write_text('{"earlier": true}\n')
    res = run("calibrate", "slump", SLUMP, "--measured", MEASURED, "--out", out, "--reanalyse", "--no-confirm",
              "--parameter", "material.restraint", "--seeds", "1")
    line = one_line_error(res, 2)
    assert "no measured quantity determines material.restraint" in line
    assert "heap_diameter_m: this test cannot determine it" in line
    import json

    s = json.loads((out / "calibration.json").read_text())
    assert {k: r["directory"] for k, r in s["runs"].items()} == {"0": "runs/restraint_0", "1": "runs/restraint_1"}
    assert run_folders(out) == {"0": out / "runs" / "restraint_0", "1": out / "runs" / "restraint_1"}
    for name in ("restraint_0", "restraint_1"):
        assert (out / "runs" / name / "bench.json").is_file()
        assert sorted(p.name for p in (out / "runs" / name / "dumps").iterdir()) == \
            sorted(p.name for p in (BENCH_RUNS / "slump" / "dumps").iterdir())
    assert not list(tmp_path.glob(".out.*"))
    # moved elsewhere, the folder still finds its runs
    moved = tmp_path / "moved"
    out.rename(moved)
    assert all(p.is_dir() for p in run_folders(moved).values())


def test_undetermined_by_the_runs_is_a_run_failure(tmp_path):
    """A run that left a quantity unmeasured is a run failure (exit 3), not bad input: the
    recorded real hopper run cut after its 5th kept frame (0.42 s after the gate opened,
    the hopper not yet discharged), at both bracket values, measures no discharge time."""
    out = tmp_path / "out"
    for name in ("restraint_0", "restraint_1"):
        shutil.copytree(BENCH_RUNS / "hopper", out / "runs" / name)
        dumps = sorted((out / "runs" / name / "dumps").iterdir(), key=lambda p: int(p.stem.split("_")[1]))
        for late in dumps[5:]:
            late.unlink()
    res = run("calibrate", "hopper", CASES / "calibration" / "uow_pellets_hopper.yaml",
              "--measured", CASES / "calibration" / "uow_pellets_hopper_measured.csv",
              "--out", out, "--reanalyse", "--no-confirm", "--parameter", "material.restraint", "--seeds", "1")
    line = one_line_error(res, 3)
    assert "discharge_time_s: fewer than two runs measured this quantity" in line
    assert "results in" in line and (out / "calibration.json").is_file()  # a result all the same


def test_reanalyse_refuses_runs_of_another_test(tmp_path):
    """--reanalyse of a hopper calibration over the recorded slump run: one line naming the
    run's manifest, exit 3, nothing written (it was an internal error: no slump run measures
    the hopper's discharge time)."""
    out = tmp_path / "out"
    for name in ("restraint_0", "restraint_1"):
        shutil.copytree(BENCH_RUNS / "slump", out / "runs" / name)
    (out / "calibration.json").write_text('{"earlier": true}\n')
    res = run("calibrate", "hopper", CASES / "calibration" / "uow_pellets_hopper.yaml",
              "--measured", CASES / "calibration" / "uow_pellets_hopper_measured.csv",
              "--out", out, "--reanalyse", "--no-confirm", "--parameter", "material.restraint", "--seeds", "1")
    line = one_line_error(res, 3)
    assert line == (f"Error: {out / 'runs' / 'restraint_0' / 'run.json'}: a slump run, not a hopper run: "
                    "--reanalyse measures the hopper runs of this calibration")
    assert (out / "calibration.json").read_text() == '{"earlier": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_run_folders_reads_the_absolute_paths_of_older_calibrations(tmp_path):
    import json

    from chutecli.calibrate.procedure import run_folders

    old = {"runs": {"0": {"directory": "/somewhere/out/runs/restraint_0"}},
           "confirm": {"directory": "/somewhere/out/runs/confirm_restraint_0.5"}}
    (tmp_path / "calibration.json").write_text(json.dumps(old))
    assert run_folders(tmp_path) == {"0": Path("/somewhere/out/runs/restraint_0"),
                                     "confirm": Path("/somewhere/out/runs/confirm_restraint_0.5")}


def test_reanalyse_without_runs_is_refused_and_touches_nothing(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "calibration.json").write_text("{}")
    line = one_line_error(run("calibrate", "slump", SLUMP, "--measured", MEASURED, "--out", out, "--reanalyse",
                              "--parameter", "material.restraint"))
    assert "--reanalyse: no run at material.restraint = 0" in line
    assert (out / "calibration.json").read_text() == "{}" and not list(tmp_path.glob(".out.*"))
