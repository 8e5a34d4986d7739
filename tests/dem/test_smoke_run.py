"""The real LIGGGHTS engine on the smoke case (about 20 s on one core): the whole
render -> run -> analyse chain, and what its tables say about the physics."""

from __future__ import annotations

import json
import math
import os
import shutil

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.constants import G
from chutecli.dem.engine import DECK_NAME, EngineProfile, Progress, describe_failure
from chutecli.predict.trajectory import operating_point
from chutecli.physics.trajectory_methods import compute_trajectories
from chutecli.spec.loader import load_case
from tests.conftest import CASES

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]
SMOKE = CASES / "smoke_hood.yaml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "run"
    res = CliRunner().invoke(cli, ["dem", "run", str(SMOKE), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_outputs_exist(run_dir):
    for name in ("in.transfer", "screen.log", "log.liggghts", "run.json", "geometry.vtk", "dem_velocity.csv",
                 "dem_trajectory.csv", "summary.json"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "particles").glob("*.vtk"))
    table = pd.read_csv(run_dir / "dem_velocity.csv")
    assert list(table.columns) == ["zone", "theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "v_std_mps", "n"]


def test_hood_profile_accelerates_and_never_gains_energy(run_dir):
    """The stream speeds up round the hood (Table 2's trend), and no bin is faster than
    a frictionless fall from the top of the belt allows: v² ≤ V_b² + 2gΔz (energy)."""
    case = load_case(SMOKE)
    t = pd.read_csv(run_dir / "dem_velocity.csv")
    hood = t[(t.zone == "hood") & (t.n >= 20)].sort_values("theta_deg", ascending=False)
    assert {45, 30, 15, 0} <= set(hood.theta_deg)
    assert hood.v_avg_mps.iloc[-1] > hood.v_avg_mps.iloc[0] + 0.5
    z_top = case.feed_conveyor.belt_radius_m + 0.01  # burden surface on the pulley
    for theta, v in zip(hood.theta_deg, hood.v_avg_mps):
        z = case.hood.point(theta)[1]
        assert v**2 <= case.feed_conveyor.belt_speed_mps**2 + 2 * G * (z_top - z) + 1e-9


def test_mass_balance_and_steady_flow(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    mb = s["mass_balance"]
    feed = 5000 / 3600
    m = json.loads((run_dir / "run.json").read_text())
    # insert/stream meters the feed to within one insertion batch over the run
    assert mb["inserted_kg"] == pytest.approx(feed * m["duration_s"], rel=0.05)
    assert mb["lost_share"] < 0.10  # coarse 10 mm spheres bounce over the side walls a little
    t0, t1 = s["steady_window_s"]
    assert 0.2 < t0 < t1 == pytest.approx(m["duration_s"], rel=1e-3)
    assert s["plateau_flow_kgs"] == pytest.approx(feed, rel=0.15)


def test_free_stream_envelope_brackets_the_analytic_trajectory(run_dir):
    """Before it meets the hood, the DEM stream's envelope contains the burden centroid's
    drag-free path (CEMA 6 launch): within one particle diameter either side."""
    case = load_case(SMOKE)
    env = pd.read_csv(run_dir / "dem_trajectory.csv")
    x, z = compute_trajectories("cema_6", operating_point(case), -0.2)["centroid"]
    near = env[(env.x_m > 0.02) & (env.x_m < 0.15)]
    assert len(near) >= 3
    z_path = np.interp(near.x_m, x, z)
    d = case.dem.particle_diameter_m
    assert np.all(near.z_lower_m - d <= z_path) and np.all(z_path <= near.z_upper_m + d)


def test_a_second_run_into_the_same_folder_is_refused(run_dir):
    res = CliRunner().invoke(cli, ["dem", "run", str(SMOKE), "--out", str(run_dir)])
    assert res.exit_code == 2 and "--overwrite" in res.output
    assert (run_dir / "dem_velocity.csv").is_file()


def test_engine_error_is_reported_in_one_line_and_logs_kept(tmp_path):
    (tmp_path / DECK_NAME).write_text("units si\nnot_a_command 1 2 3\n")
    progress = Progress(duration_s=1.0)
    code = EngineProfile.find().run(tmp_path, DECK_NAME, progress)
    why = describe_failure(tmp_path, progress, code)
    assert why.startswith("ERROR") and "not_a_command" in why
    assert "not_a_command" in (tmp_path / "screen.log").read_text()


def test_render_writes_without_running(tmp_path):
    res = CliRunner().invoke(cli, ["dem", "render", str(SMOKE), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r" / "in.transfer").is_file() and (tmp_path / "r" / "geometry.vtk").is_file()
    # no dumps yet, only the column names the binary dumps will need
    assert [p.name for p in (tmp_path / "r" / "dumps").iterdir()] == ["columns.txt"]


@pytest.mark.parametrize("signal_name, n_procs", [("SIGINT", 1), ("SIGTERM", 2)],
                         ids=["ctrl-c", "sigterm-mpirun"])
def test_ctrl_c_stops_the_engine_and_keeps_the_logs(tmp_path, signal_name, n_procs):
    """SIGINT to `chute dem run` (what Ctrl-C sends), or SIGTERM (what kill and batch
    systems send) to a run under mpirun, stops LIGGGHTS, says so in one line, and leaves
    screen.log behind; no engine or mpirun process outlives it."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "chutecli", "dem", "run", str(SMOKE), "--out", str(out),
                             "--np", str(n_procs)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(tmp_path.glob(".interrupted.new-*/screen.log")):
        time.sleep(0.2)  # the run is made beside OUT and swapped in at its end
    time.sleep(3.0)  # well into the run
    proc.send_signal(getattr(signal, signal_name))
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 3, output
    assert "interrupted: the engine was stopped; logs kept in" in output
    assert f"logs kept in {out}" in output  # nothing was at OUT: the failed run is put there
    assert not list(tmp_path.glob(".interrupted.*"))
    assert "Traceback" not in output
    assert "LIGGGHTS" in (out / "screen.log").read_text()
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["case_name"]
    pids = subprocess.run(["pgrep", "-f", "liggghts|orterun|mpirun|prterun"],
                          capture_output=True, text=True).stdout.split()
    in_run_dir = []
    for pid in pids:
        try:
            if os.path.realpath(f"/proc/{pid}/cwd").startswith(os.path.realpath(tmp_path)):
                in_run_dir.append(pid)
        except OSError:
            pass
    assert in_run_dir == []
