r"""Loads of a granular stream on chute liners: impact, centripetal pressure, Finnie wear.

The analytic counterparts of the DEM liner maps (:mod:`chutecli.analysis.liners`), so that
DEM and the continuum model can be compared for loads as they are for speeds.

Impact (momentum flux)
    A stream of mass flow :math:`\dot m` meeting a surface at speed :math:`v` and angle
    :math:`\alpha` to it loses its normal momentum: the normal force is
    :math:`F_n = (1 + e)\,\dot m\, v \sin\alpha`, with :math:`e` the share of the normal
    velocity the stream keeps on rebound (0 for a stream that stays on the surface, as
    Roberts' impact model assumes [1]_ [2]_).  Spread over the footprint of a stream of
    cross-section :math:`A_s`, which is :math:`A_s / \sin\alpha`, the mean impact pressure
    is :math:`F_n \sin\alpha / A_s`.
Centripetal pressure on an arc
    A stream following an arc of radius :math:`R` across a width :math:`W` at speed
    :math:`v` carries :math:`\dot m / v` of mass per unit length; turning it needs a
    normal force :math:`\dot m v / R` per unit length, and the wall also carries the
    weight component :math:`g_n` normal to it: the normal pressure is
    :math:`p = \dfrac{\dot m}{W v}\left(\dfrac{v^2}{R} + g_n\right)` — the normal-force
    balance of Roberts' chute-flow model [1]_ [2]_ (eq. 1's :math:`N` per unit area).
Finnie wear
    Finnie's ductile-erosion angle function [3]_ with his :math:`K = 2`:
    :math:`f(\alpha) = \sin 2\alpha - 3\sin^2\alpha` for :math:`\tan\alpha \le 1/3`,
    :math:`\cos^2\alpha / 3` above; zero at grazing and at normal incidence, peak 0.303
    at :math:`\alpha = 16.8^\circ`.  Finnie's eroded volume per impact is
    :math:`\propto m v^2 f(\alpha)`.  LIGGGHTS 3.8 integrates it along each contact
    instead (``src/mesh_module_stress.cpp``): per step
    :math:`2 k f(\gamma) |v_{rel}| |F| \Delta t / A` while the particle approaches the
    facet, :math:`\gamma` the momentary angle of the relative velocity to the facet.
    For a frictionless impact (tangential speed :math:`v_t` kept, normal force
    :math:`F = m\,\mathrm{d}v_n/\mathrm{d}t`) that integral is force-law independent:
    :math:`W A = 2 k m \int_0^{v \sin\alpha} f(\arctan(u/v_t))\sqrt{v_t^2 + u^2}\,\mathrm{d}u`
    (:func:`engine_finnie_impact_wear`, reconstructed here from the engine's source).
    Its angle dependence differs from Finnie's :math:`m v^2 f(\alpha)`: the engine's
    :math:`\gamma` falls to zero at the deepest point of every contact, so its wear per
    impact peaks at a much steeper impact angle (43.3° against Finnie's 16.8°); both vanish
    at normal incidence.

Wear constant: LIGGGHTS' ``k_finnie`` multiplies an energy-like integral [J/m²], so a wear
depth rate is :math:`k\,[\mathrm{m^3/J}]` times the wear power [W/m²]
(:func:`wear_depth_rate_mps`).  No measured constant for polyethylene pellets on UHMWPE
(the paper's Polystone) is known to this tool; a life computed from any assumed constant
is as uncertain as that constant (orders of magnitude between sources for polymers),
and chute states it that way.

References
----------
.. [1] Roberts, A. W. (2003). Chute performance and design for rapid flow conditions.
   Chemical Engineering & Technology 26(2), 163-170.
.. [2] Hastie, Grima & Wypych (2008), section 5 (``/work/shared/reference/hastie_grima_wypych_2008.md``).
.. [3] Finnie, I. (1960). Erosion of surfaces by solid particles. Wear 3(2), 87-103; and
   the LIGGGHTS manual's ``finnie-wear.pdf`` (eq. 4.23).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad

__all__ = [
    "finnie_angle_function",
    "finnie_peak_angle_deg",
    "impact_normal_force_n",
    "impact_pressure_pa",
    "arc_normal_pressure_pa",
    "engine_finnie_impact_wear",
    "wear_depth_rate_mps",
    "wear_life_s",
]

#: Finnie's angle at which f switches branch: tan α = 1/3 (K = 2).
_FINNIE_SWITCH = math.atan(1.0 / 3.0)


def finnie_angle_function(alpha_deg: ArrayLike) -> NDArray[np.float64]:
    """Finnie's ductile-erosion angle function f(α) with K = 2 [-].

    Parameters
    ----------
    alpha_deg : impact angle to the surface [deg], 0 (grazing) to 90 (normal)

    Returns
    -------
    f(α): sin 2α − 3 sin²α for tan α ≤ 1/3, cos²α / 3 above (continuous at 18.4°, 0.3 there).

    >>> [round(float(v), 4) for v in finnie_angle_function([0, 16.85, 18.4349, 90])]
    [0.0, 0.3028, 0.3, 0.0]
    """
    a = np.radians(np.asarray(alpha_deg, dtype=float))
    if np.any((a < 0) | (a > math.pi / 2 + 1e-12)):
        raise ValueError("impact angle must be within 0-90 deg")
    low = np.sin(2 * a) - 3 * np.sin(a) ** 2
    high = np.cos(a) ** 2 / 3
    return np.where(a <= _FINNIE_SWITCH, low, high)


def finnie_peak_angle_deg() -> float:
    """Angle of Finnie's largest wear [deg]: tan 2α = 2/3, 16.85°."""
    return math.degrees(0.5 * math.atan(2.0 / 3.0))


def impact_normal_force_n(mass_flow_kgs: float, speed_mps: float, angle_deg: float, restitution: float = 0.0) -> float:
    """Normal force of a stream on the surface it meets, from its normal momentum flux [N].

    Parameters
    ----------
    mass_flow_kgs : mass flow of the stream [kg/s], ≥ 0
    speed_mps : its speed at impact [m/s], ≥ 0
    angle_deg : its angle to the surface [deg], 0-90
    restitution : share of the normal velocity kept on rebound, 0 (stays, Roberts) to 1
    """
    if not 0 <= restitution <= 1:
        raise ValueError("restitution must be within 0-1")
    if not 0 <= angle_deg <= 90:
        raise ValueError("impact angle must be within 0-90 deg")
    return (1 + restitution) * mass_flow_kgs * speed_mps * math.sin(math.radians(angle_deg))


def impact_pressure_pa(normal_force_n: float, stream_area_m2: float, angle_deg: float) -> float:
    """Mean pressure over the footprint (stream cross-section / sin α) of an impact [Pa].

    Parameters
    ----------
    normal_force_n : the impact's normal force [N] (:func:`impact_normal_force_n`)
    stream_area_m2 : cross-section of the stream normal to its velocity [m²], > 0
    angle_deg : its angle to the surface [deg], > 0
    """
    if stream_area_m2 <= 0 or not 0 < angle_deg <= 90:
        raise ValueError("the stream's area must be > 0 and its angle within (0, 90] deg")
    return normal_force_n * math.sin(math.radians(angle_deg)) / stream_area_m2


def arc_normal_pressure_pa(mass_flow_kgs: ArrayLike, speed_mps: ArrayLike, radius_m: float, width_m: float,
                           gravity_normal_mps2: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Normal pressure of a stream following an arc: (ṁ / (W v)) (v² / R + g_n) [Pa].

    Parameters
    ----------
    mass_flow_kgs : mass flow [kg/s]
    speed_mps : stream speed [m/s], > 0
    radius_m : arc radius [m], > 0 (the stream on the concave side)
    width_m : width the stream spreads over [m], > 0
    gravity_normal_mps2 : component of gravity pressing the stream onto the wall [m/s²]
        (g sin θ on a hood at Roberts' θ, g cos φ on a spoon); negative where it pulls away

    Valid where the stream stays on the wall (the result > 0) and is thin beside R.
    """
    v = np.asarray(speed_mps, dtype=float)
    if np.any(v <= 0) or radius_m <= 0 or width_m <= 0:
        raise ValueError("speed, radius and width must be > 0")
    return np.asarray(mass_flow_kgs, dtype=float) / (width_m * v) * (v**2 / radius_m + np.asarray(gravity_normal_mps2))


def engine_finnie_impact_wear(mass_kg: float, speed_mps: float, angle_deg: float, k_finnie: float = 1.0) -> float:
    """LIGGGHTS' Finnie wear of one frictionless impact, times the facet area [J for k = 1; m³ for k in m³/J].

    The engine's per-step increment 2 k f(γ) |v| |F| Δt / A integrated over the approach
    (see the module notes; reconstructed from ``src/mesh_module_stress.cpp``):
    2 k m ∫₀^{v sin α} f(arctan(u / v_t)) √(v_t² + u²) du with v_t = v cos α.

    Parameters
    ----------
    mass_kg : particle mass [kg]
    speed_mps : impact speed [m/s]
    angle_deg : impact angle to the surface [deg], 0-90
    k_finnie : the engine's constant (1 gives the wear per unit constant, [J])
    """
    a = math.radians(angle_deg)
    vt, vn = speed_mps * math.cos(a), speed_mps * math.sin(a)

    def integrand(u: float) -> float:
        gamma = math.degrees(math.atan2(u, vt))
        return float(finnie_angle_function(gamma)) * math.hypot(vt, u)

    switch = vt / 3.0  # the branch change of f at tan γ = 1/3
    points = [switch] if 0 < switch < vn else None
    value, _ = quad(integrand, 0.0, vn, points=points, limit=200)
    return 2.0 * k_finnie * mass_kg * value


def wear_depth_rate_mps(wear_power_wm2: ArrayLike, wear_constant_m3_per_j: float) -> NDArray[np.float64]:
    """Liner wear depth rate [m/s] from the Finnie wear power per unit constant [W/m²] and a constant [m³/J]."""
    if wear_constant_m3_per_j < 0:
        raise ValueError("the wear constant must be ≥ 0")
    return np.asarray(wear_power_wm2, dtype=float) * wear_constant_m3_per_j


def wear_life_s(thickness_m: float, wear_depth_rate: ArrayLike) -> NDArray[np.float64]:
    """Time to wear through a liner of ``thickness_m`` [m] at a depth rate [m/s] [s]; inf where nothing wears."""
    rate = np.asarray(wear_depth_rate, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(rate > 0, thickness_m / np.where(rate > 0, rate, 1.0), np.inf)


def settled_load_depth_m(mass_flow_kgs: float, bulk_density_kgm3: float, belt_speed_mps: float,
                         loading_width_m: float) -> float:
    r"""Mean depth of the load once it moves with the belt, spread over a loading width [m].

    .. math:: h = \dot m / (\rho_b\, v_b\, W)

    The depth a skirted belt must contain: a load deeper than the skirt boards are high
    spills over them (CEMA's skirtboard height rule uses the same continuity, with a
    surcharge profile instead of a flat one; flat is the mean).

    Parameters
    ----------
    mass_flow_kgs : mass flow [kg/s], >= 0
    bulk_density_kgm3 : loose bulk density [kg/m³], > 0
    belt_speed_mps : receiving belt speed [m/s], > 0
    loading_width_m : width the load spreads over (the skirts' spacing) [m], > 0

    Examples
    --------
    5 t/h of the paper's pellets (514.5 kg/m³) on a 2 m/s belt between skirts 0.2 m apart:

    >>> round(1000 * settled_load_depth_m(5 / 3.6, 514.5, 2.0, 0.2), 2)
    6.75
    """
    if mass_flow_kgs < 0 or bulk_density_kgm3 <= 0 or belt_speed_mps <= 0 or loading_width_m <= 0:
        raise ValueError("mass flow must be >= 0 and bulk density, belt speed and loading width > 0")
    return mass_flow_kgs / (bulk_density_kgm3 * belt_speed_mps * loading_width_m)
