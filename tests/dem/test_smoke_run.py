"""The real LIGGGHTS engine on the smoke case (about 20 s on one core): the whole
render -> run -> analyse chain, and what its tables say about the physics."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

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
    for name in ("in.transfer", "screen.log", "log.liggghts", "run.json", "geometry.pvd", "particles.pvd",
                 "dem_velocity.csv", "dem_trajectory.csv", "summary.json"):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "particles").glob("*.vtu"))
    table = pd.read_csv(run_dir / "dem_velocity.csv")
    assert list(table.columns) == ["zone", "theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "v_std_mps", "n"]


def test_engine_read_every_facet_of_the_stl_meshio_wrote(run_dir):
    """Every mesh file is meshio's ASCII STL, and LIGGGHTS imported as many triangles as meshio
    reads back from it (binary STL through the engine: tests/dem/test_liner_physics.py)."""
    import re

    from chutecli.geometry.mesh import read_stl

    imported = {m.group(1): int(m.group(2)) for m in re.finditer(
        r"Import and parallelization of mesh (\w+) containing (\d+) triangle", (run_dir / "screen.log").read_text())}
    stls = sorted((run_dir / "meshes").glob("*.stl"))
    assert len(stls) >= 7
    for stl in stls:
        text = stl.read_text()
        assert text.startswith("solid") and text.rstrip().endswith("endsolid"), stl.name
        engine_id = stl.stem if stl.stem in imported else f"{stl.stem}_mesh"  # the deck names the sink sink_mesh
        assert imported[engine_id] == len(read_stl(stl)) == text.count("facet normal"), stl.name


def test_paraview_series_names_every_steady_frame_with_speed_zone_and_layer(run_dir):
    """particles.pvd lists the particle files in time order, all inside the steady window, and
    each reads back through meshio with the dump's particles and their named point data."""
    from chutecli.dem.dumps import dump_files, dump_step, read_dump
    from chutecli.paraview import ZONE_CODES, read_particles, read_pvd

    series = read_pvd(run_dir / "particles.pvd")
    times = [e["timestep"] for e in series]
    s = json.loads((run_dir / "summary.json").read_text())
    assert len(series) >= 2 and times == sorted(times) and times[0] >= s["steady_window_s"][0] - 1e-9
    last = series[-1]
    pts, data = read_particles(last["path"])
    step = int(Path(str(last["file"])).stem.split("_")[-1])
    dump = [p for p in dump_files(run_dir / "dumps") if dump_step(p) == step]
    assert {"velocity", "speed", "radius", "id", "zone", "layer"} <= set(data)
    assert pts.shape == (len(data["id"]), 3) and len(pts) > 100
    assert np.allclose(data["speed"], np.linalg.norm(data["velocity"], axis=1))
    # the stream runs round the hood and the spoon: both zones hold particles, and the
    # layer is a part of them (never outside a zone)
    assert {ZONE_CODES["hood"], ZONE_CODES["spoon"]} <= set(np.unique(data["zone"]))
    assert data["layer"].sum() > 0 and np.all(data["zone"][data["layer"] == 1] > 0)
    assert len(dump) == 1
    assert np.array_equal(np.sort(data["id"]), np.sort(read_dump(dump[0])[-1]["id"].astype(np.int64)))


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
    assert (tmp_path / "r" / "in.transfer").is_file() and (tmp_path / "r" / "geometry.pvd").is_file()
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


def test_liner_maps_written_and_per_facet_forces_sum_to_the_engine_total(run_dir):
    """liners.csv / liners.vtu / liners.png are written and registered; on every liner dump the
    per-facet forces (stress components x area, dumped with 12 digits) summed over each mesh equal
    the stress module's own total force (f_<mesh>[1..3], printed by fix ave/time with 6 significant
    digits): tolerance 1e-5 of the larger of the component and 1 mN, twice the printing's rounding."""
    import meshio

    from chutecli.analysis.liners import LINER_COLUMNS, engine_forces, liner_dump_files, read_liner_dump

    m = json.loads((run_dir / "run.json").read_text())
    assert m["liner_meshes"] == ["hood", "hood_sides", "spoon", "spoon_sides"]
    for name in ("liners.csv", "liners.vtu", "liners.png"):
        assert name in m["tables"]["files"], name
    from chutecli.analysis.liner_contacts import CONTACT_MAP_COLUMNS

    facets = pd.read_csv(run_dir / "liners.csv")
    assert tuple(facets.columns) == LINER_COLUMNS + CONTACT_MAP_COLUMNS
    vtu = meshio.read(run_dir / "liners.vtu")
    assert len(vtu.cells_dict["triangle"]) == len(facets)
    assert np.allclose(vtu.cell_data_dict["normal_pressure_pa"]["triangle"], facets["normal_pressure_pa"])
    forces = engine_forces(run_dir, m["liner_meshes"]).set_index("step")
    loaded = 0
    for mesh in m["liner_meshes"]:
        for path in liner_dump_files(run_dir, mesh)[::5]:
            dump = read_liner_dump(path, mesh)
            engine = forces.loc[dump.step, [f"{mesh}_f{c}_n" for c in "xyz"]].to_numpy(dtype=float)
            assert np.all(np.abs(dump.force_n - engine) <= 1e-5 * np.maximum(np.abs(engine), 1e-3)), (mesh, dump.step)
            loaded += np.abs(engine).max() > 0.1
    assert loaded > 20  # the check compared loaded meshes, not empty ones


def test_hood_impacts_where_the_stream_meets_it_and_no_build_up(run_dir):
    """From the run's contact dump (compute wall/gran/local): no impact on the hood upstream of
    where the stream arrives (the measured θ = 47 deg plus 6 deg, the footprint of 10 mm spheres
    at a grazing angle), a local peak of impacts there (within 6 deg), and at least one impact per
    pellet fed over the window (each meets the hood; the rattling layer downstream meets it again:
    recorded ~4.9 per pellet, most of them near the exit); the free-flowing pellets leave no hood
    area with a residence over 0.1 s; re-reducing the dump gives the same counts."""
    import math

    from chutecli.analysis.liner_contacts import contact_maps
    from chutecli.dem.manifest import read_manifest

    arrival = load_case(SMOKE).chute_flow.hood_entry.theta_deg
    facets = pd.read_csv(run_dir / "liners.csv")
    hood = facets[facets["mesh"] == "hood"]
    by_theta = hood.impacts.groupby(hood.theta_deg.round(0)).sum()
    assert by_theta[by_theta.index > arrival + 6].sum() == 0
    near = by_theta[(by_theta.index >= arrival - 6) & (by_theta.index <= arrival + 6)]
    assert near.sum() > 0 and abs(near.idxmax() - arrival) < 6
    summary = json.loads((run_dir / "summary.json").read_text())
    contacts = summary["liners"]["contacts"]
    t0, t1 = contacts["window_s"]
    pellets = summary["feed_rate_kgs"] * (t1 - t0) / (919.2 * math.pi / 6 * 0.01**3)
    assert hood.impacts.sum() >= pellets
    assert contacts["meshes"]["hood"]["area_share_residence_over"]["0.1"] == 0.0
    assert contacts["meshes"]["hood"]["impacts"] == int(hood.impacts.sum())
    m = read_manifest(run_dir)
    again = contact_maps(run_dir / "dumps" / "liner_contacts.txt", m.wall_meshes, m.timestep_s, m.impact_every,
                         facets[LINER_COLUMNS_FOR_CONTACTS], t0, t1)
    assert int(again.facets["impacts"].sum()) == int(facets["impacts"].sum())


LINER_COLUMNS_FOR_CONTACTS = ["mesh", "facet", "area_m2", "theta_deg", "y_m"]


def test_hood_peak_pressure_where_the_stream_meets_it(run_dir):
    """The hood's highest width-averaged normal pressure is where the stream meets the hood: the
    measured impact θ = 47 deg (chute_flow.hood_entry) to within 6 deg, the footprint of a stream
    two to three 10 mm spheres thick meeting the 0.66 m hood at a grazing angle."""
    facets = pd.read_csv(run_dir / "liners.csv")
    hood = facets[facets["mesh"] == "hood"]
    by_theta = (hood.normal_pressure_pa * hood.area_m2).groupby(hood.theta_deg.round(3)).sum()
    assert abs(by_theta.idxmax() - load_case(SMOKE).chute_flow.hood_entry.theta_deg) < 6


def test_view_draws_the_steady_frame_and_liner_map_from_the_paraview_files_alone(run_dir, tmp_path):
    """chute view on the run's ParaView files and the manifest recording them only (run.json,
    particles.pvd, geometry.pvd, liners.vtu: no case file, no dumps) draws the last steady
    frame on the run's own surfaces and the liner map: two pictures, each not blank (grey-level std above 5 of 255; a blank one is 0). The
    session's two renders besides the report's."""
    import io

    from PIL import Image

    only = tmp_path / "paraview_only"
    only.mkdir()
    for name in ("run.json", "particles.pvd", "geometry.pvd", "liners.vtu"):
        shutil.copy(run_dir / name, only / name)
    for folder in ("particles", "geometry"):
        shutil.copytree(run_dir / folder, only / folder)
    res = CliRunner().invoke(cli, ["view", str(only), "--out", str(tmp_path / "views")])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "views").iterdir()) == ["dem_3d.png", "liners_3d.png"]
    last = max((only / "particles").glob("*.vtu"), key=lambda p: int(p.stem.split("_")[-1]))
    assert f"{last.name}" in res.output  # the frame drawn is the last one, and named
    for name in ("dem_3d.png", "liners_3d.png"):
        grey = np.asarray(Image.open(io.BytesIO((tmp_path / "views" / name).read_bytes())).convert("L"), float)
        assert grey.shape == (900, 1400) and grey.std() > 5, name


def test_view_of_a_folder_with_nothing_to_draw_is_one_line(tmp_path):
    (tmp_path / "empty_run").mkdir()
    res = CliRunner().invoke(cli, ["view", str(tmp_path / "empty_run"), "--out", str(tmp_path / "v")])
    assert res.exit_code == 3 and "nothing to draw" in res.output and len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "v").exists()


def test_receiving_belt_load_centred_for_the_symmetric_transfer(run_dir):
    """The smoke transfer is symmetric about y = 0: the load's centroid on the receiving belt is
    0 to within 3 standard errors (spread / √distinct particles), and belt_load.csv is registered."""
    s = json.loads((run_dir / "summary.json").read_text())
    belt = s["belt_load"]
    assert belt["particles"] > 100
    assert abs(belt["centroid_offset_m"]) <= 3 * belt["centroid_offset_se_m"]
    assert "belt_load.csv" in json.loads((run_dir / "run.json").read_text())["tables"]["files"]
