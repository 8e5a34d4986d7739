"""The per-contact maps (chutecli.analysis.liner_contacts) against a jet of single impacts, on a real LIGGGHTS run.

A purpose-built deck (numbers written by the test) with the transfer deck's contact output
(``compute wall/gran/local id vel force`` and ``dump local``): a dilute jet of 5 mm spheres
meets a frictionless plate of 72 facets at 60 deg, gravity off, restitution 0.99, so every
sphere touches the plate once and flies off.  The contacts are dumped twice: every 4 steps, as
the reduction reads them (a contact lasts ~48 steps), and every step, the ground truth.

* the impacts over the plate per second are the spheres inserted per second, and the same
  count the every-step dump gives;
* the mean residence on the plate (Little's law: mean contacts / arrival rate, from the
  4-step samples) is the mean contact duration counted step by step.

Recorded (2026-12-16): a contact lasts 0.478 ms in the engine, 8 % longer than the elastic
Hertz sphere-on-plane time at the normal speed, 2.87 (m² / (R E*² v_n))^(1/5) = 0.443 ms with
E* = E / (2 (1 − ν²)) (Johnson 1985, 11.4); at e = 0.9 it is 0.486 ms.  The cause of the 8 %
is not identified, so the test does not assert Hertz; it asserts the reduction against the
engine's own contacts.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pandas as pd
import pytest

from chutecli.analysis.liner_contacts import contact_maps
from chutecli.dem.deck import CONTACT_COLUMNS
from tests.dem.test_liner_physics import DENSITY, DIAMETER_M, _header, _run, jet_insertion, write_jet_on_plate

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]


def _episodes(path, dt: float, from_s: float, to_s: float) -> tuple[int, float]:
    """Contacts seen at every step: how many start inside [from_s, to_s] after its first step,
    and their mean duration [s] (steps present x dt), from the every-step dump."""
    from chutecli.analysis.liner_contacts import iter_contact_samples

    running, durations, first = {}, [], True
    for step, rows in iter_contact_samples(path):
        if not from_s - 0.5 * dt <= step * dt <= to_s + 0.5 * dt:
            continue
        now = set(rows[:, 2].astype(int).tolist())
        for p in list(running):
            if p not in now:
                durations.append(running.pop(p))
        for p in now:
            if p in running:
                running[p][0] += 1
            else:
                running[p] = [1, first]
        first = False
    started = [n for n, at_start in durations if not at_start]
    return len(started) + sum(1 for n, at_start in running.values() if not at_start), float(np.mean(started)) * dt


def test_impacts_and_residence_of_a_jet_on_a_plate(tmp_path):
    # Tolerances: impacts against the insertion rate within 3 Poisson standard errors plus 3 %
    # (the insertion meters its mass in batches); against the every-step dump within 2 (a
    # contact under way at the window's first sample of one dump but not the other's); the
    # residence from 4-step samples against the step-by-step mean duration within 2 % (each
    # contact's sampled count is off by at most one sample, 4 of ~48 steps, at random: the
    # mean of ~600 contacts is good to about 0.3 %).
    mdot, speed, alpha, e, dt = 0.05, 3.0, 60.0, 0.99, 1e-5
    a = math.radians(alpha)
    direction = np.array([math.cos(a), 0.0, -math.sin(a)])
    plate = write_jet_on_plate(tmp_path, direction)
    every, start, total = 4, 15000, 30000
    columns = " ".join(f"c_wc[{i}]" for i in (7, 8, 9, 4, 5, 6, 10, 11, 12))  # as the transfer deck
    assert len(CONTACT_COLUMNS) == 9
    deck = _header(((-0.3, -0.2, -0.05), (0.4, 0.2, 0.2)), 2, 0.0, e, dt) + f"""
fix plate all mesh/surface file plate.stl type 2
fix walls all wall/gran model hertz tangential history mesh n_meshes 1 meshes plate
compute wc all wall/gran/local id vel force
{jet_insertion(mdot, speed, direction)}
run {start}
dump contacts all local {every} dumps/contacts.txt {columns}
dump truth all local 1 dumps/contacts_every_step.txt {columns}
run {total} upto
"""
    _run(tmp_path, deck)
    centres = plate.triangles.mean(axis=1)
    facets = pd.DataFrame({"mesh": "plate", "facet": np.arange(len(plate)), "area_m2": plate.areas,
                           "theta_deg": np.nan, "y_m": centres[:, 1]})
    maps = contact_maps(tmp_path / "dumps" / "contacts.txt", ["plate"], dt, every, facets, start * dt, total * dt)
    assert maps is not None
    span = maps.window_s[1] - maps.window_s[0]
    mass = DENSITY * math.pi / 6 * DIAMETER_M**3
    expected = mdot / mass * span
    impacts = int(maps.facets["impacts"].sum())
    assert abs(impacts - expected) <= 3 * math.sqrt(expected) + 0.03 * expected, (impacts, expected)
    truth_count, truth_duration = _episodes(tmp_path / "dumps" / "contacts_every_step.txt", dt, *maps.window_s)
    assert abs(impacts - truth_count) <= 2, (impacts, truth_count)
    # the plate as a whole (Little's law over the liner): distinct contacts x span / impacts; the
    # jet's axis meets the plate on a corner of four facets, so per-facet occupancies count a
    # contact on an edge twice and do not add up to the plate's
    plate_summary = maps.summary_by_mesh["plate"]
    residence = plate_summary["mean_contact_duration_s"]
    assert residence == pytest.approx(plate_summary["mean_contacts"] * span / impacts)
    assert residence == pytest.approx(truth_duration, rel=0.02), (residence, truth_duration)
    # the speed in contact is the particles' (columns 4-6 of the compute: the wall's are 1-3)
    hit_rows = maps.facets[maps.facets["impacts"] > 0]
    assert (hit_rows["contact_speed_mps"] > 0.5 * speed).all()
    # the impacts land where the jet's axis meets the plate (its centre), not spread over it
    hit = maps.facets.loc[maps.facets["impacts"].idxmax()]
    assert np.hypot(*centres[int(hit["facet"]), :2]) < 0.05
