"""Measuring heaps on dumps recorded from real LIGGGHTS runs (tests/data/bench_runs/README.md).

Each measure is checked against the same quantity computed here directly from the
frames (independent code: the highest slow particle's top, the hopper's mass above
its outlet), against the physics of the test (mass kept, the heap lower than the
tube, wider than it) and against the values this version measured when the data were
recorded (regression, 1e-9 relative: the same arithmetic on the same numbers).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from chutecli.calibrate.measure import DISCHARGED_SHARE, IN_FLIGHT_MPS, measure_run, write_measurement
from chutecli.dem.dumps import dump_files, iter_frames
from chutecli.dem.engine import read_manifest
from tests.conftest import ROOT

DATA = ROOT / "tests" / "data" / "bench_runs"


@pytest.fixture(scope="module")
def slump():
    return measure_run(DATA / "slump")


@pytest.fixture(scope="module")
def hopper():
    return measure_run(DATA / "hopper")


def _frames(directory):
    m = read_manifest(directory)
    return m, [(f.timestep * m.timestep_s, f) for p in dump_files(directory / "dumps") for f in iter_frames(p)]


def test_slump_heap_against_the_frames(slump):
    m, frames = _frames(DATA / "slump")
    t_last, last = frames[-1]
    speed = np.sqrt(last["vx"] ** 2 + last["vy"] ** 2 + last["vz"] ** 2)
    rho = np.hypot(last["x"], last["y"])
    # independent: the top of the highest particle at rest inside the measured edge
    inside = (rho <= slump.series["diameter_m"].iloc[-1] / 2) & (speed <= IN_FLIGHT_MPS)
    assert slump.series["height_m"].iloc[-1] == pytest.approx(float(np.max(last["z"][inside] + last["radius"][inside])), rel=1e-12)
    # the physics of the test: the tube's 64 mm became a wider, lower heap, no mass lost
    d = m.particle_diameters_m[0]
    assert 0.064 + d < slump.quantities["heap_diameter_m"] < m.surface_size_m
    assert 2 * d < slump.quantities["heap_height_m"] < 0.1
    assert slump.fill_mass_kg == pytest.approx(float(frames[0][1]["mass"].sum()), rel=1e-12)
    assert slump.lost_kg == pytest.approx(0.0, abs=1e-12)
    # the heap formed at a recorded frame after the lift began
    times = np.array([t for t, _ in frames]) - m.motion_start_s
    assert np.min(np.abs(times - slump.quantities["heap_time_s"])) < 1e-9
    assert slump.at_rest and 10 < slump.final["heap_angle_deg"] < 40
    # independent: a circle of the spread radius holds 90 % of the fill, any smaller one does
    # not (every frame of the last three: the quantity is their median)
    for t_f, f in frames[-3:]:
        rho_f = np.hypot(f["x"], f["y"])
        r90 = slump.series["spread_radius_m"].to_numpy()[np.argmin(np.abs(slump.series["time_s"].to_numpy() - t_f))]
        assert f["mass"][rho_f <= r90].sum() >= 0.9 * slump.fill_mass_kg * (1 - 1e-9)
        assert f["mass"][rho_f < r90 - 1e-12].sum() < 0.9 * slump.fill_mass_kg
    # a spread radius that moved by more than a particle over the last frames is flagged
    # (strays still rolling away: a lower bound); this short run's moved by less
    moved = float(np.ptp(slump.series["spread_radius_m"].to_numpy()[-3:]))
    assert any("still rolling away" in f for f in slump.flags) == (moved > d)


def test_slump_regression(slump):
    assert {k: slump.quantities[k] for k in SLUMP_RECORDED} == pytest.approx(SLUMP_RECORDED, rel=1e-9)
    assert slump.quantities["angle_of_repose_deg"] == pytest.approx(ANGLES["slump"], rel=1e-9)


def test_hopper_heap_and_discharge_against_the_frames(hopper):
    m, frames = _frames(DATA / "hopper")
    start, z_o, r_t = m.motion_start_s, m.outlet_z_m, m.top_radius_m
    # independent: the mass above the outlet in every frame, and the frame interval in
    # which 99 % of the fill at the gate's opening had left
    t = np.array([ti for ti, _ in frames])
    held = np.array([f["mass"][(f["z"] >= z_o) & (np.hypot(f["x"], f["y"]) <= r_t)].sum() for _, f in frames])
    i = int(np.flatnonzero(held <= (1 - DISCHARGED_SHARE) * held[0])[0])
    assert t[i - 1] - start < hopper.quantities["discharge_time_s"] <= t[i] - start
    # the heap forms only after the hopper has emptied (until then the stream lands on it)
    assert hopper.quantities["heap_time_s"] >= hopper.quantities["discharge_time_s"]
    # and it stays below the outlet: a free heap, not one choking the outlet
    assert hopper.quantities["heap_height_m"] < z_o
    assert hopper.quantities["heap_diameter_m"] > 2 * m.outlet_radius_m
    assert hopper.at_rest and not hopper.flags


def test_hopper_regression(hopper):
    assert {k: hopper.quantities[k] for k in HOPPER_RECORDED} == pytest.approx(HOPPER_RECORDED, rel=1e-9)
    assert hopper.quantities["angle_of_repose_deg"] == pytest.approx(ANGLES["hopper"], rel=1e-9)


@pytest.mark.parametrize("name", ["slump", "hopper"])
def test_side_profile_against_the_frames(name, slump, hopper):
    """The side profile's edge points against the last frame, computed here directly: no
    heap particle's silhouette pokes above the profile, and at every edge point some
    particle's top reaches it (to rounding)."""
    run = {"slump": slump, "hopper": hopper}[name]
    m, frames = _frames(DATA / name)
    _, last = frames[-1]
    speed = np.sqrt(last["vx"] ** 2 + last["vy"] ** 2 + last["vz"] ** 2)
    heap = (speed <= IN_FLIGHT_MPS) & (np.hypot(last["x"], last["y"]) <= run.series["diameter_m"].iloc[-1] / 2)
    if m.outlet_z_m is not None:
        heap &= last["z"] < m.outlet_z_m
    x, z, r = last["x"][heap], last["z"][heap], last["radius"][heap]
    for px, pz in zip(run.profile["x_m"], run.profile["z_m"]):
        reach = r**2 - (px - x) ** 2
        tops = z[reach >= 0] + np.sqrt(reach[reach >= 0])
        assert tops.max() == pytest.approx(pz, abs=1e-12)
    assert 1 < run.quantities["angle_of_repose_deg"] < 40


def test_measurement_files(tmp_path, slump):
    run = tmp_path / "slump"
    shutil.copytree(DATA / "slump", run)
    files = write_measurement(measure_run(run))
    names = {f.name for f in files}
    assert names == {"bench.json", "heap_series.csv", "heap_profile.csv"}
    import json

    data = json.loads((run / "bench.json").read_text())
    assert data["quantities"] == pytest.approx(slump.quantities) and data["test"] == "slump"


def test_not_a_bench_run_is_refused():
    from chutecli.errors import EngineError

    with pytest.raises(EngineError):
        measure_run(ROOT / "tests" / "data" / "smoke_run")


#: What this version measured on the recorded frames (see the module docstring).
SLUMP_RECORDED = {"heap_diameter_m": 0.12435398230088487, "heap_height_m": 0.0278573, "heap_time_s": 0.3244636667225171,
                  "spread_radius_m": 0.11408707766771836}  # the spread radius: added with issue 14's second pass
#: The angle of repose this version measures on them (added with the side profile, issue 14).
ANGLES = {"slump": 5.866815950231021, "hopper": 13.441903129237184}
HOPPER_RECORDED = {"heap_diameter_m": 0.15000000000000002, "heap_height_m": 0.0355748, "heap_time_s": 0.8245727361215336,
                   "discharge_time_s": 0.7832552320996615, "spread_radius_m": 0.07304980774601669}
