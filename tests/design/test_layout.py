"""Surfaces placed on a stream are met by it where and at the angle asked (chutecli.design.layout).

Tolerance 0.1 deg: the path is sampled every 0.2 ms, over which a 1-6 m/s stream turns by
g dt / v < 0.12 deg at most, and the impact is interpolated between samples.  A stream
may meet a surface before the point it was placed on (a slow stream curves more than the
arc and leaves its circle earlier); the search then reads that impact, so the property
is: whatever is returned is met from inside, and where the placement point is the first
impact, it is met at the angle asked.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from chutecli.design.layout import ARC_ANGLE_RANGE, hood_on, point_on, spoon_on, widen_to_catch
from chutecli.geometry.arcs import first_impact
from chutecli.predict.transfer import FLIGHT_DT_S, free_flight

HOOD_END_DEG = -10.0


def _incidence(theta_deg, vx, vz):
    t = math.radians(theta_deg)
    return math.degrees(math.acos((vx * math.sin(t) - vz * math.cos(t)) / math.hypot(vx, vz)))


def _placed(kind, path, t, alpha, radius):
    state = point_on(path, t, FLIGHT_DT_S)
    arc = hood_on(state, alpha, radius, HOOD_END_DEG, 0.3, "liner") if kind == "hood" else \
        spoon_on(state, alpha, radius, 60.0, 0.3, "liner")
    arc = widen_to_catch(kind, arc, [path])
    if arc is None:
        return None, state, None
    hit = first_impact(kind, arc.centre_m, arc.radius_m, (arc.theta_start_deg, arc.theta_end_deg), path.x_m, path.z_m)
    return arc, state, hit


def _check(kind, path, t, alpha, radius):
    arc, state, hit = _placed(kind, path, t, alpha, radius)
    if arc is None:
        return
    assert hit.found  # widen_to_catch returns only arcs the stream meets from inside
    if math.hypot(hit.x_m - state[0], hit.z_m - state[1]) < 2e-3:
        _, _, vx, vz = path.state(hit.index, hit.fraction)
        assert abs(_incidence(hit.theta_deg, vx, vz) - _reachable_incidence(kind, state, alpha)) < 0.1


def _reachable_incidence(kind, state, alpha):
    """The incidence asked, or the nearest one the placement rule allows: an impact at least 2 deg
    before the hood's given end (a steep stream asked to meet it gently would leave no arc), and
    within the arc angles chute draws (1 deg inside ARC_ANGLE_RANGE; the spoon 2 deg before its
    last angle, 90 deg for a level belt)."""
    direction = math.degrees(math.atan2(state[3], state[2])) + 90.0
    if kind == "hood":
        theta = min(max(direction - alpha, HOOD_END_DEG + 2.0), ARC_ANGLE_RANGE[1] - 1.0)
        return direction - theta
    theta = min(max(direction + alpha, ARC_ANGLE_RANGE[0] + 1.0), 90.0 - 2.0)
    return theta - direction


@settings(max_examples=40, deadline=None)
@given(v=st.floats(1.0, 6.0), t=st.floats(0.03, 0.4), alpha=st.floats(1.0, 30.0), radius=st.floats(0.3, 3.0))
def test_hood_is_met_from_inside_at_the_asked_angle(v, t, alpha, radius):
    _check("hood", free_flight(0.0, 0.16, v, 0.0, None), t, alpha, radius)


@settings(max_examples=40, deadline=None)
@given(v=st.floats(0.5, 6.0), t=st.floats(0.03, 0.4), alpha=st.floats(1.0, 30.0), radius=st.floats(0.3, 3.0))
def test_spoon_is_met_from_inside_at_the_asked_angle(v, t, alpha, radius):
    _check("spoon", free_flight(0.0, 0.0, 0.2, -v, None), t, alpha, radius)


@pytest.mark.parametrize("kind, path, alpha", [
    ("hood", free_flight(0.0, 0.16, 2.0, 0.0, None), 15.0),     # the rig's discharge at 2 m/s
    ("spoon", free_flight(0.0, 0.0, 0.0, -3.3, None), 10.0),   # the rig's hood exit, straight down
])
def test_a_rig_like_placement_is_the_first_impact(kind, path, alpha):
    arc, state, hit = _placed(kind, path, 0.15, alpha, 0.6)
    assert arc is not None and hit.found
    assert math.hypot(hit.x_m - state[0], hit.z_m - state[1]) < 2e-3
    _, _, vx, vz = path.state(hit.index, hit.fraction)
    assert abs(_incidence(hit.theta_deg, vx, vz) - alpha) < 0.1
