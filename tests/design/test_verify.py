"""The pure parts of ``chute design --verify-dem``: which points run, at which coarse-graining.

The DEM run itself is shown by the smoke brief cases/design/uow_rig_verify_smoke.yaml
(docs/design.md records the run); at several minutes under load it is not a test.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from chutecli.analysis.dem_reduce import _arc_flows, _zones
from chutecli.dem.dumps import DumpFrame
from chutecli.design.layout import OperatingPoint, case_at, operating_points
from chutecli.design.verify import (coarse_graining_factor, corners, disagreeing, fit_equivalent_friction, revision,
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
