"""The bench meshes (chutecli.geometry.bench): areas, bounds and normals against closed forms.

A facetted circle of n facets with vertices on the true circle has perimeter
2 n R sin(π/n); a frustum's facets are planar trapezoids split in two, so areas
follow exactly.  Tolerances are 1e-12 relative (a few float operations on O(0.1)
numbers) unless stated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from chutecli.geometry.bench import (
    frustum,
    frustum_volume_m3,
    hopper_height_m,
    rectangle_plate,
    round_facets,
    square_plate,
)


def test_square_plate_area_bounds_and_normal():
    p = square_plate("s", 0.6)
    assert p.area == pytest.approx(0.36, rel=1e-12)
    assert p.bounds == ((-0.3, -0.3, 0.0), (0.3, 0.3, 0.0))
    assert np.allclose(p.normals, [0, 0, 1])
    with pytest.raises(ValueError):
        square_plate("s", 0.0)


def test_rectangle_plate():
    p = rectangle_plate("g", -0.03, 0.03, -0.03, 0.03, 0.075)
    assert p.area == pytest.approx(0.0036, rel=1e-12)
    assert np.allclose(p.normals, [0, 0, 1])
    with pytest.raises(ValueError):
        rectangle_plate("g", 0.1, 0.0, 0.0, 0.1, 0.0)


def test_cylinder_area_closed_and_inward():
    r, h, n = 0.032, 0.184, 48
    tube = frustum("tube", r, r, 0.0, h, n)
    assert len(tube) == 2 * n
    # perimeter of the inscribed polygon times the height
    assert tube.area == pytest.approx(2 * n * r * math.sin(math.pi / n) * h, rel=1e-12)
    (x0, y0, z0), (x1, y1, z1) = tube.bounds
    assert (z0, z1) == (0.0, h) and x1 == pytest.approx(r, rel=1e-12) and y1 <= r
    # every normal horizontal and pointing at the axis (the material's side)
    c = tube.centroids
    assert np.allclose(tube.normals[:, 2], 0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", tube.normals[:, :2], -c[:, :2]) > 0)
    # all vertices on the true circle
    v = tube.vertices
    assert np.allclose(np.hypot(v[:, 0], v[:, 1]), r, rtol=1e-12)
    assert tube.duplicate_facets() == 0 and tube.degenerate_facets() == 0


def test_cone_area_normals_and_volume():
    r0, r1, z0, n = 0.02, 0.06, 0.075, 64
    h = hopper_height_m(0.04, 0.12, 30.0)
    assert h == pytest.approx(0.04 / math.tan(math.radians(30)), rel=1e-12)
    cone = frustum("hopper", r0, r1, z0, z0 + h, n)
    # lateral area of the polygonal frustum: n trapezoids of parallel sides 2 r sin(π/n)
    # and slant height between the flats' midlines (apothems r cos(π/n))
    a = math.cos(math.pi / n)
    slant = math.hypot(h, (r1 - r0) * a)
    assert cone.area == pytest.approx(n * (r0 + r1) * math.sin(math.pi / n) * slant, rel=1e-12)
    # the normals face the axis and upwards (the material sits inside, on the wall)
    c = cone.centroids
    assert np.all(cone.normals[:, 2] > 0)
    assert np.all(np.einsum("ij,ij->i", cone.normals[:, :2], -c[:, :2]) > 0)
    # a wall at the half angle α from the vertical: the flats' inward normals rise at
    # atan(tan α cos(π/n)) from the horizontal (the flats lie at the apothem)
    rise = math.atan(math.tan(math.radians(30.0)) * a)
    assert np.allclose(cone.normals[:, 2], math.sin(rise), rtol=1e-9)
    assert frustum_volume_m3(r0, r1, h) == pytest.approx(math.pi * h * (r0**2 + r0 * r1 + r1**2) / 3, rel=1e-15)
    # a frustum with equal radii is a cylinder
    assert frustum_volume_m3(0.03, 0.03, 0.1) == pytest.approx(math.pi * 0.03**2 * 0.1, rel=1e-15)


@pytest.mark.parametrize("bad", [dict(r_bottom_m=0.0), dict(z_top_m=-1.0), dict(n_facets=2)])
def test_frustum_refuses_bad_arguments(bad):
    args = dict(name="f", r_bottom_m=0.02, r_top_m=0.06, z_bottom_m=0.0, z_top_m=0.1, n_facets=24) | bad
    with pytest.raises(ValueError):
        frustum(**args)


def test_round_facets_follow_the_chord_tolerance():
    # 0.05 x 6 mm chord tolerance on the 32 mm radius: 16 deg; the 7.5 deg cap rules
    assert round_facets(0.032, 0.006, 0.05) == 48
    # a tighter tolerance asks for more facets than the cap
    n = round_facets(0.032, 0.006, 0.001)
    assert 0.032 * (1 - math.cos(math.pi / n)) <= 0.001 * 0.006 * (1 + 1e-9)
