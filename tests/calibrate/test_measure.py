"""Measuring a heap as the rig's camera does: closed forms on built particle sets.

(The same measures on dumps recorded from real LIGGGHTS runs: test_recorded_runs.py.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from chutecli.calibrate.measure import (
    COVERAGE_EDGE,
    annulus_coverage,
    discharge_time,
    edge_radius,
    formation_time,
    heap_state,
    spread_radius,
)


def test_annulus_coverage_closed_form():
    # 7 spheres of radius 3 mm centred at ρ = 55 mm: they lie in the annulus [50, 60) mm
    rho = np.full(7, 0.055)
    centres, cov = annulus_coverage(rho, 0.003, 0.01)
    k = 5
    assert centres[k] == pytest.approx(0.055)
    assert cov[k] == pytest.approx(7 * math.pi * 0.003**2 / (math.pi * (0.06**2 - 0.05**2)), rel=1e-12)
    assert np.count_nonzero(cov) == 1
    with pytest.raises(ValueError):
        annulus_coverage(rho, 0.003, 0.0)


@pytest.mark.parametrize("coverage, expected", [
    ([2.0, 1.5, 0.8, 0.2, 0.0], 3.0),      # 2.5 + (0.8 - 0.5) / (0.8 - 0.2)
    ([0.1, 1.0, 0.9, 0.1, 0.0], 3.0),      # a hollow centre does not end the heap
    ([2.0, 0.6, 0.2, 0.7, 0.1], 3.5 + 0.2 / 0.6),  # the outermost crossing
    ([0.1, 0.2, 0.0], 0.0),                # no heap
])
def test_edge_radius(coverage, expected):
    x = np.arange(len(coverage)) + 0.5
    r = edge_radius(x, np.asarray(coverage))
    assert COVERAGE_EDGE == 0.5
    assert r == pytest.approx(expected, rel=1e-12)


def _monolayer(radius_m: float, d: float) -> np.ndarray:
    """Centres of touching spheres on a square lattice of pitch d inside a disc."""
    g = np.arange(-radius_m, radius_m + d / 2, d)
    x, y = np.meshgrid(g, g)
    keep = np.hypot(x, y) <= radius_m - d / 2
    return np.column_stack([x[keep], y[keep]])


def test_monolayer_disc_diameter_and_height_with_strays_and_flyers():
    d, R = 0.006, 0.1
    xy = _monolayer(R, d)
    rng = np.random.default_rng(1)
    # 30 strays rolling away on the belt between 0.2 and 0.28 m, and 20 particles in flight
    # above the disc (the hopper's stream): neither is heap
    a = rng.uniform(0, 2 * np.pi, 30)
    s = rng.uniform(0.2, 0.28, 30)
    strays = np.column_stack([s * np.cos(a), s * np.sin(a)])
    flyers = rng.uniform(-0.02, 0.02, (20, 2))
    x = np.r_[xy[:, 0], strays[:, 0], flyers[:, 0]]
    y = np.r_[xy[:, 1], strays[:, 1], flyers[:, 1]]
    z = np.r_[np.full(len(xy) + 30, d / 2), np.full(20, 0.06)]
    speed = np.r_[np.zeros(len(xy) + 30), np.full(20, 1.3)]
    r = np.full(x.size, d / 2)
    m = np.full(x.size, 1e-4)
    st = heap_state(x, y, z, r, m, time_s=1.0, bin_m=d, speed_mps=speed)
    # square lattice of touching spheres covers π/4 of the belt: the edge falls through
    # 0.5 within one annulus of the outermost centres (R - d/2 .. R + d/2)
    assert R - 1.5 * d <= st.diameter_m / 2 <= R + d
    assert st.height_m == pytest.approx(d, rel=1e-12)  # one layer: tops at one diameter
    # the edge runs through the outermost ring of centres: part of that ring is outside
    assert st.mass_in_heap_kg == pytest.approx(len(xy) * 1e-4, rel=0.05)
    assert st.mass_total_kg == pytest.approx(x.size * 1e-4)
    assert st.angle_deg == pytest.approx(math.degrees(math.atan2(d, st.diameter_m / 2)))
    # the flyers count when their speed is not given (the stream would set the height)
    assert heap_state(x, y, z, r, m, time_s=1.0, bin_m=d).height_m == pytest.approx(0.06 + d / 2)


def test_material_above_the_outlet_is_not_heap():
    d = 0.006
    xy = _monolayer(0.05, d)
    x = np.r_[xy[:, 0], 0.0]
    y = np.r_[xy[:, 1], 0.0]
    z = np.r_[np.full(len(xy), d / 2), 0.09]  # one particle still in a hopper above 0.075
    st = heap_state(x, y, z, np.full(x.size, d / 2), np.ones(x.size), time_s=0.0, below_z_m=0.075)
    assert st.height_m == pytest.approx(d)
    empty = heap_state(np.zeros(1), np.zeros(1), np.full(1, 0.09), np.full(1, d / 2), np.ones(1), time_s=0.0, below_z_m=0.075)
    assert (empty.diameter_m, empty.height_m) == (0.0, 0.0)


def test_formation_time_and_rest_flag():
    t = np.arange(0, 2.0001, 0.02)
    start = 0.5
    # the heap grows from the start to t = 1.2 s, then stays
    grow = np.clip((t - start) / 0.7, 0, 1)
    d = 0.06 + 0.15 * grow
    h = 0.18 - 0.145 * grow
    tform, rest = formation_time(t, d, h, start, tolerance_m=0.006)
    # first frame within 6 mm of the final values: both measures (d: 0.15 grow >= 0.144,
    # h: 0.145 grow >= 0.139): grow >= 0.96 -> t >= 0.5 + 0.672
    assert tform == pytest.approx(0.68, abs=0.021) and rest
    # still spreading at the end: a lower bound, flagged
    tform2, rest2 = formation_time(t, 0.06 + 0.5 * t, h, start, tolerance_m=0.006)
    assert not rest2 and tform2 == pytest.approx(t[-1] - start, abs=0.05)
    with pytest.raises(ValueError):
        formation_time(t, d, h, 5.0, 0.006)


def test_discharge_time_linear_mass():
    t = np.arange(0.0, 3.0001, 0.1)
    m = np.clip(1.0 - (t - 0.5) / 2.0, 0, 1)  # empties at a steady rate from 0.5 s to 2.5 s
    # 99 % gone at 0.5 + 1.98 s; linear between frames is exact for a linear decline
    assert discharge_time(t, m, 0.5) == pytest.approx(1.98, rel=1e-9)
    assert math.isnan(discharge_time(t, np.ones_like(t), 0.5))
    with pytest.raises(ValueError):
        discharge_time(t, m, 0.5, share=1.5)


def test_angle_of_repose_of_a_cone_and_its_error():
    """Edge points of a cone of 30 deg on both sides (with a flat top and a toe outside
    the flank band): the fit gives 30 deg exactly, error 0; with noise, the error is the
    slope's standard error, which shrinks as 1/sqrt(n)."""
    from chutecli.calibrate.measure import angle_of_repose

    x = np.linspace(-0.1, 0.1, 81)
    z = np.clip(0.1 * np.tan(np.radians(30)) - np.abs(x) * np.tan(np.radians(30)), 0, 0.05)
    angle, error = angle_of_repose(x, z)
    assert angle == pytest.approx(30.0, abs=1e-9) and error == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(3)
    errors = []
    for n in (81, 801):
        xs = np.linspace(-0.1, 0.1, n)
        zs = np.clip(0.1 * np.tan(np.radians(30)) - np.abs(xs) * np.tan(np.radians(30)), 0, 0.05) + rng.normal(0, 5e-4, n)
        a, e = angle_of_repose(xs, zs)
        assert abs(a - 30) < 4 * e
        errors.append(e)
    assert errors[1] == pytest.approx(errors[0] / np.sqrt(10), rel=0.35)
    assert np.isnan(angle_of_repose([0.0, 0.01], [0.02, 0.01])[0])  # too few points


def test_side_profile_of_one_sphere():
    from chutecli.calibrate.measure import side_profile

    p = side_profile(np.array([0.0]), np.array([0.01]), np.array([0.01]), column_m=0.005)
    # columns at +-0.0025 and +-0.0075 from the centre: the disc's top there
    assert list(p["x_m"]) == pytest.approx([-0.0075, -0.0025, 0.0025, 0.0075])
    assert list(p["z_m"]) == pytest.approx([0.01 + np.sqrt(1e-4 - 0.0075**2), 0.01 + np.sqrt(1e-4 - 0.0025**2)] * 1
                                           + [0.01 + np.sqrt(1e-4 - 0.0025**2), 0.01 + np.sqrt(1e-4 - 0.0075**2)])


def test_spread_radius_counts_the_fill_outwards_with_lost_particles_beyond():
    # 100 equal particles at 1, 2, ..., 100 mm: 90 % of the fill lies within 90 mm
    rho = np.arange(1, 101) * 1e-3
    assert spread_radius(rho, 0.01, 1.0) == pytest.approx(0.090, abs=1e-15)
    # the same belt after 5 of a fill of 105 rolled off it: 90 % of 105 = 94.5 particles
    # are never counted inside 100 mm, so none is left to count at 95 (the arrays hold 100)
    assert spread_radius(rho, 0.01, 1.05) == pytest.approx(0.095, abs=1e-15)
    # more than a tenth of the fill lost: no radius holds 90 % of it
    assert math.isnan(spread_radius(rho, 0.01, 1.2))
    # a heavy particle near the axis counts for its mass, not as one
    m = np.full(100, 0.01)
    m[0] = 0.5
    # 0.5 + 0.01 (k - 1) >= 0.9 x 1.49 = 1.341 first at k = 86
    assert spread_radius(rho, m, float(m.sum())) == pytest.approx(0.086, abs=1e-15)
    with pytest.raises(ValueError):
        spread_radius(rho, 0.01, 0.0)
    with pytest.raises(ValueError):
        spread_radius(rho, 0.01, 1.0, share=0.0)
