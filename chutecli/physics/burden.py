r"""Cross-section of the burden (the material load) on the feed belt.

The trajectory methods need the burden height :math:`h` (upper stream radius
:math:`R_u = R_b + h`) and the centroid height :math:`a_1` (centroid radius
:math:`R_c = R_b + a_1`), see [1]_ section 1. Design guides tabulate
:math:`a_1` only for belts of 450 mm and wider ([2]_ section 4.2), so the
tool computes the section itself.

Geometry model (source tag: [derived] -- plane geometry, stated here)
---------------------------------------------------------------------
Frame: :math:`y` across the belt from its centre line, :math:`z` up from the
belt surface on the centre line.

* Belt: a flat centre roll of length :math:`c W` (``centre_roll_fraction``)
  plus two wings of length :math:`(1-c)W/2` inclined at the trough angle
  :math:`\lambda` (flat belt: :math:`\lambda = 0`).
* Contact points: at the distance :math:`s` *along the belt* from the centre
  line on both sides.
* Free surface: the circular arc through the two contact points that meets
  them at the surcharge angle :math:`\alpha` to the horizontal. With the
  contact half-width :math:`y_c`, its radius is :math:`r = y_c/\sin\alpha`
  and its centre lies on the centre line :math:`r\cos\alpha` below the chord.
* :math:`s` is solved so that the enclosed area equals the burden area,
  limited by the loaded belt length :math:`b = \max(0.9W - 0.05, 0.5W)`
  (CEMA's edge-distance rule :math:`b = 0.9W - 0.05` m [3]_, floored at half
  the belt for narrow belts -- the floor is this tool's choice, it only acts
  below :math:`W = 0.125` m). :math:`b` is a length of belt, as in CEMA.
* If the area does not fit at :math:`s = b/2` and the given surcharge angle,
  the width stays at the limit, the surcharge angle is raised until the area
  fits and ``overloaded`` is set. Above :math:`\alpha = 90^\circ` the arc
  would overhang its contact points; an area that needs more raises
  :class:`ValueError`.

Area and centroid come from the closed polygon of the belt line and the arc,
discretised into :data:`ARC_SEGMENTS` chords (relative area error about
:math:`(2\alpha)^2/(12 N^2)`, i.e. below :math:`10^{-7}`).

References
----------
.. [1] Project methods notes, section 1 (``/work/shared/reference/methods.md``).
.. [2] Hastie, D. B., A. P. Grima, and P. W. Wypych. "Validated Computer
   Simulation Modelling for Complete Conveyor Transfer Design" (2008).
.. [3] CEMA. Belt Conveyors for Bulk Materials, 6th ed. Conveyor Equipment
   Manufacturers Association, 2005 (edge-distance rule as commonly quoted;
   original not seen here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from chutecli.physics.roots import brentq

__all__ = [
    "BurdenProfile",
    "burden_profile",
    "burden_area",
    "loaded_belt_length",
    "section_polygon",
    "polygon_area_centroid",
    "ARC_SEGMENTS",
]

#: Number of chords the free-surface arc is divided into [-].
ARC_SEGMENTS = 4096

#: Largest surcharge angle used when the burden overloads the belt [deg].
MAX_SURCHARGE_DEG = 90.0


@dataclass(frozen=True)
class BurdenProfile:
    """Cross-section of the burden on the belt.

    Attributes
    ----------
    area_m2 : float
        Enclosed cross-section area, [m^2]
    width_m : float
        Horizontal distance between the two contact points, [m]
    height_m : float
        Height of the crest above the lowest point of the belt, [m]
    centroid_height_m : float
        Height of the section centroid above the belt surface at the centre
        line (:math:`a_1`), [m]
    surcharge_angle_deg : float
        Effective surcharge angle (raised above the requested one when
        overloaded), [deg]
    overloaded : bool
        True if the area did not fit within the loaded belt length at the
        requested surcharge angle, [-]
    """

    area_m2: float
    width_m: float
    height_m: float
    centroid_height_m: float
    surcharge_angle_deg: float
    overloaded: bool


def loaded_belt_length(belt_width_m: float) -> float:
    r"""Length of belt the burden may cover, measured along the belt.

    .. math::
        b = \max(0.9 W - 0.05,\; 0.5 W)

    Source tag: [reconstructed] -- CEMA's edge-distance rule [3]_ as commonly
    quoted (original not seen; the paper loads its belt by it, [2]_ section
    4.1); the :math:`0.5W` floor is this tool's choice and only acts below
    :math:`W = 0.125` m.

    Parameters
    ----------
    belt_width_m : float
        Belt width, [m]

    Returns
    -------
    b : float
        Loaded belt length, [m]

    Examples
    --------
    >>> round(loaded_belt_length(0.3), 6)
    0.22
    """
    if not belt_width_m > 0.0:
        raise ValueError(f"belt_width_m must be > 0, got {belt_width_m!r}")
    return max(0.9 * belt_width_m - 0.05, 0.5 * belt_width_m)


def burden_area(mass_flow_kgps: float, bulk_density_kgm3: float, belt_speed_mps: float) -> float:
    r"""Burden cross-section area from continuity.

    .. math::
        A = \frac{\dot m}{\rho_b V_b}

    Source tag: [derived] (continuity, [1]_ section 1: "area from feed rate,
    bulk density, belt speed").

    Parameters
    ----------
    mass_flow_kgps : float
        Feed rate, [kg/s] (1 t/h = 1/3.6 kg/s)
    bulk_density_kgm3 : float
        Loose bulk density of the burden, [kg/m^3]
    belt_speed_mps : float
        Belt speed, [m/s]

    Returns
    -------
    A : float
        Cross-section area, [m^2]

    Examples
    --------
    >>> round(burden_area(35 / 3.6, 514.5, 7.0), 5)
    0.0027
    """
    if not mass_flow_kgps > 0.0:
        raise ValueError(f"mass_flow_kgps must be > 0, got {mass_flow_kgps!r}")
    if not bulk_density_kgm3 > 0.0:
        raise ValueError(f"bulk_density_kgm3 must be > 0, got {bulk_density_kgm3!r}")
    if not belt_speed_mps > 0.0:
        raise ValueError(f"belt_speed_mps must be > 0, got {belt_speed_mps!r}")
    return mass_flow_kgps / (bulk_density_kgm3 * belt_speed_mps)


def _contact_point(s: float, half_centre: float, trough_rad: float) -> tuple[float, float]:
    if s <= half_centre:
        return s, 0.0
    wing = s - half_centre
    return half_centre + wing * math.cos(trough_rad), wing * math.sin(trough_rad)


def section_polygon(
    contact_distance_m: float,
    belt_width_m: float,
    trough_angle_deg: float,
    surcharge_angle_deg: float,
    centre_roll_fraction: float,
    segments: int = ARC_SEGMENTS,
) -> np.ndarray:
    r"""Closed counter-clockwise polygon of the burden section.

    Source tag: [derived] (geometry of the module notes).

    Parameters
    ----------
    contact_distance_m : float
        Distance :math:`s` of each contact point from the centre line,
        measured along the belt, [m]
    belt_width_m : float
        Belt width :math:`W`, [m]
    trough_angle_deg : float
        Wing inclination :math:`\lambda`, [deg]
    surcharge_angle_deg : float
        Angle :math:`\alpha` of the free surface to the horizontal at the
        contact points, :math:`0 < \alpha \le 90`, [deg]
    centre_roll_fraction : float
        Centre roll length over belt width, [-]
    segments : int, optional
        Number of chords of the arc, [-]

    Returns
    -------
    yz : ndarray of shape (n, 2)
        Vertices (y, z), first vertex not repeated, [m]
    """
    half_centre = 0.5 * centre_roll_fraction * belt_width_m
    trough = math.radians(trough_angle_deg)
    alpha = math.radians(surcharge_angle_deg)
    yc, zc = _contact_point(contact_distance_m, half_centre, trough)
    r = yc / math.sin(alpha)
    z_centre = zc - r * math.cos(alpha)
    phi = np.linspace(alpha, -alpha, segments + 1)
    arc = np.column_stack((r * np.sin(phi), z_centre + r * np.cos(phi)))
    if contact_distance_m > half_centre and trough > 0.0:
        # Contact on the wings: close down the left wing, across the centre
        # roll and up the right wing; otherwise the closing chord is the belt.
        return np.vstack((arc, [(-half_centre, 0.0), (half_centre, 0.0)]))
    return arc


def polygon_area_centroid(yz: np.ndarray) -> tuple[float, float, float]:
    r"""Area and centroid of a simple closed polygon (shoelace formula).

    .. math::
        A = \tfrac12\sum_i (y_i z_{i+1} - y_{i+1} z_i), \qquad
        \bar z = \frac{1}{6A}\sum_i (z_i + z_{i+1})(y_i z_{i+1} - y_{i+1} z_i)

    Source tag: [derived] (Green's theorem).

    Parameters
    ----------
    yz : ndarray of shape (n, 2)
        Vertices in counter-clockwise order, [m]

    Returns
    -------
    area : float
        Enclosed area, [m^2]
    y_bar : float
        Centroid abscissa, [m]
    z_bar : float
        Centroid ordinate, [m]
    """
    y = yz[:, 0]
    z = yz[:, 1]
    y1 = np.roll(y, -1)
    z1 = np.roll(z, -1)
    cross = y * z1 - y1 * z
    area = 0.5 * float(cross.sum())
    if area == 0.0:
        return 0.0, 0.0, 0.0
    y_bar = float(((y + y1) * cross).sum()) / (6.0 * area)
    z_bar = float(((z + z1) * cross).sum()) / (6.0 * area)
    return area, y_bar, z_bar


def burden_profile(
    area_m2: float,
    belt_width_m: float,
    trough_angle_deg: float = 0.0,
    surcharge_angle_deg: float = 20.0,
    centre_roll_fraction: float = 1.0 / 3.0,
) -> BurdenProfile:
    r"""Solve the burden cross-section for a given area.

    The contact distance :math:`s` along the belt solves
    :math:`A_{polygon}(s, \alpha) = A` within :math:`s \le b/2`,
    :math:`b = \max(0.9W - 0.05, 0.5W)`; if even :math:`s = b/2` is too small,
    :math:`\alpha` is raised instead and the profile is flagged overloaded.
    Source tag: [derived] for the geometry of the module notes; the width
    limit is [reconstructed] (:func:`loaded_belt_length`).

    Parameters
    ----------
    area_m2 : float
        Burden cross-section area, e.g. from :func:`burden_area`, [m^2]
    belt_width_m : float
        Belt width :math:`W`, [m]
    trough_angle_deg : float, optional
        Trough (wing) angle, :math:`0 \le \lambda \le 60`, [deg]
    surcharge_angle_deg : float, optional
        Surcharge angle of the free surface, :math:`0 < \alpha \le 90`, [deg]
    centre_roll_fraction : float, optional
        Centre roll length over belt width, :math:`0 \le c \le 1` (ignored
        for a flat belt), [-]

    Returns
    -------
    profile : BurdenProfile
        Section properties, [SI]

    Raises
    ------
    ValueError
        For arguments out of range, a zero area, or an area that exceeds the
        section at the loaded width with a 90 degree surcharge.

    Examples
    --------
    Paper's rig, 35 t/h at 7 m/s on the 300 mm flat belt:

    >>> p = burden_profile(0.0027, 0.3)
    >>> round(p.height_m * 1000, 2), round(p.centroid_height_m * 1000, 2), p.overloaded
    (18.84, 7.55, False)
    """
    if not area_m2 > 0.0:
        raise ValueError(f"area_m2 must be > 0, got {area_m2!r}")
    b = loaded_belt_length(belt_width_m)
    if not 0.0 <= trough_angle_deg <= 60.0:
        raise ValueError(f"trough_angle_deg must be in [0, 60], got {trough_angle_deg!r}")
    if not 0.0 < surcharge_angle_deg <= MAX_SURCHARGE_DEG:
        raise ValueError(
            f"surcharge_angle_deg must be in (0, {MAX_SURCHARGE_DEG:g}], got {surcharge_angle_deg!r}"
        )
    if not 0.0 <= centre_roll_fraction <= 1.0:
        raise ValueError(
            f"centre_roll_fraction must be in [0, 1], got {centre_roll_fraction!r}"
        )
    if trough_angle_deg == 0.0:
        centre_roll_fraction = 1.0

    def area_at(s: float, alpha_deg: float) -> float:
        poly = section_polygon(s, belt_width_m, trough_angle_deg, alpha_deg, centre_roll_fraction)
        return polygon_area_centroid(poly)[0]

    s_max = 0.5 * b
    alpha = surcharge_angle_deg
    overloaded = False
    full = area_at(s_max, alpha)
    if area_m2 <= full:
        # Area grows monotonically with s, so the bracket holds a single root.
        s = brentq(lambda s: area_at(s, alpha) - area_m2, 0.0, s_max,
                   xtol=1e-13 * belt_width_m, rtol=1e-14, maxiter=200)
    else:
        s = s_max
        top = area_at(s_max, MAX_SURCHARGE_DEG)
        if area_m2 > top:
            raise ValueError(
                f"burden area {area_m2:.6g} m^2 does not fit on the belt: the section at the "
                f"loaded length {b:.4g} m with a {MAX_SURCHARGE_DEG:g} deg surcharge holds "
                f"{top:.6g} m^2"
            )
        alpha = brentq(lambda a: area_at(s_max, a) - area_m2, surcharge_angle_deg,
                       MAX_SURCHARGE_DEG, xtol=1e-12, rtol=1e-14, maxiter=200)
        overloaded = True

    poly = section_polygon(s, belt_width_m, trough_angle_deg, alpha, centre_roll_fraction)
    area, _, z_bar = polygon_area_centroid(poly)
    half_centre = 0.5 * centre_roll_fraction * belt_width_m
    yc, zc = _contact_point(s, half_centre, math.radians(trough_angle_deg))
    a = math.radians(alpha)
    r = yc / math.sin(a)
    crest = zc + r * (1.0 - math.cos(a))
    return BurdenProfile(
        area_m2=area,
        width_m=2.0 * yc,
        height_m=crest,
        centroid_height_m=z_bar,
        surcharge_angle_deg=float(alpha),
        overloaded=overloaded,
    )
