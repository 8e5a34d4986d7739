"""The interference rule (``surfaces_clear``): hood, spoon, pulley and belts must not cross.

Exact geometry, so the tolerances are those of the polylines: the liners are sampled every
1.2 deg or less, whose chords lie within R (1 - cos 0.6 deg) < 0.04 mm of the arc, and the
arc length along a chord differs from the arc's by under 0.01 %; 1 mm covers both.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from chutecli.design.layout import operating_points
from chutecli.design.rules import polyline_clearance, surfaces_clear
from chutecli.design.search import evaluate
from chutecli.spec.loader import load_case
from chutecli.spec.model import Spoon
from tests.conftest import CASES

BRIEF = CASES / "design" / "uow_rig.yaml"


def test_two_segments_apart_are_their_distance_apart():
    u = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert polyline_clearance(u, u + [0.2, 0.3]) == pytest.approx(0.3)


def test_crossing_segments_are_the_shorter_cut_that_parts_them():
    u = np.array([[0.0, 0.0], [1.0, 0.0]])          # crossed 0.8 along: a cut of 0.2 from its end
    v = np.array([[0.8, -0.1], [0.8, 0.5]])         # crossed 0.1 along: a cut of 0.1 from its start
    assert polyline_clearance(u, v) == pytest.approx(-0.1)
    assert polyline_clearance(u, v, v_trimmable=False) == pytest.approx(-0.2)  # a belt is never cut


def _spoon_through_hood(hood, hood_theta_deg: float, spoon_theta_deg: float, radius_m: float) -> Spoon:
    """A spoon whose arc passes through the hood's liner at ``hood_theta_deg``, at its own ``spoon_theta_deg``."""
    x, z = hood.point(hood_theta_deg)
    t = math.radians(spoon_theta_deg)
    return Spoon(centre_m=(x + radius_m * math.cos(t), z + radius_m * math.sin(t)), radius_m=radius_m,
                 theta_start_deg=15.0, theta_end_deg=80.0, width_m=0.3, liner="polystone")


def test_a_spoon_through_the_hood_is_refused_by_the_length_that_crosses():
    brief = load_case(BRIEF, check_recordings=False)
    hood = brief.hood                                 # R 0.66, 70 -> 0 deg
    spoon = _spoon_through_hood(hood, 10.0, 30.0, 0.5)
    assert surfaces_clear(brief).ok                   # the shipped hood and spoon are clear
    reading = surfaces_clear(brief.model_copy(update={"spoon": spoon}))
    # the hood is crossed 10 deg before its exit (0.66 m x 10 deg = 0.115 m), the spoon 15 deg after its
    # start (0.5 m x 15 deg = 0.131 m): the shorter cut is the hood's
    assert reading.value == pytest.approx(-0.66 * math.radians(10.0), abs=1e-3)
    assert reading.note == "between the hood and the spoon" and not reading.ok
    e = evaluate(brief, hood, spoon, operating_points(brief)[:1])
    assert not e.feasible
    assert any(line.startswith("surfaces_clear -0.115 m") and "between the hood and the spoon" in line
               for line in e.shortfalls()), e.shortfalls()


def test_a_spoon_into_the_pulley_or_the_feed_belt_is_refused():
    brief = load_case(BRIEF, check_recordings=False)
    rb = brief.feed_conveyor.belt_radius_m
    # a spoon whose lowest point (theta = 90) lies 20 mm inside the belt's circle on the pulley
    low = Spoon(centre_m=(0.0, -rb + 0.02 + 0.5), radius_m=0.5, theta_start_deg=60.0, theta_end_deg=120.0,
                width_m=0.3, liner="polystone")
    reading = surfaces_clear(brief.model_copy(update={"hood": None, "spoon": low}))
    assert not reading.ok
    assert reading.value <= -0.02 + 1e-3
    assert "the head pulley" in reading.note or "the feed belt's return run" in reading.note
