"""The whole transfer by Roberts' model: the chain hood -> free fall -> spoon -> belt."""

from __future__ import annotations

import math

import numpy as np
import pytest

from chutecli.constants import G
from chutecli.physics.chute_flow import hood_velocity
from chutecli.predict.transfer import predict_flow
from chutecli.spec.loader import case_from_mapping, load_case
from tests.conftest import CASES, set_key


def _case(data):
    return case_from_mapping(data, "test.yaml")


def test_computed_hood_entry_is_near_the_papers_47_degrees(paper_case_dict):
    """The case's hood was placed so that the computed stream meets it near θ0 = 47 deg.

    Tolerance 1.5 deg: the paper reads θ0 to the nearest degree from video, and the
    case's centroid path stands for a stream about 13 mm deep.
    """
    flow = predict_flow(_case(set_key(paper_case_dict, "chute_flow.hood_entry", None)))
    assert flow.hood.entry_source == "computed"
    assert flow.hood.entry_theta_deg == pytest.approx(47.0, abs=1.5)


def test_frictionless_chain_conserves_energy_between_impacts(paper_case_dict):
    """With μ = 0 the speed anywhere follows v² = v0² + 2gΔz between impacts.

    The hood starts from 3 m/s at 47 deg, fast enough to stay on the surface
    (v² = 9 > gR sin 47° = 4.7), so no impact interrupts it.  Tolerance 1e-6
    relative: the ODE runs at rtol 1e-10; the free-fall path is sampled at 0.2 ms and
    linear interpolation of a vacuum path's velocity is exact.
    """
    data = set_key(paper_case_dict, "liners.polystone.wall_friction", 0.0)
    data = set_key(data, "chute_flow.hood_entry.speed_mps", 3.0)
    flow = predict_flow(_case(data))
    case = flow.case
    z_in = case.hood.point(47.0)[1]
    z_out = case.hood.point(0.0)[1]
    assert flow.hood.exit_speed_mps == pytest.approx(math.sqrt(9.0 + 2 * G * (z_in - z_out)), rel=1e-6)
    fall = flow.free_fall
    v_before = math.hypot(fall.vx_mps[-1], fall.vz_mps[-1])
    assert v_before == pytest.approx(math.sqrt(flow.hood.exit_speed_mps**2 + 2 * G * (z_out - fall.z_m[-1])), rel=1e-6)
    assert flow.spoon.impact_speed_mps == pytest.approx(v_before, rel=1e-12)
    # a frictionless impact keeps exactly the tangential component
    assert flow.spoon.entry_speed_mps == pytest.approx(v_before * math.cos(math.radians(flow.spoon.incidence_deg)), rel=1e-9)
    z_sp_in = case.spoon.point(flow.spoon.entry_theta_deg)[1]
    z_sp_out = case.spoon.point(80.0)[1]
    assert flow.spoon.exit_speed_mps == pytest.approx(
        math.sqrt(flow.spoon.entry_speed_mps**2 + 2 * G * (z_sp_in - z_sp_out)), rel=1e-6
    )


def test_constant_mu_hood_matches_eq2_when_the_stream_rides_the_hood(paper_case_dict):
    """With a constant μ_E and contact all the way the hood reduces to eq. 2 exactly."""
    data = set_key(paper_case_dict, "chute_flow.equivalent_friction", 0.303)
    data = set_key(data, "chute_flow.hood_entry.speed_mps", 2.6)  # 2.6² = 6.8 > gR sin 47° = 4.7
    flow = predict_flow(_case(data))
    assert not flow.hood.airborne_deg
    expected = hood_velocity(0.0, 47.0, 2.6, 0.66, 0.303)
    assert flow.hood.exit_speed_mps == pytest.approx(float(expected), rel=1e-7)


def test_the_papers_entry_flies_clear_then_rides_the_hood():
    """2.15 m/s at 47 deg on the 0.66 m hood is 2 % short of contact (v² < gR sin θ):
    the model follows the stream's short flight and its re-impact, and says so."""
    flow = predict_flow(load_case(CASES / "uow_hood_2mps_5tph_mu0303.yaml"))
    (start, end), = flow.hood.airborne_deg
    assert start == pytest.approx(47.0)
    assert 40.0 < end < 47.0
    assert any(c.name == "hood_contact" and not c.ok for c in flow.checks)
    # the re-impact costs speed: the exit stays below eq. 2's uninterrupted 3.36 m/s
    assert flow.hood.exit_speed_mps < float(hood_velocity(0.0, 47.0, 2.15, 0.66, 0.303))


def test_mass_is_conserved_along_the_stream():
    """ρ_b B H v = Q_m at every sample of both zones (the depth is defined by it)."""
    flow = predict_flow(load_case(CASES / "uow_hood_2mps_5tph.yaml"))
    case = flow.case
    q = case.feed_conveyor.mass_flow_kgs
    for zone in flow.zones:
        ok = np.isfinite(zone.v_mps)
        # the stream is narrower than both chutes here, so B is the stream's own width
        b = zone.width_m
        flux = case.material.bulk_density_kgm3 * b * zone.depth_m[ok] * zone.v_mps[ok]
        assert np.allclose(flux, q, rtol=1e-9)


def test_air_drag_never_speeds_the_stream(paper_case_dict):
    without = predict_flow(_case(paper_case_dict))
    with_drag = predict_flow(_case(set_key(paper_case_dict, "chute_flow.air_drag", True)))
    assert with_drag.hood.exit_speed_mps < without.hood.exit_speed_mps
    assert with_drag.spoon.exit_speed_mps < without.spoon.exit_speed_mps


def test_spoon_position_b_bounces_and_c_does_not():
    """Table 4's position B was set for a large, non-ideal incidence (Figure 17(b))."""
    checks = {}
    for label in ("3mps_B", "3mps_C"):
        flow = predict_flow(load_case(CASES / f"uow_spoon_{label}.yaml"))
        checks[label] = {c.name: c for c in flow.checks}
    assert not checks["3mps_B"]["spoon_bounce"].ok
    assert not checks["3mps_B"]["spoon_impact_angle"].ok
    assert checks["3mps_C"]["spoon_bounce"].ok
    assert checks["3mps_C"]["spoon_impact_angle"].ok


def test_one_mps_case_has_no_hood_and_meets_the_spoon_from_the_trajectory():
    flow = predict_flow(load_case(CASES / "uow_spoon_1mps.yaml"))
    assert flow.hood is None and flow.spoon.entry_source == "computed"
    # section 6.3 / Figure 17: at 1 m/s "the angle of incidence is quite low", unlike
    # the 3 m/s position B; here it is also inside the tool's impact guideline
    bad = predict_flow(load_case(CASES / "uow_spoon_3mps_B.yaml"))
    assert flow.spoon.incidence_deg < bad.spoon.incidence_deg
    assert any(c.name == "spoon_impact_angle" and c.ok for c in flow.checks)


def test_flow_table_of_a_hood_with_a_flight_gap_follows_an_independent_integration():
    """flow.csv's hood rows, for a stream that flies 51.6 -> 41.6 deg across its hood.

    Re-derived here without chute's physics: the flight by scipy's solve_ivp of
    projectile motion (no drag in this case) with an event where it meets the hood's
    circle again, and the flow after it by solve_ivp of Roberts' hood equation
    du/dθ = 2 μ_E u - 2 g R (cos θ + μ_E sin θ), u = v², μ_E = μ_w (1 + K_v Q/(ρ_b B² v))
    (eq. 1 with H = Q/(ρ_b B v)), started from the table's own re-impact row (the
    impact rule is tested elsewhere).

    Tolerances: landing angle 1e-3 deg (chute samples the flight every 0.2 ms and
    interpolates linearly: a position error of g dt²/8 = 5e-8 m, 1e-5 deg on a 0.66 m
    hood); speeds h²/8 max|v''| + 1e-6 m/s, the error bound of the linear interpolation
    between the model's 0.5 deg samples that the table makes, with v'' from the
    independent solution (the integrators themselves agree to ~1e-9).
    """
    from scipy.integrate import solve_ivp

    from chutecli.predict.trajectory import stream_width

    case = load_case(CASES / "uow_spoon_3mps_A.yaml")
    assert not case.chute_flow.air_drag and case.material.adhesive_stress_pa == 0.0
    assert case.chute_flow.equivalent_friction is None
    flow = predict_flow(case)
    table = flow.table()
    hood_rows = table[table.zone == "hood"]
    (take_off, landing), = flow.hood.airborne_deg
    assert 5.0 < take_off - landing  # a real gap, several table rows wide

    # every row off the flight is filled; the rows inside it are not
    inside = (hood_rows.theta_deg > landing) & (hood_rows.theta_deg < take_off)
    assert inside.sum() >= 5
    assert hood_rows.v_mps[inside].isna().all()
    assert hood_rows.v_mps[~inside].notna().all() and hood_rows.depth_m[~inside].notna().all()

    hood = case.hood
    cx, cz = hood.centre_m
    R = hood.radius_m
    v_off = float(hood_rows.v_mps[np.isclose(hood_rows.theta_deg, take_off)].iloc[0])
    t0 = math.radians(take_off)
    # the stream leaves the hood along its flow direction (sin θ, -cos θ)
    y0 = [cx + R * math.cos(t0), cz + R * math.sin(t0), v_off * math.sin(t0), -v_off * math.cos(t0)]

    def fly(t, y):
        return [y[2], y[3], 0.0, -G]

    def meets_hood(t, y):
        return math.hypot(y[0] - cx, y[1] - cz) - R

    meets_hood.terminal, meets_hood.direction = True, 1.0
    # start a hair after take-off: at t = 0 the stream is on the circle
    flight = solve_ivp(fly, (1e-6, 2.0), [y0[0] + 1e-6 * y0[2], y0[1] + 1e-6 * y0[3], y0[2], y0[3] - 1e-6 * G],
                       events=meets_hood, rtol=1e-12, atol=1e-12)
    xh, zh = flight.y_events[0][0][:2]
    assert math.degrees(math.atan2(zh - cz, xh - cx)) == pytest.approx(landing, abs=1e-3)

    mu_w = case.liner(hood.liner).wall_friction
    B = min(stream_width(case), hood.width_m)
    q, rho, kv = case.feed_conveyor.mass_flow_kgs, case.material.bulk_density_kgm3, case.chute_flow.k_v

    def roberts(theta, y):
        v = math.sqrt(y[0])
        mu = mu_w * (1.0 + kv * q / (rho * B * B * v))
        return [2.0 * mu * y[0] - 2.0 * G * R * (math.cos(theta) + mu * math.sin(theta))]

    after = hood_rows[hood_rows.theta_deg <= landing + 1e-9]
    v_land = float(after.v_mps.iloc[0])
    assert float(after.theta_deg.iloc[0]) == pytest.approx(landing)
    theta_end = math.radians(flow.hood.exit_theta_deg)
    ode = solve_ivp(roberts, (math.radians(landing), theta_end), [v_land**2], method="DOP853",
                    rtol=1e-11, atol=1e-12, dense_output=True)
    expected = np.sqrt(ode.sol(np.radians(after.theta_deg.to_numpy()))[0])
    fine = np.linspace(math.radians(landing), theta_end, 2001)
    v_fine = np.sqrt(ode.sol(fine)[0])
    curvature = np.max(np.abs(np.gradient(np.gradient(v_fine, fine), fine)))  # |d²v/dθ²| [m/s/rad²]
    tol = math.radians(0.5) ** 2 / 8 * curvature + 1e-6
    np.testing.assert_allclose(after.v_mps.to_numpy(), expected, rtol=0, atol=tol)
    assert tol < 1e-3  # the bound itself is tight enough to mean something


def _checks(flow) -> dict:
    return {c.name: c for c in flow.checks}


def test_belt_checks_without_and_with_skirt_boards(paper_case_dict):
    # Without skirts: the landing stream's width against the belt's.  With skirts placed round
    # the analytic landing point: it lands inside them; the settled depth is
    # m_dot / (rho_b v_b spacing) exactly (the same float operations); a gap wider than the
    # pellets (4.65 mm) fails the seal, a board lower than the load fails the height, and the
    # same boards moved downstream of the landing fail landing_in_skirts.
    bare = predict_flow(_case(paper_case_dict))
    landing_x = float(bare.landing.x_m[-1])
    c = _checks(bare)
    assert "spill_risk" in c and c["spill_risk"].ok and "landing_in_skirts" not in c
    skirts = {"spacing_m": 0.2, "height_m": 0.1, "gap_m": 0.003, "length_m": 0.6, "from_x_m": landing_x - 0.2,
              "liner": "polystone"}
    fitted = _checks(predict_flow(_case(set_key(paper_case_dict, "receiving_conveyor.skirts", skirts))))
    assert "spill_risk" not in fitted
    assert fitted["landing_in_skirts"].ok and fitted["skirt_height"].ok and fitted["skirt_seal"].ok
    case = _case(paper_case_dict)
    depth = case.feed_conveyor.mass_flow_kgs / (case.material.bulk_density_kgm3
                                                * case.receiving_conveyor.belt_speed_mps * 0.2)
    assert fitted["skirt_height"].value == pytest.approx(depth, rel=1e-12)
    leaky = _checks(predict_flow(_case(set_key(paper_case_dict, "receiving_conveyor.skirts",
                                               {**skirts, "gap_m": 0.005, "height_m": 0.005}))))
    assert not leaky["skirt_seal"].ok and not leaky["skirt_height"].ok
    missed = _checks(predict_flow(_case(set_key(paper_case_dict, "receiving_conveyor.skirts",
                                                {**skirts, "from_x_m": landing_x + 0.05}))))
    assert not missed["landing_in_skirts"].ok
    narrow = _checks(predict_flow(_case(set_key(paper_case_dict, "receiving_conveyor.skirts",
                                                {**skirts, "spacing_m": 0.05}))))
    assert not narrow["landing_in_skirts"].ok  # the 151 mm stream does not fit between boards 50 mm apart
