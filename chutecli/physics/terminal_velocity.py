r"""Terminal settling velocity of a non-spherical particle in air.

The terminal velocity sets the drag constant :math:`k = g/v_t^2` of the
quadratic-drag free flight in :mod:`chutecli.physics.flight`.

Drag correlations
-----------------
.. autofunction:: drag_coefficient_pettyjohn
.. autofunction:: drag_coefficient_haider_levenspiel

Terminal velocity
-----------------
.. autofunction:: terminal_velocity
.. autodata:: TERMINAL_VELOCITY_METHODS

All functions take and return SI floats and raise :class:`ValueError` for
arguments outside their valid range.

References
----------
.. [1] Pettyjohn, E. S., and E. B. Christiansen. "Effect of Particle Shape on
   Free-Settling Rates of Isometric Particles." Chemical Engineering Progress
   44, no. 2 (1948): 157-172.
.. [2] Haider, A., and O. Levenspiel. "Drag Coefficient and Terminal Velocity
   of Spherical and Nonspherical Particles." Powder Technology 58, no. 1
   (1989): 63-70. doi:10.1016/0032-5910(89)80008-7.
.. [3] Hastie, D. B., A. P. Grima, and P. W. Wypych. "Validated Computer
   Simulation Modelling for Complete Conveyor Transfer Design" (2008), Table 1
   (``/work/shared/reference/hastie_grima_wypych_2008.md``).
.. [4] Project methods notes, section 2 (``/work/shared/reference/methods.md``).
"""

from __future__ import annotations

import math
from typing import Callable

from chutecli.constants import AIR_DENSITY, AIR_VISCOSITY, G
from chutecli.physics.roots import brentq

__all__ = [
    "drag_coefficient_pettyjohn",
    "drag_coefficient_haider_levenspiel",
    "terminal_velocity",
    "terminal_velocity_pettyjohn",
    "terminal_velocity_haider_levenspiel",
    "TERMINAL_VELOCITY_METHODS",
    "PETTYJOHN_SPHERICITY_MIN",
    "NEWTON_REYNOLDS_MIN",
    "NEWTON_REYNOLDS_MAX",
    "HAIDER_LEVENSPIEL_REYNOLDS_MAX",
]

#: Lowest sphericity of the isometric particles behind Pettyjohn and
#: Christiansen's correlation [1]_ [-].
PETTYJOHN_SPHERICITY_MIN = 0.67

#: Lower Reynolds bound accepted for the Newton-regime (constant C_D) result.
#: [1]_ fitted 2e3 < Re < 2e5; 1e3 is the usual lower edge of Newton's regime
#: for spheres, so that the paper's pellets (Re ~ 2050) are not rejected by a
#: rounding of the air properties [-].
NEWTON_REYNOLDS_MIN = 1.0e3

#: Upper Reynolds bound of the Newton regime (drag crisis above) [-].
NEWTON_REYNOLDS_MAX = 2.0e5

#: Upper Reynolds bound stated for the Haider-Levenspiel correlation [2]_ [-].
HAIDER_LEVENSPIEL_REYNOLDS_MAX = 2.6e5


def _check_sphericity(sphericity: float, lower: float) -> None:
    if not (lower <= sphericity <= 1.0):
        raise ValueError(
            f"sphericity must be in [{lower}, 1], got {sphericity!r}"
        )


def drag_coefficient_pettyjohn(sphericity: float) -> float:
    r"""Newton-regime drag coefficient of an isometric particle, Pettyjohn and
    Christiansen [1]_.

    Source tag: [derived] -- [4]_ section 2 identifies this correlation as the
    one that reproduces the paper's 6.675 m/s ([3]_ Table 1, [paper]); the
    formula itself is quoted from [1]_.

    .. math::
        C_D = 5.31 - 4.88\,\psi

    Parameters
    ----------
    sphericity : float
        Sphericity of the particle (surface of the equal-volume sphere over
        the particle surface), [-]

    Returns
    -------
    Cd : float
        Drag coefficient, independent of the Reynolds number, [-]

    Notes
    -----
    Valid range: :math:`0.67 \le \psi \le 1` (the isometric particles of [1]_)
    and :math:`2\times10^3 < Re < 2\times10^5`. The Reynolds range is not an
    argument here; :func:`terminal_velocity_pettyjohn` checks it.

    Examples
    --------
    >>> round(drag_coefficient_pettyjohn(0.873), 5)
    1.04976
    """
    _check_sphericity(sphericity, PETTYJOHN_SPHERICITY_MIN)
    return 5.31 - 4.88 * sphericity


def drag_coefficient_haider_levenspiel(reynolds: float, sphericity: float) -> float:
    r"""Drag coefficient of a non-spherical particle, four-parameter
    correlation of Haider and Levenspiel [2]_.

    Source tag: [derived] -- offered as the alternative of [4]_ section 2
    ("about 7.13 m/s" for the paper's pellets); the formula is quoted from
    [2]_.

    .. math::
        C_D = \frac{24}{Re}\left(1 + A\,Re^{B}\right) + \frac{C}{1 + D/Re}

    .. math::
        A = \exp(2.3288 - 6.4581\psi + 2.4486\psi^2)

    .. math::
        B = 0.0964 + 0.5565\psi

    .. math::
        C = \exp(4.905 - 13.8944\psi + 18.4222\psi^2 - 10.2599\psi^3)

    .. math::
        D = \exp(1.4681 + 12.2584\psi - 20.7322\psi^2 + 15.8855\psi^3)

    Parameters
    ----------
    reynolds : float
        Particle Reynolds number :math:`\rho_a v d / \mu_a` on the
        equal-volume sphere diameter, [-]
    sphericity : float
        Sphericity of the particle, [-]

    Returns
    -------
    Cd : float
        Drag coefficient, [-]

    Notes
    -----
    Valid range: :math:`0 < Re < 2.6\times10^5` and :math:`0 < \psi \le 1`;
    the fit is best for near-isometric particles. At :math:`\psi = 1` the
    coefficients come close to the authors' sphere correlation
    (A = 0.186, B = 0.653, C = 0.437, D = 7185).

    Examples
    --------
    >>> round(drag_coefficient_haider_levenspiel(2200.0, 0.873), 4)
    0.9119
    """
    if not (0.0 < reynolds < HAIDER_LEVENSPIEL_REYNOLDS_MAX):
        raise ValueError(
            f"reynolds must be in (0, {HAIDER_LEVENSPIEL_REYNOLDS_MAX:g}), got {reynolds!r}"
        )
    if not (0.0 < sphericity <= 1.0):
        raise ValueError(f"sphericity must be in (0, 1], got {sphericity!r}")
    p = sphericity
    a = math.exp(2.3288 - 6.4581 * p + 2.4486 * p * p)
    b = 0.0964 + 0.5565 * p
    c = math.exp(4.905 - 13.8944 * p + 18.4222 * p * p - 10.2599 * p**3)
    d = math.exp(1.4681 + 12.2584 * p - 20.7322 * p * p + 15.8855 * p**3)
    return 24.0 / reynolds * (1.0 + a * reynolds**b) + c / (1.0 + d / reynolds)


def _check_common(
    diameter_m: float,
    particle_density_kgm3: float,
    air_density_kgm3: float,
    air_viscosity_pas: float,
    g: float,
) -> None:
    if not diameter_m > 0.0:
        raise ValueError(f"diameter_m must be > 0, got {diameter_m!r}")
    if not air_density_kgm3 > 0.0:
        raise ValueError(f"air_density_kgm3 must be > 0, got {air_density_kgm3!r}")
    if not air_viscosity_pas > 0.0:
        raise ValueError(f"air_viscosity_pas must be > 0, got {air_viscosity_pas!r}")
    if not g > 0.0:
        raise ValueError(f"g must be > 0, got {g!r}")
    if not particle_density_kgm3 > air_density_kgm3:
        raise ValueError(
            "particle_density_kgm3 must exceed air_density_kgm3 (the particle must "
            f"settle), got {particle_density_kgm3!r} <= {air_density_kgm3!r}"
        )


def terminal_velocity_pettyjohn(
    diameter_m: float,
    particle_density_kgm3: float,
    sphericity: float,
    air_density_kgm3: float = AIR_DENSITY,
    air_viscosity_pas: float = AIR_VISCOSITY,
    g: float = G,
) -> float:
    r"""Terminal velocity with the Newton-regime drag coefficient of
    Pettyjohn and Christiansen [1]_.

    Source tag: [derived] -- [4]_ section 2: reproduces the 6.675 m/s of
    [3]_ Table 1 ([paper]) within the spread of the air density
    (1.19-1.20 kg/m^3 gives 6.65-6.70 m/s).

    .. math::
        v_t = \sqrt{\frac{4 g d (\rho_p - \rho_a)}{3 \rho_a C_D}},
        \qquad C_D = 5.31 - 4.88\,\psi

    Parameters
    ----------
    diameter_m : float
        Equal-volume sphere diameter of the particle, [m]
    particle_density_kgm3 : float
        Particle (solid) density, [kg/m^3]
    sphericity : float
        Sphericity of the particle, :math:`0.67 \le \psi \le 1`, [-]
    air_density_kgm3 : float, optional
        Air density, [kg/m^3]
    air_viscosity_pas : float, optional
        Air dynamic viscosity, used only for the regime check, [Pa s]
    g : float, optional
        Gravitational acceleration, [m/s^2]

    Returns
    -------
    v_t : float
        Terminal velocity, [m/s]

    Raises
    ------
    ValueError
        If an argument is out of range, or if the Reynolds number at the
        result lies outside :math:`10^3 \le Re \le 2\times10^5` (the constant
        :math:`C_D` of Newton's regime does not hold there; use
        ``method="haider_levenspiel"``).

    Examples
    --------
    Polyethylene pellets of [3]_:

    >>> round(terminal_velocity_pettyjohn(4.65e-3, 919.2, 0.873), 3)
    6.658
    """
    _check_common(diameter_m, particle_density_kgm3, air_density_kgm3, air_viscosity_pas, g)
    cd = drag_coefficient_pettyjohn(sphericity)
    v = math.sqrt(
        4.0 * g * diameter_m * (particle_density_kgm3 - air_density_kgm3)
        / (3.0 * air_density_kgm3 * cd)
    )
    re = air_density_kgm3 * v * diameter_m / air_viscosity_pas
    if not (NEWTON_REYNOLDS_MIN <= re <= NEWTON_REYNOLDS_MAX):
        raise ValueError(
            f"Reynolds number {re:.4g} at the Newton-regime terminal velocity is outside "
            f"[{NEWTON_REYNOLDS_MIN:g}, {NEWTON_REYNOLDS_MAX:g}]: Pettyjohn's constant drag "
            "coefficient does not apply; use method='haider_levenspiel'"
        )
    return v


def terminal_velocity_haider_levenspiel(
    diameter_m: float,
    particle_density_kgm3: float,
    sphericity: float,
    air_density_kgm3: float = AIR_DENSITY,
    air_viscosity_pas: float = AIR_VISCOSITY,
    g: float = G,
) -> float:
    r"""Terminal velocity with the Haider-Levenspiel drag coefficient [2]_,
    solved from the force balance.

    Source tag: [derived] -- force balance on a settling particle; the drag
    coefficient is :func:`drag_coefficient_haider_levenspiel` ([4]_ section 2).

    .. math::
        \frac{\pi d^3}{6}(\rho_p - \rho_a) g
        = C_D(Re, \psi)\,\frac{\pi d^2}{8}\rho_a v_t^2,
        \qquad Re = \frac{\rho_a v_t d}{\mu_a}

    Parameters
    ----------
    diameter_m : float
        Equal-volume sphere diameter of the particle, [m]
    particle_density_kgm3 : float
        Particle (solid) density, [kg/m^3]
    sphericity : float
        Sphericity of the particle, :math:`0 < \psi \le 1`, [-]
    air_density_kgm3 : float, optional
        Air density, [kg/m^3]
    air_viscosity_pas : float, optional
        Air dynamic viscosity, [Pa s]
    g : float, optional
        Gravitational acceleration, [m/s^2]

    Returns
    -------
    v_t : float
        Terminal velocity, [m/s]

    Notes
    -----
    Solved with Brent's method. The Stokes velocity
    :math:`g d^2(\rho_p-\rho_a)/(18\mu_a)` brackets the root from above because
    the correlation's :math:`C_D` always exceeds :math:`24/Re`. A result above
    :math:`Re = 2.6\times10^5` raises :class:`ValueError`.

    Examples
    --------
    Polyethylene pellets of [3]_ (about 7.13 m/s per [4]_):

    >>> round(terminal_velocity_haider_levenspiel(4.65e-3, 919.2, 0.873), 2)
    7.14
    """
    _check_common(diameter_m, particle_density_kgm3, air_density_kgm3, air_viscosity_pas, g)
    if not (0.0 < sphericity <= 1.0):
        raise ValueError(f"sphericity must be in (0, 1], got {sphericity!r}")
    weight_term = 4.0 * diameter_m * (particle_density_kgm3 - air_density_kgm3) * g / 3.0
    re_per_v = air_density_kgm3 * diameter_m / air_viscosity_pas
    v_stokes = g * diameter_m**2 * (particle_density_kgm3 - air_density_kgm3) / (18.0 * air_viscosity_pas)
    v_max = min(v_stokes, 0.999 * HAIDER_LEVENSPIEL_REYNOLDS_MAX / re_per_v)

    def imbalance(v: float) -> float:
        # Drag over weight minus one: negative below v_t, positive above.
        cd = drag_coefficient_haider_levenspiel(re_per_v * v, sphericity)
        return cd * air_density_kgm3 * v * v / weight_term - 1.0

    if imbalance(v_max) < 0.0:
        raise ValueError(
            "terminal velocity exceeds the Haider-Levenspiel range "
            f"Re < {HAIDER_LEVENSPIEL_REYNOLDS_MAX:g}"
        )
    return brentq(imbalance, v_max * 1e-12, v_max, xtol=1e-14, rtol=1e-13, maxiter=200)


#: Terminal-velocity methods by name, all with the signature of
#: :func:`terminal_velocity` minus ``method``.
TERMINAL_VELOCITY_METHODS: dict[str, Callable[..., float]] = {
    "pettyjohn": terminal_velocity_pettyjohn,
    "haider_levenspiel": terminal_velocity_haider_levenspiel,
}


def terminal_velocity(
    diameter_m: float,
    particle_density_kgm3: float,
    sphericity: float,
    method: str = "pettyjohn",
    air_density_kgm3: float = AIR_DENSITY,
    air_viscosity_pas: float = AIR_VISCOSITY,
    g: float = G,
) -> float:
    r"""Terminal velocity of a particle falling in still air.

    .. math::
        v_t = \sqrt{\frac{4 g d (\rho_p - \rho_a)}{3 \rho_a C_D}}

    with :math:`C_D` from Pettyjohn and Christiansen [1]_ (``"pettyjohn"``,
    Newton regime) or Haider and Levenspiel [2]_ (``"haider_levenspiel"``,
    solved iteratively). Source tag: [derived], [4]_ section 2.

    Parameters
    ----------
    diameter_m : float
        Equal-volume sphere diameter of the particle, [m]
    particle_density_kgm3 : float
        Particle (solid) density, [kg/m^3]
    sphericity : float
        Sphericity of the particle, [-]
    method : str, optional
        Key of :data:`TERMINAL_VELOCITY_METHODS`, [-]
    air_density_kgm3 : float, optional
        Air density, [kg/m^3]
    air_viscosity_pas : float, optional
        Air dynamic viscosity, [Pa s]
    g : float, optional
        Gravitational acceleration, [m/s^2]

    Returns
    -------
    v_t : float
        Terminal velocity, [m/s]

    Notes
    -----
    Valid ranges are those of the chosen method; see
    :func:`terminal_velocity_pettyjohn` and
    :func:`terminal_velocity_haider_levenspiel`.

    Examples
    --------
    >>> round(terminal_velocity(4.65e-3, 919.2, 0.873), 2)
    6.66
    >>> round(terminal_velocity(4.65e-3, 919.2, 0.873, method="haider_levenspiel"), 2)
    7.14
    """
    try:
        func = TERMINAL_VELOCITY_METHODS[method]
    except KeyError:
        raise ValueError(
            f"unknown terminal-velocity method {method!r}; expected one of "
            f"{sorted(TERMINAL_VELOCITY_METHODS)}"
        ) from None
    return func(
        diameter_m,
        particle_density_kgm3,
        sphericity,
        air_density_kgm3=air_density_kgm3,
        air_viscosity_pas=air_viscosity_pas,
        g=g,
    )
