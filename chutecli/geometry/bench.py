"""Meshes and closed forms of the paper's bench tests (Hastie, Grima & Wypych 2008, section 2.1).

The slump test's tube and the hopper test's cone are frustums about the z axis, the
belt and the slide gate horizontal plates; :mod:`chutecli.calibrate.bench` places them
and writes the deck.  Pure functions of lengths [m] and angles [deg].
"""

from __future__ import annotations

import math

import numpy as np

from chutecli.geometry.mesh import TriMesh, facets_for_arc, orient_facets, ruled_strip

#: Largest facet angle round the tube and the hopper [deg]: with the chord tolerance
#: this gives 48 facets round the 64 mm tube; the transfer's 1 deg (a turning pulley)
#: would multiply the wall-contact cost for a wall that does not turn.
ROUND_MAX_FACET_DEG = 7.5


def square_plate(name: str, side_m: float, z_m: float = 0.0) -> TriMesh:
    """A horizontal square of side ``side_m`` [m] centred on the z axis at ``z_m`` [m], normal up."""
    if not side_m > 0:
        raise ValueError(f"side_m must be > 0, got {side_m!r}")
    h = side_m / 2
    c = np.array([[-h, -h, z_m], [h, -h, z_m], [h, h, z_m], [-h, h, z_m]])
    return TriMesh(name, np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]]))


def rectangle_plate(name: str, x0_m: float, x1_m: float, y0_m: float, y1_m: float, z_m: float) -> TriMesh:
    """A horizontal rectangle [x0, x1] × [y0, y1] at height ``z_m`` [m], normal up."""
    if not (x1_m > x0_m and y1_m > y0_m):
        raise ValueError("rectangle corners must be ordered (x0 < x1, y0 < y1)")
    c = np.array([[x0_m, y0_m, z_m], [x1_m, y0_m, z_m], [x1_m, y1_m, z_m], [x0_m, y1_m, z_m]])
    return TriMesh(name, np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]]))


def frustum(name: str, r_bottom_m: float, r_top_m: float, z_bottom_m: float, z_top_m: float, n_facets: int) -> TriMesh:
    """The side of a (truncated) cone about the z axis, normals towards the axis.

    Vertices lie on the true circles, ``n_facets`` equal sectors round; a cylinder when
    both radii are equal.

    Parameters
    ----------
    r_bottom_m, r_top_m : radii at the bottom and the top [m], > 0
    z_bottom_m, z_top_m : heights of the two ends [m], bottom below top
    n_facets : facets round the axis, >= 3
    """
    if not (r_bottom_m > 0 and r_top_m > 0):
        raise ValueError("radii must be > 0")
    if not z_top_m > z_bottom_m:
        raise ValueError("z_top_m must exceed z_bottom_m")
    if n_facets < 3:
        raise ValueError("a round wall needs at least 3 facets")
    phi = np.linspace(0.0, 2 * math.pi, n_facets + 1)
    phi[-1] = 0.0  # close the ring on the very first vertex
    ring = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
    lower = ring * [r_bottom_m, r_bottom_m, 0] + [0, 0, z_bottom_m]
    upper = ring * [r_top_m, r_top_m, 0] + [0, 0, z_top_m]
    mesh = ruled_strip(name, lower, upper)
    # inwards: towards the axis (the side the material is on)
    return orient_facets(mesh, lambda c: np.column_stack([-c[:, 0], -c[:, 1], np.zeros(len(c))]))


def round_facets(radius_m: float, particle_diameter_m: float, chord_tolerance: float) -> int:
    """Facets round a circle of ``radius_m`` [m]: the case's chord tolerance (a share of
    the particle diameter) and at most :data:`ROUND_MAX_FACET_DEG` per facet."""
    return max(12, facets_for_arc(radius_m, 360.0, chord_tolerance * particle_diameter_m, ROUND_MAX_FACET_DEG))


def hopper_height_m(outlet_diameter_m: float, top_diameter_m: float, half_angle_deg: float) -> float:
    """Height of a conical hopper's wall [m] from its diameters and half angle from the vertical [deg]."""
    if not top_diameter_m > outlet_diameter_m > 0:
        raise ValueError("top_diameter_m must exceed outlet_diameter_m > 0")
    if not 0 < half_angle_deg < 90:
        raise ValueError("half_angle_deg must lie in (0, 90)")
    return (top_diameter_m - outlet_diameter_m) / 2 / math.tan(math.radians(half_angle_deg))


def frustum_volume_m3(r_bottom_m: float, r_top_m: float, height_m: float) -> float:
    """Volume of a truncated cone [m^3]: π h (R² + R r + r²) / 3."""
    return math.pi * height_m * (r_bottom_m**2 + r_bottom_m * r_top_m + r_top_m**2) / 3
