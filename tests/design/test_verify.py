"""The pure parts of ``chute design --verify-dem``: which points run, at which coarse-graining.

The DEM runs themselves are recorded (docs/design.md: the smoke brief's run in
tests/data/design_verify_smoke/, the k = 1.5 run and its revision in tests/data/design_verify_k15/);
at minutes of CPU each they are not tests.  The tests read their recorded tables and samples.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from chutecli.analysis.dem_reduce import _arc_flows, _zones
from chutecli.dem.dumps import DumpFrame
from chutecli.design.layout import OperatingPoint, case_at, operating_points
from chutecli.design.verify import (batch_mean_interval, coarse_graining_factor, corners, disagreeing, fit_equivalent_friction, revision,
                                    roberts_exit_mps)
from chutecli.spec.loader import load_case
from tests.conftest import CASES


def test_corners_are_the_extremes_of_both_axes():
    points = [OperatingPoint(v, q, 2.0) for v in (2.0, 2.5, 3.0) for q in (5.0, 10.0, 28.0)]
    got = {(p.belt_speed_mps, p.feed_rate_tph) for p in corners(points)}
    assert got == {(2.0, 5.0), (2.0, 28.0), (3.0, 5.0), (3.0, 28.0)}


def test_coarse_graining_follows_the_validated_cases():
    """docs/coarse-graining.md: at 2 m/s, 5 t/h k = 1.5 held and k = 2 did not; at 28 t/h k = 2 held."""
    brief = load_case(CASES / "design" / "uow_rig.yaml")
    k = {(p.belt_speed_mps, p.feed_rate_tph): coarse_graining_factor(case_at(brief, p)) for p in operating_points(brief)}
    assert k[(2.0, 5.0)] == 1.5
    assert k[(2.0, 28.0)] == 2.0


DATA = Path(__file__).parents[1] / "data" / "design_verify_smoke"


def _recorded_hood_frames() -> tuple[list[DumpFrame], dict, float]:
    """The design smoke run's frames from 1.0 to 1.4 s, particles within 0.35 m of the hood's centre
    (tests/data/design_verify_smoke/README.md says how they were recorded and cut)."""
    data = np.load(DATA / "hood_frames.npz")
    meta = json.loads((DATA / "run_arcs.json").read_text())
    frames = [DumpFrame(int(step), (0, 0, 0), (0, 0, 0),
                        {c: data[f"f{k}_{c}"] for c in ("id", "x", "y", "z", "vx", "vz", "mass")})
              for k, step in enumerate(data["timesteps"])]
    return frames, meta, float(data["timestep_s"])


def _section_flow_kgs(frames, arcs, timestep_s) -> float:
    """Mean mass flow through the hood's middle section over a series of frames [kg/s]."""
    zones = [_zones(f, arcs, 0.01) for f in frames]
    crossed = sum(_arc_flows(a, b, za, zb, arcs, ["hood"], 0.0)["hood"]
                  for a, b, za, zb in zip(frames[:-1], frames[1:], zones[:-1], zones[1:]))
    return crossed / ((frames[-1].timestep - frames[0].timestep) * timestep_s)


def test_the_flow_through_a_short_fast_arc_does_not_depend_on_the_dump_interval():
    """On the recorded run (0.2 m hood, ~5 m/s, dumps every 0.02 s: 0.1 m of the hood's 0.12 m of arc per
    dump) the reduction's hood flow read 0.18 kg/s of the 1.39 kg/s fed, because a crossing counted only
    where both frames lay inside the arc's zone.  A flow through a section is a count of crossings: it
    must be the same read from every frame and from every second frame.  Tolerance 10 %: about 400
    particles (0.48 g each) cross in the 0.4 s, a counting spread of 5 % (1 sd); the halved series
    counts the same crossings except those that pass the section and leave its circle within 0.04 s."""
    frames, meta, dt = _recorded_hood_frames()
    arcs = {"hood": meta["arcs"]["hood"]}
    every = _section_flow_kgs(frames, arcs, dt)
    halved = _section_flow_kgs(frames[::2], arcs, dt)
    assert halved == pytest.approx(every, rel=0.10)
    assert 0.5 * meta["mass_flow_kgs"] < every <= 1.05 * meta["mass_flow_kgs"]  # not the 0.18 kg/s of before


def _recorded_checks():
    designed = load_case(DATA / "designed.yaml", check_recordings=False)
    table = pd.read_csv(DATA / "dem_checks.csv")
    table["receiving_speed_mps"] = designed.receiving_conveyor.belt_speed_mps  # recorded before the column
    return designed, table


def test_a_corner_where_dem_agrees_within_its_interval_revises_nothing():
    """Recorded: DEM 3.21 ± 0.25 m/s at the spoon's exit against Roberts' 3.17 m/s."""
    designed, table = _recorded_checks()
    assert disagreeing(table).empty
    assert revision(designed, table) is None


def test_the_fitted_friction_makes_roberts_meet_the_recorded_dem_speed():
    """The revision's model fix, on the recorded DEM exit speed: a constant equivalent friction that
    puts Roberts' spoon exit on DEM's.  Tolerance 0.01 m/s: the fit stops at 1e-4 in friction, and
    the exit speed changes by about 0.5 m/s per unit of friction here, so 5e-5 m/s; 0.01 m/s is
    the speed's last recorded figure."""
    designed, table = _recorded_checks()
    mu, after = fit_equivalent_friction(designed, table)
    assert 0.01 < mu < 1.5
    assert after[0] == pytest.approx(table.dem_exit_mps.iloc[0], abs=0.01)
    assert roberts_exit_mps(designed, OperatingPoint(3.0, 5.0, 3.0), table.spoon_exit_theta_deg.iloc[0], None) == \
        pytest.approx(table.roberts_exit_mps.iloc[0], abs=0.01)  # the model as designed gives the recorded value


def _frames_of(rng, n_frames: int, per_frame: int, seen_in: int):
    """Samples of particles that each keep one speed and are seen in ``seen_in`` consecutive frames
    (``per_frame`` new particles a frame): (times [s], speeds [m/s], independent particles)."""
    t, v = [], []
    speeds = rng.normal(3.0, 0.3, size=(n_frames, per_frame))
    for first in range(n_frames):
        for k in range(seen_in):
            if first + k < n_frames:
                t.append(np.full(per_frame, 0.02 * (first + k)))
                v.append(speeds[first])
    return np.concatenate(t), np.concatenate(v), speeds.size


def test_batch_means_count_independent_samples_once():
    """Independent samples: the batch-means standard error is sd/sqrt(n) and the effective samples are n.
    With 50 batches the variance estimate has 49 degrees of freedom, so its ratio to the true variance lies
    in [0.64, 1.43] with 95 % probability: effective samples within [0.6, 1.6] n (fixed seed)."""
    t, v, n = _frames_of(np.random.default_rng(1), 1000, 4, seen_in=1)
    b = batch_mean_interval(t, v, n_batches=50)
    assert b.samples == n and b.batches == 50
    assert 0.6 * n < b.effective_samples < 1.6 * n
    assert b.mean == pytest.approx(v.mean(), abs=1e-12)


def test_batch_means_see_a_particle_counted_in_four_frames_as_one_sample():
    """Each particle seen in 4 consecutive frames (a bin ~4 dump intervals long): the table's n counts
    it 4 times; the batch means count it once, effective samples within [0.6, 1.6] of the particles
    (as above; batches of 20 frames split a particle's 4 frames at 3 of every 20 frames).  The old
    1.96 sd/sqrt(n) interval is then half the batch means' (sqrt 4) - the 'too narrow' of the brief."""
    t, v, particles = _frames_of(np.random.default_rng(2), 1000, 4, seen_in=4)
    b = batch_mean_interval(t, v, n_batches=50)
    assert b.samples == pytest.approx(4 * particles, rel=0.01)
    assert 0.6 * particles < b.effective_samples < 1.6 * particles
    naive = 1.96 * v.std(ddof=1) / math.sqrt(v.size)
    assert b.half_interval > 1.5 * naive


def test_batch_means_need_three_batches():
    """Two frames cannot give a scatter of batch means: no interval (infinite), the mean still given."""
    b = batch_mean_interval([0.0, 0.0, 0.02], [3.0, 3.2, 3.1])
    assert b.mean == pytest.approx(3.1) and b.half_interval == math.inf and b.batches == 2


K15 = Path(__file__).parents[1] / "data" / "design_verify_k15"


@pytest.mark.parametrize("corner, belt_speed", [("v2_q5", 2.0), ("v3_q5", 3.0)])
def test_batch_means_on_a_recorded_exit_bin(corner, belt_speed):
    """The recorded k = 1.5 run's spoon exit bins (tests/data/design_verify_k15/README.md): the interval
    recorded in dem_checks.csv is the batch means' of these samples, and it is wider than 1.96 sd/sqrt(n)
    by the samples' correlation: 789 effective of 6731 samples at 2 m/s, 18.5 of 9157 at 3 m/s (where the
    exit's batch means rise from 2.84 to 3.14 m/s over the window: the exit had not levelled off when the
    flow had).  Tolerance 1e-3 relative: the samples are stored to 6 significant figures."""
    samples = pd.read_csv(K15 / f"{corner}_spoon_exit_samples.csv.gz")
    row = pd.read_csv(K15 / "dem_checks.csv").set_index("belt_speed_mps").loc[belt_speed]
    b = batch_mean_interval(samples["t_s"], samples["speed_mps"])
    assert b.samples == row.samples
    assert b.mean == pytest.approx(row.dem_exit_mps, rel=1e-5)
    assert b.half_interval == pytest.approx(row.dem_exit_half_interval_mps, rel=1e-3)
    assert b.effective_samples == pytest.approx(row.dem_exit_effective_samples, rel=1e-3)
    naive = 1.96 * samples["speed_mps"].std() / math.sqrt(len(samples))
    assert b.effective_samples < 0.2 * b.samples and b.half_interval > 3 * naive


def test_the_recorded_disagreement_asks_for_the_recorded_revision():
    """On the recorded table DEM's exit is slower than Roberts' beyond the batch-means interval at both
    corners (-0.39 and -0.19 m/s against 0.014 and 0.116), so the design was revised once; the fit, repeated
    on the recorded designed file, gives the recorded friction (0.329) and Roberts' exit speeds with it.
    Tolerance 1e-3 in friction: the fit stops at 1e-4 (verify.FITTED_FRICTION_RANGE, xatol); 0.005 m/s in
    speed, the friction's 1e-3 times the exit speed's slope (under 2 m/s per unit of friction)."""
    designed = load_case(K15 / "designed.yaml", check_recordings=False)
    table = pd.read_csv(K15 / "dem_checks.csv")
    recorded = json.loads((K15 / "revision.json").read_text())
    rev = revision(designed, table)
    assert rev is not None and rev.corners == recorded["corners"] == ["2 m/s, 5 t/h", "3 m/s, 5 t/h"]
    assert rev.offsets_mps == pytest.approx(recorded["offsets_mps"], abs=1e-5)
    assert rev.equivalent_friction == pytest.approx(recorded["equivalent_friction"], abs=1e-3)
    assert rev.roberts_after_mps == pytest.approx(recorded["roberts_after_mps"], abs=0.005)
