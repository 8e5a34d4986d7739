"""Tests of chutecli.physics.chute_flow (Roberts' chute-flow model).

Tolerances are stated per test.  The ODE solver runs at rtol 1e-10, so
"ODE = closed form" comparisons use 1e-8 relative: two orders of margin over the
integration error, far below anything physical.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from chutecli.constants import G
from chutecli.physics.chute_flow import (
    arc_flow,
    arc_point,
    converging_width,
    equivalent_friction,
    flow_direction,
    hood_velocity,
    impact_speed,
    spoon_velocity,
    straight_flow,
    stream_depth,
)

# Inert stream properties for runs with a constant mu_E override.
INERT = dict(wall_friction=0.0, k_v=0.0, mass_flow_kgs=1.0, bulk_density_kgm3=800.0, width_m=0.5)

# methods.md section 3 check values: (kind, R, mu, v0, theta0, theta, v) printed to 6 decimals.
CHECK_VALUES = [
    ("hood", 1.5, 0.3, 5.0, 60.0, 10.0, 5.851745),
    ("hood", 3.0, 0.7, 6.0, 90.0, 0.0, 6.767225),
    ("spoon", 2.0, 0.5, 4.0, 10.0, 80.0, 3.231573),
    ("spoon", 1.5, 0.3, 5.0, 0.0, 60.0, 5.296436),
]

PROPERTY_SETTINGS = settings(
    max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)


def closed_form(kind, theta, theta0, v0, radius, mu):
    fn = hood_velocity if kind == "hood" else spoon_velocity
    return fn(theta, theta0, v0, radius, mu)


# ----------------------------------------------------------------------------
# check values
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("kind,radius,mu,v0,th0,th,expected", CHECK_VALUES)
def test_closed_form_check_values(kind, radius, mu, v0, th0, th, expected):
    """Closed forms eqs. (2)/(3) vs methods.md; tolerance 5e-7 = half a unit of the
    printed 6th decimal."""
    assert closed_form(kind, th, th0, v0, radius, mu) == pytest.approx(expected, abs=5e-7)


@pytest.mark.parametrize("kind,radius,mu,v0,th0,th,expected", CHECK_VALUES)
def test_ode_constant_mu_check_values(kind, radius, mu, v0, th0, th, expected):
    """The ODE with a constant mu_E reproduces the printed values to 1e-6 (half a unit
    of the 6th decimal plus integration error ~1e-9), and the closed form along the
    whole arc to 1e-8 relative."""
    r = arc_flow(kind, radius, th0, th, v0, 0.3, 0.5, 10.0, 800.0, 0.4, equivalent_friction=mu)
    assert r.ended == "exit" and r.contact
    assert r.end_speed_mps == pytest.approx(expected, abs=1e-6)
    np.testing.assert_allclose(r.v_mps, closed_form(kind, r.theta_deg, th0, v0, radius, mu),
                               rtol=1e-8)
    # an override really bypasses eq. (1): mu_E reported constant despite K_v, Q_m > 0
    np.testing.assert_array_equal(r.mu_e, mu)


# ----------------------------------------------------------------------------
# frictionless limits: energy conservation
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("kind,th0,th1", [("hood", 70.0, 0.0), ("hood", 120.0, -30.0),
                                          ("spoon", 0.0, 90.0), ("spoon", -20.0, 140.0)])
def test_frictionless_energy_conservation(kind, th0, th1):
    """mu = 0: v^2 = v0^2 + 2 g (z0 - z) from the arc geometry; closed form to 1e-12
    relative (round-off only), ODE via eq. (1) with mu_w = 0 to 1e-8."""
    radius, v0 = 1.7, 6.0
    theta = np.linspace(th0, th1, 41)
    z = arc_point(kind, (0.0, 0.0), radius, theta)[:, 1]
    v_energy = np.sqrt(v0**2 + 2.0 * G * (z[0] - z))
    np.testing.assert_allclose(closed_form(kind, theta, th0, v0, radius, 0.0), v_energy,
                               rtol=1e-12)
    r = arc_flow(kind, radius, th0, th1, v0, 0.0, 0.5, 10.0, 800.0, 0.4, enforce_contact=False)
    np.testing.assert_allclose(r.v_at(theta), v_energy, rtol=1e-8)


def test_straight_frictionless_is_free_fall_along_slope():
    """mu = 0 on a straight chute: v^2 = v0^2 + 2 g L sin(alpha); 1e-12 relative."""
    r = straight_flow(3.0, 35.0, 2.0, 0.0, 0.0, 1.0, 800.0, 0.5, equivalent_friction=0.0)
    assert r.end_speed_mps == pytest.approx(math.sqrt(4.0 + 2 * G * 3.0 * math.sin(math.radians(35))),
                                         rel=1e-12)


# ----------------------------------------------------------------------------
# equivalent friction, depth, width
# ----------------------------------------------------------------------------

def test_equivalent_friction_and_depth():
    """Eq. (1) and continuity, exact arithmetic (1e-12 relative)."""
    h = stream_depth(10.0, 800.0, 0.5, 5.0)
    assert h == pytest.approx(10.0 / (800 * 0.5 * 5.0), rel=1e-12)
    assert equivalent_friction(0.3, 0.5, h, 0.5) == pytest.approx(0.3 * (1 + 0.5 * h / 0.5),
                                                                  rel=1e-12)
    assert equivalent_friction(0.3, 0.5, 0.0, 0.5) == 0.3


def test_arc_mu_e_follows_eq1_with_constant_width():
    """With constant B, mu_E along the arc is mu_w [1 + K_v v0 H0 / (v B)] (eq. (1) as
    printed) and H = v0 H0 / v; 1e-12 relative (same arithmetic, different route)."""
    mu_w, kv, q, rho, b, v0 = 0.3, 0.5, 20.0, 800.0, 0.3, 4.0
    r = arc_flow("spoon", 1.5, 10.0, 90.0, v0, mu_w, kv, q, rho, b)
    h0 = q / (rho * b * v0)
    np.testing.assert_allclose(r.depth_m, v0 * h0 / r.v_mps, rtol=1e-12)
    np.testing.assert_allclose(r.mu_e, mu_w * (1 + kv * v0 * h0 / (r.v_mps * b)), rtol=1e-12)


def test_converging_width_is_linear_in_theta():
    """Linear taper, clamped outside; exact values (1e-12)."""
    th = np.array([40.0, 60.0, 70.0, 90.0, 100.0])
    np.testing.assert_allclose(converging_width(th, 0.3, 60.0, 0.15, 90.0),
                               [0.3, 0.3, 0.25, 0.15, 0.15], rtol=1e-12)
    # a hood tapers towards decreasing theta
    assert converging_width(20.0, 0.4, 40.0, 0.2, 0.0) == pytest.approx(0.3, rel=1e-12)


def test_converging_spoon_is_slower_than_constant_width():
    """A narrower exit deepens the stream, raises mu_E and so cannot speed it up; a
    constant width passed as a callable gives the float result (1e-12 relative)."""
    args = ("spoon", 1.5, 10.0, 90.0, 4.0, 0.3, 0.5, 20.0, 800.0)
    flat = arc_flow(*args, 0.3)
    flat_callable = arc_flow(*args, lambda th: 0.3)
    conv = arc_flow(*args, lambda th: converging_width(th, 0.3, 60.0, 0.1, 90.0))
    assert flat_callable.end_speed_mps == pytest.approx(flat.end_speed_mps, rel=1e-12)
    assert conv.end_speed_mps < flat.end_speed_mps
    assert conv.width_m[-1] == pytest.approx(0.1) and conv.mu_e[-1] > flat.mu_e[-1]


# ----------------------------------------------------------------------------
# straight chute
# ----------------------------------------------------------------------------

@pytest.mark.parametrize("slope,v0", [(50.0, 2.0), (20.0, 5.0), (0.0, 4.0), (-10.0, 6.0)])
def test_straight_closed_form_vs_ode(slope, v0):
    """Closed form (constant mu_E override) vs the ODE path (eq. (1) with K_v = 0,
    i.e. mu_E = mu_w).  v^2 on the ODE's own grid to 1e-8 v0^2 absolute (an absolute
    check on v^2 because v itself is ill-conditioned near a stall); a stall point to
    1e-6 m, since the ODE stops at 1 mm/s, which is v_stall^2 / |d(v^2)/ds| ~ 2e-7 m
    ahead of v = 0."""
    mu, length = 0.35, 4.0
    cf = straight_flow(length, slope, v0, 0.0, 0.0, 10.0, 800.0, 0.5, equivalent_friction=mu)
    ode = straight_flow(length, slope, v0, mu, 0.0, 10.0, 800.0, 0.5)
    assert cf.closed_form and not ode.closed_form
    assert cf.stalled == ode.stalled
    assert cf.end_s_m == pytest.approx(ode.end_s_m, abs=1e-6)
    a = math.radians(slope)
    u_closed = v0**2 + 2 * G * ode.s_m * (math.sin(a) - mu * math.cos(a))
    np.testing.assert_allclose(ode.v_mps**2, u_closed, rtol=0, atol=1e-8 * v0**2)
    np.testing.assert_allclose(cf.v_mps**2, v0**2 + 2 * G * cf.s_m * (math.sin(a) - mu * math.cos(a)),
                               rtol=0, atol=1e-12 * v0**2)


def test_straight_drag_vs_exponential_solution():
    """With constant mu_E, d(v^2)/ds = 2g(sin a - mu cos a) - 2g v^2/vt^2 is linear:
    v^2 = u_inf + (v0^2 - u_inf) exp(-2 g s / vt^2), u_inf = vt^2 (sin a - mu cos a).
    ODE vs that, 1e-8 relative."""
    alpha, mu, vt, v0, length = math.radians(55.0), 0.3, 6.675, 1.0, 5.0
    r = straight_flow(length, 55.0, v0, 0.0, 0.0, 1.0, 800.0, 0.5, equivalent_friction=mu,
                      terminal_velocity_mps=vt)
    u_inf = vt**2 * (math.sin(alpha) - mu * math.cos(alpha))
    u = u_inf + (v0**2 - u_inf) * np.exp(-2 * G * r.s_m / vt**2)
    np.testing.assert_allclose(r.v_mps, np.sqrt(u), rtol=1e-8)


# ----------------------------------------------------------------------------
# air drag on arcs: independent integration in arc length
# ----------------------------------------------------------------------------

def _independent_arc(kind, radius, th0_deg, th1_deg, v0, mu_w, kv, q, rho, b, vt):
    """Integrate v(s) and the position from scratch with vectors: the wall at radius R
    pushes the stream towards the centre, N/m = v^2/R + g_vec . r_hat, and
    dv/ds = (g_vec . t_hat - mu N/m - g v^2/vt^2) / v."""
    gvec = np.array([0.0, -G])
    th0 = math.radians(th0_deg)
    r_hat0 = np.array([math.cos(th0), math.sin(th0)]) * (1 if kind == "hood" else -1)
    p0 = radius * r_hat0  # centre at the origin

    def tangent(r_hat):
        # hood flows with decreasing theta, spoon with increasing: (sin th, -cos th) both
        return np.array([r_hat[1], -r_hat[0]]) if kind == "hood" else np.array([-r_hat[1], r_hat[0]])

    def rhs(s, y):
        x, z, v = y
        r_hat = np.array([x, z]) / math.hypot(x, z)
        t_hat = tangent(r_hat)
        n_per_m = v * v / radius + gvec @ r_hat
        depth = q / (rho * b * v)
        mu = mu_w * (1 + kv * depth / b)
        dv = (gvec @ t_hat - mu * n_per_m - G * v * v / vt**2) / v
        return [t_hat[0], t_hat[1], dv]

    length = radius * abs(math.radians(th1_deg) - th0)
    sol = solve_ivp(rhs, (0.0, length), [p0[0], p0[1], v0], method="DOP853", rtol=1e-11,
                    atol=1e-12)
    return sol.y[2, -1]


@pytest.mark.parametrize("kind,th0,th1,v0", [("hood", 75.0, 0.0, 4.0), ("spoon", 5.0, 95.0, 3.0)])
def test_arc_drag_against_independent_integration(kind, th0, th1, v0):
    """Hood and spoon with eq. (1) and drag (paper's pellets, v_t 6.675 m/s): the
    theta-form ODE of the module vs a from-scratch vector force balance in s; 1e-7
    relative (both integrators at ~1e-10, positions drift ~1e-10 off the circle)."""
    args = (kind, 1.2, th0, th1, v0, 0.28, 0.4, 1.4, 514.5, 0.1)
    r = arc_flow(*args, terminal_velocity_mps=6.675)
    assert r.ended == "exit"
    assert r.end_speed_mps == pytest.approx(_independent_arc(*args, 6.675), rel=1e-7)


@PROPERTY_SETTINGS
@given(
    kind=st.sampled_from(["hood", "spoon"]),
    radius=st.floats(0.5, 3.0),
    mu_w=st.floats(0.0, 0.8),
    v0=st.floats(0.5, 8.0),
    vt=st.floats(2.0, 30.0),
)
def test_drag_never_speeds_the_stream_up(kind, radius, mu_w, v0, vt):
    """Pointwise over the common covered part of the arc, v with drag <= v without;
    slack 1e-9 relative for integration error."""
    th0, th1 = (80.0, 0.0) if kind == "hood" else (0.0, 90.0)
    grid = np.linspace(th0, th1, 33)
    base = (kind, radius, th0, th1, v0, mu_w, 0.5, 5.0, 800.0, 0.4)
    plain = arc_flow(*base)
    dragged = arc_flow(*base, terminal_velocity_mps=vt)
    v_plain, v_drag = plain.v_at(grid), dragged.v_at(grid)
    both = np.isfinite(v_plain) & np.isfinite(v_drag)
    assert np.all(v_drag[both] <= v_plain[both] * (1 + 1e-9))
    # the slower stream cannot outlast the faster one on a spoon
    if kind == "spoon" and plain.stalled:
        assert dragged.stalled and dragged.stall_theta_deg <= plain.stall_theta_deg + 1e-9


def test_straight_drag_never_speeds_up():
    """Straight chute: drag slows the stream everywhere (1e-12 slack)."""
    a = straight_flow(6.0, 60.0, 3.0, 0.3, 0.5, 5.0, 800.0, 0.4)
    b = straight_flow(6.0, 60.0, 3.0, 0.3, 0.5, 5.0, 800.0, 0.4, terminal_velocity_mps=6.675)
    assert np.all(b.v_mps <= a.v_mps * (1 + 1e-12)) and b.end_speed_mps < a.end_speed_mps


# ----------------------------------------------------------------------------
# monotonicity properties (hypothesis)
# ----------------------------------------------------------------------------

def _hood_case(radius, th0, factor):
    # an entry speed above the contact limit v^2 >= g R sin(theta0)
    return factor * math.sqrt(G * radius * math.sin(math.radians(th0)))


hood_geometry = dict(radius=st.floats(0.5, 3.0), th0=st.floats(30.0, 90.0),
                     factor=st.floats(1.02, 3.0))
spoon_geometry = dict(radius=st.floats(0.5, 3.0), th0=st.floats(0.0, 40.0),
                      v0=st.floats(0.3, 8.0))
stream = dict(kv=st.floats(0.3, 0.7), q=st.floats(0.5, 30.0), b=st.floats(0.15, 1.0))
SLACK = 1e-9  # relative; the solver's rtol is 1e-10


def _slower_or_equal(slow, fast):
    return slow.end_speed_mps <= fast.end_speed_mps * (1 + SLACK) + SLACK


@PROPERTY_SETTINGS
@given(mu_pair=st.tuples(st.floats(0.0, 0.8), st.floats(0.0, 0.8)), **hood_geometry, **stream)
def test_hood_more_wall_friction_never_faster(mu_pair, radius, th0, factor, kv, q, b):
    """Hood: raising mu_w never gives a faster exit (slack 1e-9 relative).  Only cases
    where the slower stream holds contact to the exit compare like with like; then
    the faster one must hold contact too."""
    lo, hi = sorted(mu_pair)
    v0 = _hood_case(radius, th0, factor)
    fast = arc_flow("hood", radius, th0, 0.0, v0, lo, kv, q, 800.0, b)
    slow = arc_flow("hood", radius, th0, 0.0, v0, hi, kv, q, 800.0, b)
    assume(slow.ended == "exit")
    assert fast.ended == "exit"
    assert _slower_or_equal(slow, fast)


@PROPERTY_SETTINGS
@given(mu_pair=st.tuples(st.floats(0.0, 0.8), st.floats(0.0, 0.8)), **spoon_geometry, **stream)
def test_spoon_more_wall_friction_never_faster(mu_pair, radius, th0, v0, kv, q, b):
    """Spoon: raising mu_w never gives a faster exit; a stalled exit counts as 0
    (slack 1e-9 relative)."""
    lo, hi = sorted(mu_pair)
    fast = arc_flow("spoon", radius, th0, 90.0, v0, lo, kv, q, 800.0, b)
    slow = arc_flow("spoon", radius, th0, 90.0, v0, hi, kv, q, 800.0, b)
    assert _slower_or_equal(slow, fast)
    assert not (fast.stalled and not slow.stalled)


@PROPERTY_SETTINGS
@given(kind=st.sampled_from(["hood", "spoon"]), kv_pair=st.tuples(st.floats(0.0, 1.0),
       st.floats(0.0, 1.0)), radius=st.floats(0.5, 3.0), mu_w=st.floats(0.05, 0.8),
       speed=st.floats(1.02, 3.0), q=st.floats(0.5, 30.0), b=st.floats(0.15, 1.0))
def test_larger_kv_never_faster(kind, kv_pair, radius, mu_w, speed, q, b):
    """Larger K_v (more side-wall friction) never gives a faster exit, hood and spoon
    (slack 1e-9 relative; hood compared only where the slower stream holds contact)."""
    lo, hi = sorted(kv_pair)
    if kind == "hood":
        th0, th1, v0 = 60.0, 0.0, _hood_case(radius, 60.0, speed)
    else:
        th0, th1, v0 = 10.0, 90.0, speed * 2.0
    fast = arc_flow(kind, radius, th0, th1, v0, mu_w, lo, q, 800.0, b)
    slow = arc_flow(kind, radius, th0, th1, v0, mu_w, hi, q, 800.0, b)
    if kind == "hood":
        assume(slow.ended == "exit")
        assert fast.ended == "exit"
    assert _slower_or_equal(slow, fast)


@PROPERTY_SETTINGS
@given(kind=st.sampled_from(["hood", "spoon"]), speed_pair=st.tuples(st.floats(1.02, 3.0),
       st.floats(1.02, 3.0)), radius=st.floats(0.5, 3.0), mu_w=st.floats(0.0, 0.8),
       kv=st.floats(0.3, 0.7), q=st.floats(0.5, 30.0), b=st.floats(0.15, 1.0))
def test_higher_entry_speed_never_slower_exit(kind, speed_pair, radius, mu_w, kv, q, b):
    """A faster entry never gives a slower exit, hood and spoon (slack 1e-9 relative;
    hood compared only where the slower stream holds contact)."""
    lo, hi = sorted(speed_pair)
    if kind == "hood":
        th0, th1 = 60.0, 0.0
        v_lo, v_hi = _hood_case(radius, th0, lo), _hood_case(radius, th0, hi)
    else:
        th0, th1, v_lo, v_hi = 10.0, 90.0, 2.0 * lo, 2.0 * hi
    slow = arc_flow(kind, radius, th0, th1, v_lo, mu_w, kv, q, 800.0, b)
    fast = arc_flow(kind, radius, th0, th1, v_hi, mu_w, kv, q, 800.0, b)
    if kind == "hood":
        assume(slow.ended == "exit")
        assert fast.ended == "exit"
    assert _slower_or_equal(slow, fast)


# ----------------------------------------------------------------------------
# early ends: contact loss and stall
# ----------------------------------------------------------------------------

def test_hood_loses_contact_where_v2_equals_gR_sin_theta():
    """A stream entering the hood above its centre (theta 150 deg, moving upwards)
    slows and leaves where v^2 = g R sin(theta): 1e-8 relative; up to there the ODE
    matches eq. (2) to 1e-8."""
    radius, mu, v0 = 1.0, 0.2, 3.0
    r = arc_flow("hood", radius, 150.0, 0.0, v0, **{**INERT, "wall_friction": 0.0},
                 equivalent_friction=mu)
    assert r.ended == "left_surface" and not r.contact and not r.stalled
    assert 90.0 < r.end_theta_deg < 150.0
    assert r.contact_lost_theta_deg == r.end_theta_deg == r.theta_deg[-1]
    assert r.end_speed_mps**2 == pytest.approx(G * radius * math.sin(math.radians(r.end_theta_deg)),
                                            rel=1e-8)
    np.testing.assert_allclose(r.v_mps, hood_velocity(r.theta_deg, 150.0, v0, radius, mu),
                               rtol=1e-8)
    np.testing.assert_allclose(r.exit_direction, flow_direction(r.end_theta_deg), atol=1e-15)
    assert r.exit_angle_deg == pytest.approx(90.0 - r.end_theta_deg, abs=1e-12)
    assert np.all(r.normal_accel_mps2 >= -1e-8)


def test_hood_without_contact_at_entry():
    """v0^2 < g R sin(theta0): the stream never presses on the hood; exact."""
    r = arc_flow("hood", 1.0, 80.0, 0.0, 2.0, 0.3, 0.5, 5.0, 800.0, 0.3)
    assert r.ended == "left_surface" and r.end_theta_deg == 80.0
    assert r.end_speed_mps == 2.0 and r.contact_lost_theta_deg == 80.0
    relaxed = arc_flow("hood", 1.0, 80.0, 0.0, 2.0, 0.3, 0.5, 5.0, 800.0, 0.3,
                       enforce_contact=False)
    assert relaxed.ended == "exit" and not relaxed.contact
    assert relaxed.contact_lost_theta_deg == 80.0


def test_spoon_stall_matches_closed_form_root():
    """Constant mu_E: the ODE's stall angle equals the root of the eq. (3) radicand to
    1e-4 deg: the ODE stops at 1 mm/s, v_stall^2 / |d(v^2)/dtheta| ~ 1e-7 rad ~ 1e-5 deg
    ahead of v = 0.  spoon_velocity is NaN beyond the root."""
    radius, mu, v0, th0 = 1.0, 0.9, 1.2, 30.0
    r = arc_flow("spoon", radius, th0, 150.0, v0, **INERT, equivalent_friction=mu)
    assert r.ended == "stalled" and r.stalled and r.end_speed_mps == 0.0

    def radicand(th):
        t, t0 = math.radians(th), math.radians(th0)
        p = lambda x: 2 * G * radius / (4 * mu**2 + 1) * ((1 - 2 * mu**2) * math.sin(x)
                                                         + 3 * mu * math.cos(x))
        return p(t) + (v0**2 - p(t0)) * math.exp(-2 * mu * (t - t0))

    root = brentq(radicand, 60.0, 150.0, xtol=1e-12)
    assert r.stall_theta_deg == pytest.approx(root, abs=1e-4) and r.stall_theta_deg < root
    assert math.isnan(spoon_velocity(root + 0.1, th0, v0, radius, mu))
    assert math.isnan(r.v_at(root + 0.1))


def test_spoon_stall_with_eq1_friction():
    """With eq. (1) mu_E grows like 1/v near a stall; the solver still stops cleanly
    and the stall comes earlier than with mu_E frozen at its entry value (exact
    ordering)."""
    args = ("spoon", 1.0, 20.0, 150.0, 1.5, 0.6, 0.5, 10.0, 800.0, 0.2)
    r = arc_flow(*args)
    frozen_mu = equivalent_friction(0.6, 0.5, stream_depth(10.0, 800.0, 0.2, 1.5), 0.2)
    f = arc_flow(*args, equivalent_friction=frozen_mu)
    assert r.stalled and f.stalled and r.stall_theta_deg < f.stall_theta_deg


def test_straight_stall_point():
    """Slightly downhill but against friction: stall at s = v0^2 / (2 g (mu cos a - sin a));
    closed form to 1e-12 relative, the ODE path 1e-6 m (it stops at 1 mm/s, which is
    v_stall^2 / |d(v^2)/ds| ~ 2e-7 m ahead of v = 0)."""
    expected = 9.0 / (2 * G * (0.4 * math.cos(math.radians(5)) - math.sin(math.radians(5))))
    cf = straight_flow(10.0, 5.0, 3.0, 0.0, 0.0, 1.0, 800.0, 0.5, equivalent_friction=0.4)
    ode = straight_flow(10.0, 5.0, 3.0, 0.4, 0.0, 1.0, 800.0, 0.5)
    assert cf.stalled and ode.stalled and cf.ended == "stalled"
    assert cf.stall_s_m == pytest.approx(expected, rel=1e-12)
    assert ode.stall_s_m == pytest.approx(expected, abs=1e-6) and ode.stall_s_m < expected


# ----------------------------------------------------------------------------
# exit direction, evaluation grid
# ----------------------------------------------------------------------------

def test_exit_directions_follow_convention():
    """Hood to 0 deg leaves straight down, spoon to 90 deg horizontal; 1e-12."""
    h = arc_flow("hood", 1.0, 60.0, 0.0, 4.0, **INERT, equivalent_friction=0.3)
    s = arc_flow("spoon", 1.0, 10.0, 90.0, 4.0, **INERT, equivalent_friction=0.3)
    np.testing.assert_allclose(h.exit_direction, (0.0, -1.0), atol=1e-12)
    np.testing.assert_allclose(s.exit_direction, (1.0, 0.0), atol=1e-12)
    assert h.exit_angle_deg == pytest.approx(90.0) and s.exit_angle_deg == pytest.approx(0.0,
                                                                                          abs=1e-12)
    # the direction is the tangent of the surface points, in the flow sense
    for kind, th in (("hood", 40.0), ("spoon", 40.0)):
        step = -1e-6 if kind == "hood" else 1e-6
        d = arc_point(kind, (0, 0), 1.0, th + step) - arc_point(kind, (0, 0), 1.0, th)
        np.testing.assert_allclose(d / np.linalg.norm(d), flow_direction(th), atol=1e-6)


def test_theta_eval_adds_covered_samples_and_v_at_marks_the_rest_nan():
    """theta_eval_deg adds samples on the covered path (flow order kept) and drops the
    rest; v_at gives NaN where the stream never went.  Exact (membership checks)."""
    extra = np.array([35.0, 47.3, 149.0])  # 149 lies past the stall
    r = arc_flow("spoon", 1.0, 30.0, 150.0, 1.2, **INERT, equivalent_friction=0.9,
                 theta_eval_deg=extra)
    assert r.stalled and 47.3 < r.stall_theta_deg < 149.0
    assert 35.0 in r.theta_deg and 47.3 in r.theta_deg and 149.0 not in r.theta_deg
    assert np.all(np.diff(r.theta_deg) > 0) and np.all(np.isfinite(r.v_mps))
    assert r.theta_deg[0] == 30.0 and r.theta_deg[-1] == r.end_theta_deg
    v = r.v_at(extra)
    assert np.isfinite(v[:2]).all() and math.isnan(v[2]) and math.isnan(r.v_at(20.0))
    h = arc_flow("hood", 1.0, 60.0, 0.0, 4.0, **INERT, equivalent_friction=0.3,
                 theta_eval_deg=[45.0, 70.0])
    assert np.all(np.diff(h.theta_deg) < 0) and 45.0 in h.theta_deg and 70.0 not in h.theta_deg


# ----------------------------------------------------------------------------
# impact
# ----------------------------------------------------------------------------

def test_impact_speed():
    """v_after = lambda v (cos i - mu sin i), clipped at 0; exact arithmetic (1e-12)."""
    sp, inc = impact_speed((3.0, -4.0), (3.0, -4.0), 0.5)
    assert sp == pytest.approx(5.0, rel=1e-12) and inc == pytest.approx(0.0, abs=1e-12)
    sp, inc = impact_speed((0.0, -5.0), (1.0, -1.0), 0.2, loss_factor=0.9)
    expected = 0.9 * 5.0 * (math.cos(math.pi / 4) - 0.2 * math.sin(math.pi / 4))
    assert sp == pytest.approx(expected, rel=1e-12) and inc == pytest.approx(45.0, rel=1e-12)
    sp, inc = impact_speed((0.0, -5.0), (1.0, 0.0), 0.2)  # head-on into a horizontal floor
    assert sp == 0.0 and inc == pytest.approx(90.0)
    sp, _ = impact_speed((1.0, -1.0), (1.0, -0.2), 1.5)  # friction exceeds cot(incidence)
    assert sp == 0.0


# ----------------------------------------------------------------------------
# argument checks
# ----------------------------------------------------------------------------

@pytest.mark.parametrize(
    "call",
    [
        lambda: hood_velocity(10.0, 60.0, 5.0, -1.0, 0.3),
        lambda: hood_velocity(70.0, 60.0, 5.0, 1.0, 0.3),  # upstream of entry
        lambda: spoon_velocity(5.0, 10.0, 5.0, 1.0, 0.3),
        lambda: spoon_velocity(200.0, 10.0, 5.0, 1.0, 0.3),
        lambda: hood_velocity(10.0, 60.0, 5.0, 1.0, -0.1),
        lambda: equivalent_friction(-0.1, 0.5, 0.01, 0.5),
        lambda: stream_depth(1.0, 800.0, 0.0, 2.0),
        lambda: converging_width(50.0, 0.3, 60.0, 0.1, 60.0),
        lambda: arc_flow("chute", 1.0, 60.0, 0.0, 4.0, **INERT),
        lambda: arc_flow("hood", 1.0, 0.0, 60.0, 4.0, **INERT),
        lambda: arc_flow("spoon", 1.0, 60.0, 10.0, 4.0, **INERT),
        lambda: arc_flow("hood", 1.0, 60.0, 0.0, 0.0, **INERT),
        lambda: arc_flow("hood", 1.0, 60.0, 0.0, 4.0, **INERT, terminal_velocity_mps=0.0),
        lambda: arc_flow("hood", 1.0, 60.0, 0.0, 4.0, **INERT, theta_eval_deg=[200.0]),
        lambda: arc_flow("hood", 1.0, 60.0, 0.0, 4.0, **{**INERT, "width_m": lambda t: -1.0}),
        lambda: straight_flow(1.0, 95.0, 2.0, 0.3, 0.5, 1.0, 800.0, 0.5),
        lambda: straight_flow(1.0, 30.0, 2.0, 0.3, 0.5, 1.0, 800.0, 0.5, n=1),
        lambda: impact_speed((0.0, 0.0), (1.0, 0.0), 0.3),
        lambda: impact_speed((0.0, -1.0), (1.0, 0.0), 0.3, loss_factor=1.5),
    ],
)
def test_out_of_range_arguments_raise(call):
    with pytest.raises(ValueError):
        call()


@pytest.mark.parametrize("kind, th0, th1, v0", [("hood", 60.0, 0.0, 3.0), ("spoon", 15.0, 80.0, 3.0)])
@pytest.mark.parametrize("sigma", [0.0, 5.0, 20.0])
def test_adhesion_against_time_domain_integration(kind, th0, th1, v0, sigma):
    # independent formulation: state (theta, v) against time, wall shear
    # mu_E N/m + mu_w sigma_a / (rho_b H); tolerance 1e-6 relative (both integrators
    # run at 1e-10)
    R, mu_w, kv, Q, rho, B = 0.66, 0.282, 0.4, 1.389, 514.5, 0.151
    sign = 1.0 if kind == "hood" else -1.0

    def rhs(t, y):
        th, v = y
        H = Q / (rho * B * v)
        mu_e = mu_w * (1 + kv * H / B)
        normal = v * v / R - sign * G * math.sin(th)
        along = G * math.cos(th)  # gravity along the flow on both surfaces
        return [-sign * v / R, along - mu_e * normal - mu_w * sigma / (rho * H)]

    def reached(t, y):
        return sign * (y[0] - math.radians(th1))

    reached.terminal = True
    sol = solve_ivp(rhs, (0, 5), [math.radians(th0), v0], rtol=1e-10, atol=1e-12, events=reached)
    expected = sol.y_events[0][0][1]
    res = arc_flow(kind, R, th0, th1, v0, mu_w, kv, Q, rho, B, adhesive_stress_pa=sigma)
    assert res.ended == "exit"
    assert res.end_speed_mps == pytest.approx(expected, rel=1e-6)


def test_adhesion_slows_the_stream_and_keeps_it_on_the_hood():
    args = ("hood", 0.66, 47.0, 0.0, 2.1, 0.282, 0.4, 1.389, 514.5, 0.151)
    free = arc_flow(*args)
    held = arc_flow(*args, adhesive_stress_pa=5.0)
    assert free.ended == "left_surface"  # 2.1 m/s at 47 deg on 0.66 m: v^2 < gR sin(theta)
    assert held.ended == "exit" and held.end_theta_deg == 0.0
