"""The bench tests' geometry from the calibration cases: meshes placed, fill and volumes against closed forms
(the meshes themselves: tests/geometry/test_bench_meshes.py).

A facetted circle of n facets with vertices on the true circle has perimeter
2 n R sin(π/n); a frustum's facets are planar trapezoids split in two, so areas
follow exactly.  Tolerances are 1e-12 relative (a few float operations on O(0.1)
numbers) unless stated.
"""

from __future__ import annotations

import math

import pytest

from chutecli.calibrate.bench import FILL_FRACTION, bench_geometry, hopper_geometry, slump_geometry
from chutecli.errors import CaseError
from chutecli.geometry.bench import frustum_volume_m3, hopper_height_m
from chutecli.spec.loader import load_case
from chutecli.spec.overrides import with_overrides
from tests.conftest import CASES

SLUMP = CASES / "calibration" / "uow_pellets_slump.yaml"
HOPPER = CASES / "calibration" / "uow_pellets_hopper.yaml"


def test_slump_geometry_from_the_case():
    case = load_case(SLUMP)
    g = slump_geometry(case)
    assert set(g.meshes) == {"surface", "tube"}
    assert g.liners == {"surface": "belt", "tube": "acrylic"}
    tube = g.meshes["tube"]
    assert tube.bounds[1][2] == pytest.approx(0.184) and tube.bounds[0][2] == 0.0
    # the paper's tube: volume π (0.032)^2 0.184 at the loose-poured 514.5 kg/m^3
    assert g.vessel_volume_m3 == pytest.approx(math.pi * 0.032**2 * 0.184, rel=1e-12)
    assert g.fill_mass_kg == pytest.approx(514.5 * g.vessel_volume_m3, rel=1e-12)
    # the fill column holds the solid volume at the insertion fraction, inside the tube
    lo, hi = g.fill_z_m
    solid = g.fill_mass_kg / 919.2
    assert (hi - lo) * math.pi * g.fill_radius_m**2 * FILL_FRACTION == pytest.approx(solid, rel=1e-9)
    assert g.fill_radius_m < 0.032 * math.cos(math.pi / 48)
    assert g.motion_velocity_mps == (0.0, 0.0, 0.1) and g.motion_travel_m == pytest.approx(0.184)


def test_hopper_geometry_from_the_case():
    case = load_case(HOPPER)
    g = hopper_geometry(case)
    assert set(g.meshes) == {"surface", "hopper", "gate"}
    cone, gate = g.meshes["hopper"], g.meshes["gate"]
    assert cone.bounds[0][2] == pytest.approx(0.075)  # the paper: outlet 75 mm above the belt
    assert gate.bounds[0][2] == gate.bounds[1][2] == pytest.approx(0.075)
    # the gate covers the outlet with room to spare, and slides clear of it
    assert gate.bounds[0][0] < -0.02 and gate.bounds[1][0] > 0.02
    assert gate.bounds[0][0] + g.motion_travel_m > 0.02
    h = hopper_height_m(0.04, 0.12, 30.0)
    assert g.vessel_volume_m3 == pytest.approx(frustum_volume_m3(0.02, 0.06, h), rel=1e-12)
    assert g.fill_z_m[0] > 0.075 + h  # poured from above the rim


def test_unknown_liner_names_its_key():
    case = with_overrides(load_case(SLUMP), {"calibration.slump.tube_liner": "glass"})
    with pytest.raises(CaseError) as info:
        bench_geometry(case, "slump")
    assert info.value.key == "calibration.slump.tube_liner" and "glass" in info.value.message


def test_too_narrow_outlet_is_refused():
    case = with_overrides(load_case(HOPPER), {"calibration.hopper.outlet_diameter_m": 0.015})
    with pytest.raises(CaseError) as info:
        bench_geometry(case, "hopper")
    assert info.value.key == "calibration.hopper.outlet_diameter_m"


def test_hopper_model_validation():
    with pytest.raises(CaseError) as info:
        with_overrides(load_case(HOPPER), {"calibration.hopper.top_diameter_m": 0.03})
    assert info.value.key == "calibration.hopper"
    with pytest.raises(CaseError) as info:
        with_overrides(load_case(SLUMP), {"calibration.slump.bogus_m": 1.0})
    assert info.value.key == "calibration.slump.bogus_m"
