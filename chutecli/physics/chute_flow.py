"""Roberts' continuum model of thin-stream rapid flow through hoods, spoons and straight chutes.

Pure functions on SI floats / numpy arrays; no I/O.  Angles are degrees at the
public edges and radians inside.

Angle convention (the project's contract, after Roberts [1]_ as quoted in [2]_):
``theta`` is the angle between the radius drawn from the arc's centre of
curvature to the stream and the horizontal.

* Hood -- stream pressed on the concave underside.  A hood point is
  ``centre + R (cos theta, sin theta)``; flow runs towards decreasing theta
  (``theta = 0``: vertical flow at the exit).
* Spoon -- stream on the concave upper side.  A spoon point is
  ``centre + R (-cos theta, -sin theta)``; flow runs towards increasing theta
  (``theta = 90``: horizontal flow at the bottom).
* For both, the local unit flow direction in the (x, z) frame (x along the
  travel, z up) is ``(sin theta, -cos theta)``.

Every formula names its source and a confidence tag, as the methods notes [3]_
do: **[paper]** stated in [2]_; **[derived]** derived from first principles and
checked against an independent integration; **[reconstructed]** rebuilt from
public descriptions, Roberts' original text not seen -- not to be presented as
his exact procedure.

References
----------
.. [1] Roberts, A. W. (2003). "Chute Performance and Design for Rapid Flow
   Conditions". Chemical Engineering and Technology 26(2), 163-170.
   (Not seen; its equations are used as quoted in [2].)
.. [2] Hastie, D. B., Grima, A. P. and Wypych, P. W. (2008). "Validated computer
   simulation modelling for complete conveyor transfer design". Innovation in
   Bulk Materials Handling and Processing 2008, Sydney, ASBSH. Sections 5-6,
   equations (1)-(3), Table 2.
.. [3] chute methods notes, ``reference/methods.md`` section 3 (Roberts chute
   flow): check values, straight chute, converging section, impact rule,
   air-drag extension.
.. [4] Roberts, A. W. (1999). "Feeders and Transfers - Recent Developments".
   Bulkex 1999, Sydney, pp. 1.1-1.27 (converging chutes; not seen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from chutecli.constants import G

__all__ = [
    "THETA_MIN_DEG",
    "THETA_MAX_DEG",
    "STALL_SPEED_MPS",
    "ArcFlow",
    "StraightFlow",
    "arc_flow",
    "arc_point",
    "converging_width",
    "equivalent_friction",
    "flow_direction",
    "hood_velocity",
    "impact_speed",
    "spoon_velocity",
    "straight_flow",
    "stream_depth",
]

#: Lowest arc angle accepted [deg].  Beyond -90 deg the stream would be flowing
#: back upstream; the single-stall argument in :func:`spoon_velocity` also
#: relies on the range.
THETA_MIN_DEG = -90.0
#: Highest arc angle accepted [deg].
THETA_MAX_DEG = 180.0

#: Speed at which the integrators declare the stream stalled [m/s].  With eq. (1)
#: mu_E grows like 1/v, so d(v^2)/dtheta is singular at v = 0; stopping 1 mm/s
#: short of it keeps the solver off the singularity while moving the stall
#: angle by far less than the integration tolerance.
STALL_SPEED_MPS = 1e-3

# Tight enough that the ODE reproduces the 6-decimal check values of [3].
_RTOL = 1e-10
_ATOL = 1e-12
# Default output spacing of the arc grid [deg].
_GRID_STEP_DEG = 0.5

FloatOrArray = float | NDArray[np.float64]
WidthSpec = float | Callable[[float], float]


# ----------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------

def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return value


def _non_negative(name: str, value: float) -> float:
    value = _finite(name, value)
    if value < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return value


def _angles(name: str, theta_deg: ArrayLike) -> NDArray[np.float64]:
    theta = np.asarray(theta_deg, dtype=float)
    if not np.all(np.isfinite(theta)):
        raise ValueError(f"{name} must be finite")
    if np.any(theta < THETA_MIN_DEG) or np.any(theta > THETA_MAX_DEG):
        raise ValueError(
            f"{name} must lie in [{THETA_MIN_DEG}, {THETA_MAX_DEG}] deg, got {theta_deg!r}"
        )
    return theta


def _as_output(a: NDArray[np.float64]) -> FloatOrArray:
    return float(a) if a.ndim == 0 else a


# ----------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------

def flow_direction(theta_deg: ArrayLike) -> NDArray[np.float64]:
    r"""Unit flow direction of a stream on a hood or spoon at angle theta.

    .. math:: \hat t = (\sin\theta, -\cos\theta)

    Same vector for hoods and spoons under the project's convention (see the
    module docstring).  [derived: tangent of the arc parametrisations]

    Parameters
    ----------
    theta_deg : float or array_like
        Arc angle theta [deg], any finite value.

    Returns
    -------
    ndarray
        Unit vector(s) (t_x, t_z) [-], shape ``(..., 2)``.

    Examples
    --------
    >>> flow_direction(0.0).round(12).tolist()    # hood exit: straight down
    [0.0, -1.0]
    >>> flow_direction(90.0).round(12).tolist()   # spoon bottom: horizontal
    [1.0, -0.0]
    """
    th = np.radians(np.asarray(theta_deg, dtype=float))
    return np.stack([np.sin(th), -np.cos(th)], axis=-1)


def arc_point(
    kind: Literal["hood", "spoon"],
    centre_xz: tuple[float, float],
    radius_m: float,
    theta_deg: ArrayLike,
) -> NDArray[np.float64]:
    r"""Position of the hood or spoon surface at angle theta.

    Hood: :math:`c + R(\cos\theta, \sin\theta)`; spoon:
    :math:`c + R(-\cos\theta, -\sin\theta)`.  [the project's convention]

    Parameters
    ----------
    kind : {"hood", "spoon"}
        Which surface.
    centre_xz : tuple of float
        Centre of curvature (x, z) [m].
    radius_m : float
        Radius of curvature R [m], > 0.
    theta_deg : float or array_like
        Arc angle theta [deg].

    Returns
    -------
    ndarray
        Point(s) (x, z) [m], shape ``(..., 2)``.

    Raises
    ------
    ValueError
        Unknown ``kind`` or non-positive radius.

    Examples
    --------
    >>> arc_point("spoon", (0.0, 0.0), 2.0, 90.0).round(12).tolist()
    [-0.0, -2.0]
    """
    radius = _positive("radius_m", radius_m)
    sign = _kind_sign(kind)
    th = np.radians(np.asarray(theta_deg, dtype=float))
    cx, cz = (float(c) for c in centre_xz)
    # the spoon is the hood's circle reflected through its centre
    return np.stack([cx + sign * radius * np.cos(th), cz + sign * radius * np.sin(th)], axis=-1)


def _kind_sign(kind: str) -> float:
    if kind == "hood":
        return 1.0
    if kind == "spoon":
        return -1.0
    raise ValueError(f"kind must be 'hood' or 'spoon', got {kind!r}")


# ----------------------------------------------------------------------------
# continuity and equivalent friction
# ----------------------------------------------------------------------------

def stream_depth(
    mass_flow_kgs: FloatOrArray,
    bulk_density_kgm3: float,
    width_m: FloatOrArray,
    v_mps: FloatOrArray,
) -> FloatOrArray:
    r"""Depth of the stream from continuity.

    .. math:: H = \frac{Q_m}{\rho_b B v}

    For constant width this is :math:`H = v_0 H_0 / v`, the form inside eq. (1)
    of [2]_ [paper]; with a local width B it is the continuity statement the
    converging-section treatment of [3]_ uses [reconstructed].

    Parameters
    ----------
    mass_flow_kgs : float or array_like
        Mass flow rate Q_m [kg/s], >= 0 (1 t/h = 1/3.6 kg/s).
    bulk_density_kgm3 : float
        Bulk density of the flowing stream rho_b [kg/m^3], > 0.
    width_m : float or array_like
        Stream width B [m], > 0.
    v_mps : float or array_like
        Mean stream speed v [m/s], > 0.

    Returns
    -------
    float or ndarray
        Stream depth H [m].

    Raises
    ------
    ValueError
        Any argument outside its range.

    Examples
    --------
    5 t/h of the paper's polyethylene pellets (loose bulk density 514.5 kg/m^3,
    [2]_ Table 1) at 2.15 m/s in a 0.1 m wide stream:

    >>> round(stream_depth(5 / 3.6, 514.5, 0.1, 2.15), 5)
    0.01256
    """
    q = np.asarray(mass_flow_kgs, dtype=float)
    b = np.asarray(width_m, dtype=float)
    v = np.asarray(v_mps, dtype=float)
    rho = _positive("bulk_density_kgm3", bulk_density_kgm3)
    if not (np.all(np.isfinite(q)) and np.all(q >= 0.0)):
        raise ValueError("mass_flow_kgs must be finite and >= 0")
    if not (np.all(np.isfinite(b)) and np.all(b > 0.0)):
        raise ValueError("width_m must be finite and > 0")
    if not (np.all(np.isfinite(v)) and np.all(v > 0.0)):
        raise ValueError("v_mps must be finite and > 0")
    return _as_output(np.asarray(q / (rho * b * v)))


def equivalent_friction(
    wall_friction: float,
    k_v: float,
    depth_m: FloatOrArray,
    width_m: FloatOrArray,
) -> FloatOrArray:
    r"""Roberts' equivalent friction of a stream sliding on a chute.

    .. math:: \mu_E = \mu_w \left(1 + K_v \frac{H}{B}\right)

    Eq. (1) of [2]_ [paper] writes the depth as :math:`H = v_0 H_0 / v`
    (constant width); passing the local depth H from :func:`stream_depth` with
    the local width B lets a converging section enter [reconstructed, [3]_].
    The second term is the side-wall friction of a stream of depth H in a
    channel of width B, the pressure on the side walls being K_v times the
    pressure on the floor.

    Parameters
    ----------
    wall_friction : float
        Coefficient of wall friction mu_w [-], >= 0 (tan of the wall friction
        angle).
    k_v : float
        Pressure ratio K_v [-], >= 0; about 0.4-0.6 per [2]_.
    depth_m : float or array_like
        Stream depth H [m], >= 0.
    width_m : float or array_like
        Stream width B [m], > 0.

    Returns
    -------
    float or ndarray
        Equivalent friction mu_E [-].

    Raises
    ------
    ValueError
        Any argument outside its range.

    Examples
    --------
    [2]_ section 5.2: mu_w = 0.51 with K_v = 0.4 gives mu_E = 0.551.  H/B is not
    printed; H/B = 0.2 (back-calculated here) reproduces it:

    >>> round(equivalent_friction(0.51, 0.4, 0.02, 0.1), 3)
    0.551
    """
    mu_w = _non_negative("wall_friction", wall_friction)
    kv = _non_negative("k_v", k_v)
    h = np.asarray(depth_m, dtype=float)
    b = np.asarray(width_m, dtype=float)
    if not (np.all(np.isfinite(h)) and np.all(h >= 0.0)):
        raise ValueError("depth_m must be finite and >= 0")
    if not (np.all(np.isfinite(b)) and np.all(b > 0.0)):
        raise ValueError("width_m must be finite and > 0")
    return _as_output(np.asarray(mu_w * (1.0 + kv * h / b)))


def converging_width(
    theta_deg: ArrayLike,
    width_m: float,
    from_theta_deg: float,
    exit_width_m: float,
    theta_end_deg: float,
) -> FloatOrArray:
    r"""Width of a chute that tapers linearly in theta towards its exit.

    .. math::
        B(\theta) = B_0 + (B_e - B_0)\,
        \mathrm{clip}\!\left(\frac{\theta - \theta_c}{\theta_e - \theta_c}, 0, 1\right)

    [reconstructed] -- [3]_ takes a local width B(s) into mu_E; Roberts' own
    converging-chute analysis ([1]_, [4]_) is not seen and may add side-wall
    terms this does not.  Works for either flow sense: upstream of
    ``from_theta_deg`` the width is ``width_m``, past ``theta_end_deg`` it is
    ``exit_width_m``.  Pass ``lambda th: converging_width(th, ...)`` as the
    ``width_m`` of :func:`arc_flow`.

    Parameters
    ----------
    theta_deg : float or array_like
        Arc angle(s) theta [deg].
    width_m : float
        Width upstream of the taper B_0 [m], > 0.
    from_theta_deg : float
        Angle where the taper starts theta_c [deg].
    exit_width_m : float
        Width at the end of the taper B_e [m], > 0.
    theta_end_deg : float
        Angle where the taper ends theta_e [deg], != from_theta_deg.

    Returns
    -------
    float or ndarray
        Width B [m].

    Raises
    ------
    ValueError
        Non-positive widths or a zero-length taper.

    Examples
    --------
    A spoon narrowing from 0.30 m to 0.15 m between 60 and 90 deg:

    >>> round(converging_width(75.0, 0.30, 60.0, 0.15, 90.0), 6)
    0.225
    """
    b0 = _positive("width_m", width_m)
    be = _positive("exit_width_m", exit_width_m)
    th_c = _finite("from_theta_deg", from_theta_deg)
    th_e = _finite("theta_end_deg", theta_end_deg)
    if th_c == th_e:
        raise ValueError("from_theta_deg and theta_end_deg must differ")
    th = np.asarray(theta_deg, dtype=float)
    if not np.all(np.isfinite(th)):
        raise ValueError("theta_deg must be finite")
    frac = np.clip((th - th_c) / (th_e - th_c), 0.0, 1.0)
    return _as_output(np.asarray(b0 + (be - b0) * frac))


# ----------------------------------------------------------------------------
# closed forms, constant mu_E
# ----------------------------------------------------------------------------

def _validate_closed_form(theta_deg, theta0_deg, v0_mps, radius_m, mu_e, g):
    theta = _angles("theta_deg", theta_deg)
    theta0 = float(_angles("theta0_deg", theta0_deg))
    v0 = _non_negative("v0_mps", v0_mps)
    radius = _positive("radius_m", radius_m)
    mu = _non_negative("mu_e", mu_e)
    g = _positive("g", g)
    return theta, theta0, v0, radius, mu, g


def hood_velocity(
    theta_deg: ArrayLike,
    theta0_deg: float,
    v0_mps: float,
    radius_m: float,
    mu_e: float,
    g: float = G,
) -> FloatOrArray:
    r"""Stream speed around a hood of constant radius and constant mu_E.

    .. math::
        v = \sqrt{\frac{2gR}{4\mu_E^2+1}\left[(2\mu_E^2-1)\sin\theta
            + 3\mu_E\cos\theta\right] + K e^{2\mu_E\theta}}

    with K fixed by :math:`v(\theta_0) = v_0`.  Eq. (2) of [2]_, after
    Roberts [1]_ [paper].  It solves
    :math:`d(v^2)/d\theta - 2\mu_E v^2 = -2gR(\cos\theta + \mu_E\sin\theta)`
    [3]_.

    Parameters
    ----------
    theta_deg : float or array_like
        Angle(s) theta where the speed is wanted [deg], in [-90, 180] and
        downstream of the entry: theta <= theta0_deg.
    theta0_deg : float
        Entry angle theta_0 [deg], in [-90, 180].
    v0_mps : float
        Stream speed at entry v_0 [m/s], >= 0.
    radius_m : float
        Hood radius R [m], > 0.
    mu_e : float
        Equivalent friction mu_E [-], >= 0, held constant.
    g : float, optional
        Gravitational acceleration [m/s^2], > 0.

    Returns
    -------
    float or ndarray
        Stream speed v [m/s]; NaN where the radicand is <= 0.

    Raises
    ------
    ValueError
        Any argument outside its range, or theta upstream of theta0.

    Notes
    -----
    The formula assumes the stream stays pressed on the hood,
    :math:`v^2 \ge gR\sin\theta` [derived, radial force balance; [3]_]; it does
    not check this.  :func:`arc_flow` does, and stops where the stream leaves.

    Examples
    --------
    Check value of [3]_ (R 1.5 m, mu 0.3, v0 5 m/s, 60 -> 10 deg):

    >>> round(hood_velocity(10.0, 60.0, 5.0, 1.5, 0.3), 6)
    5.851745
    """
    theta, theta0, v0, radius, mu, g = _validate_closed_form(
        theta_deg, theta0_deg, v0_mps, radius_m, mu_e, g
    )
    if np.any(theta > theta0):
        raise ValueError("hood flow runs towards decreasing theta: need theta_deg <= theta0_deg")
    th, th0 = np.radians(theta), math.radians(theta0)

    def particular(t):
        return 2.0 * g * radius / (4.0 * mu**2 + 1.0) * (
            (2.0 * mu**2 - 1.0) * np.sin(t) + 3.0 * mu * np.cos(t)
        )

    # K e^{2 mu theta} written relative to theta0 so large mu*theta cannot overflow
    u = particular(th) + (v0**2 - particular(th0)) * np.exp(2.0 * mu * (th - th0))
    return _as_output(np.where(u > 0.0, np.sqrt(np.where(u > 0.0, u, 0.0)), np.nan))


def spoon_velocity(
    theta_deg: ArrayLike,
    theta0_deg: float,
    v0_mps: float,
    radius_m: float,
    mu_e: float,
    g: float = G,
) -> FloatOrArray:
    r"""Stream speed around a spoon of constant radius and constant mu_E.

    .. math::
        v = \sqrt{\frac{2gR}{4\mu_E^2+1}\left[(1-2\mu_E^2)\sin\theta
            + 3\mu_E\cos\theta\right] + K e^{-2\mu_E\theta}}

    with K fixed by :math:`v(\theta_0) = v_0`.  Eq. (3) of [2]_, after
    Roberts [1]_ [paper].  It solves
    :math:`d(v^2)/d\theta + 2\mu_E v^2 = 2gR(\cos\theta - \mu_E\sin\theta)`
    [3]_.

    Parameters
    ----------
    theta_deg : float or array_like
        Angle(s) theta where the speed is wanted [deg], in [-90, 180] and
        downstream of the entry: theta >= theta0_deg.
    theta0_deg : float
        Entry angle theta_0 [deg], in [-90, 180].
    v0_mps : float
        Stream speed at entry v_0 [m/s], >= 0.
    radius_m : float
        Spoon radius R [m], > 0.
    mu_e : float
        Equivalent friction mu_E [-], >= 0, held constant.
    g : float, optional
        Gravitational acceleration [m/s^2], > 0.

    Returns
    -------
    float or ndarray
        Stream speed v [m/s]; NaN where the radicand is <= 0: the stream has
        stalled there or upstream.

    Raises
    ------
    ValueError
        Any argument outside its range, or theta upstream of theta0.

    Notes
    -----
    Pointwise NaN is the same as "NaN from the first stall on": at v = 0 the
    ODE gives :math:`d(v^2)/d\theta = 2gR(\cos\theta - \mu_E\sin\theta)`, which
    is negative for every theta between atan(1/mu_E) and 180 deg, so once the
    radicand has fallen through zero it cannot rise through it again inside
    the valid range.

    Examples
    --------
    Check value of [3]_ (R 2 m, mu 0.5, v0 4 m/s, 10 -> 80 deg):

    >>> round(spoon_velocity(80.0, 10.0, 4.0, 2.0, 0.5), 6)
    3.231573
    """
    theta, theta0, v0, radius, mu, g = _validate_closed_form(
        theta_deg, theta0_deg, v0_mps, radius_m, mu_e, g
    )
    if np.any(theta < theta0):
        raise ValueError("spoon flow runs towards increasing theta: need theta_deg >= theta0_deg")
    th, th0 = np.radians(theta), math.radians(theta0)

    def particular(t):
        return 2.0 * g * radius / (4.0 * mu**2 + 1.0) * (
            (1.0 - 2.0 * mu**2) * np.sin(t) + 3.0 * mu * np.cos(t)
        )

    u = particular(th) + (v0**2 - particular(th0)) * np.exp(-2.0 * mu * (th - th0))
    return _as_output(np.where(u > 0.0, np.sqrt(np.where(u > 0.0, u, 0.0)), np.nan))


# ----------------------------------------------------------------------------
# ODE solutions, mu_E evaluated along the flow
# ----------------------------------------------------------------------------

Ended = Literal["exit", "left_surface", "stalled"]


@dataclass(frozen=True)
class ArcFlow:
    """Result of :func:`arc_flow`: the stream on one hood or spoon arc.

    Attributes
    ----------
    kind : {"hood", "spoon"}
        Which surface.
    radius_m : float
        Radius R [m].
    theta_in_deg, theta_out_deg : float
        Requested entry and end angles [deg].
    theta_deg : ndarray
        Output angles [deg] from entry to end, in flow order.
    v_mps : ndarray
        Stream speed [m/s] (STALL_SPEED_MPS at the last sample of a stall).
    depth_m : ndarray
        Stream depth H = Q_m / (rho_b B v) [m].
    mu_e : ndarray
        Equivalent friction used [-].
    width_m : ndarray
        Stream width B [m].
    normal_accel_mps2 : ndarray
        Wall reaction per unit mass N/m [m/s^2]; negative means the model
        would need the wall to pull (no contact).
    ended : {"exit", "left_surface", "stalled"}
        Why the flow ended: reached ``theta_out_deg``; lost contact with the
        surface (hood: v^2 < g R sin theta); speed fell to zero.
    end_theta_deg : float
        Angle where the flow ended [deg]; the stream leaves the arc there.
    end_speed_mps : float
        Stream speed there [m/s] (0.0 when stalled).
    exit_direction : tuple of float
        Unit flow direction (t_x, t_z) at the exit [-].
    exit_angle_deg : float
        Angle of that direction below the horizontal [deg] (negative: above).
    contact : bool
        True if the stream stayed pressed on the surface all the way to
        ``end_theta_deg``.
    contact_lost_theta_deg : float or None
        First angle where the contact condition failed [deg].
    stalled : bool
        True if the speed fell to zero.
    stall_theta_deg : float or None
        Angle of the stall [deg] (where v fell to STALL_SPEED_MPS).
    """

    kind: Literal["hood", "spoon"]
    radius_m: float
    theta_in_deg: float
    theta_out_deg: float
    theta_deg: NDArray[np.float64]
    v_mps: NDArray[np.float64]
    depth_m: NDArray[np.float64]
    mu_e: NDArray[np.float64]
    width_m: NDArray[np.float64]
    normal_accel_mps2: NDArray[np.float64]
    ended: Ended
    end_theta_deg: float
    end_speed_mps: float
    exit_direction: tuple[float, float]
    exit_angle_deg: float
    contact: bool
    contact_lost_theta_deg: float | None
    stalled: bool
    stall_theta_deg: float | None
    _u_of_theta_rad: Callable[[NDArray[np.float64]], NDArray[np.float64]] = field(
        repr=False, compare=False
    )

    def v_at(self, theta_deg: ArrayLike) -> FloatOrArray:
        """Stream speed [m/s] at angle(s) theta [deg] from the dense ODE output.

        NaN outside the part of the arc the stream covered.
        """
        return _as_output(_speed_on_path(self._u_of_theta_rad, np.asarray(theta_deg, float),
                                         self.theta_in_deg, self.end_theta_deg))


def _speed_on_path(u_of_theta_rad, theta_deg, theta_start, theta_end):
    lo, hi = min(theta_start, theta_end), max(theta_start, theta_end)
    reached = (theta_deg >= lo) & (theta_deg <= hi)
    v = np.full(theta_deg.shape, np.nan)
    if np.any(reached):
        u = np.atleast_1d(u_of_theta_rad(np.radians(theta_deg[reached])))
        v[reached] = np.sqrt(np.clip(u, 0.0, None))
    return v


def _stream_inputs(wall_friction, k_v, mass_flow_kgs, bulk_density_kgm3, g, terminal_velocity_mps):
    """The validated stream and surface inputs of the flow models: (mu_w, K_v, Q_m, rho_b, g,
    1/v_t^2, 0 without drag)."""
    mu_w = _non_negative("wall_friction", wall_friction)
    kv = _non_negative("k_v", k_v)
    q = _non_negative("mass_flow_kgs", mass_flow_kgs)
    rho = _positive("bulk_density_kgm3", bulk_density_kgm3)
    g = _positive("g", g)
    drag = 0.0
    if terminal_velocity_mps is not None:
        drag = 1.0 / _positive("terminal_velocity_mps", terminal_velocity_mps) ** 2
    return mu_w, kv, q, rho, g, drag


def _width_function(width_m: WidthSpec, name: str = "width_m") -> Callable[[float], float]:
    if callable(width_m):
        def width(x: float) -> float:
            b = float(width_m(x))
            if not (math.isfinite(b) and b > 0.0):
                raise ValueError(f"{name}({x!r}) must be finite and > 0, got {b!r}")
            return b
        return width
    b0 = _positive(name, width_m)
    return lambda x: b0


def _mu_function(wall_friction, k_v, mass_flow, rho, override):
    """mu_E(v, B): eq. (1) with H = Q_m/(rho_b B v), or the constant override."""
    if override is not None:
        mu_const = _non_negative("equivalent_friction", override)
        return lambda v, b: mu_const
    # mu_w K_v Q_m / rho_b is the only combination eq. (1) needs
    c = wall_friction * k_v * mass_flow / rho
    return lambda v, b: wall_friction + c / (b * b * v)


def arc_flow(
    kind: Literal["hood", "spoon"],
    radius_m: float,
    theta_in_deg: float,
    theta_out_deg: float,
    v_in_mps: float,
    wall_friction: float,
    k_v: float,
    mass_flow_kgs: float,
    bulk_density_kgm3: float,
    width_m: WidthSpec,
    *,
    equivalent_friction: float | None = None,
    terminal_velocity_mps: float | None = None,
    theta_eval_deg: ArrayLike | None = None,
    enforce_contact: bool = True,
    adhesive_stress_pa: float = 0.0,
    g: float = G,
) -> ArcFlow:
    r"""Stream flow around a hood or spoon arc, mu_E evaluated along the flow.

    Integrates, in :math:`u = v^2` against theta [rad] (scipy ``solve_ivp``,
    DOP853, rtol 1e-10, atol 1e-12 m^2/s^2, dense output):

    .. math::
        \text{hood:}\quad \frac{du}{d\theta} = 2\mu_E u
            - 2gR(\cos\theta + \mu_E\sin\theta) + 2gR\frac{u}{v_t^2}

        \text{spoon:}\quad \frac{du}{d\theta} = 2gR(\cos\theta - \mu_E\sin\theta)
            - 2\mu_E u - 2gR\frac{u}{v_t^2}

    with :math:`\mu_E = \mu_w(1 + K_v H/B)`, :math:`H = Q_m/(\rho_b B v)`
    (eq. (1) of [2]_ [paper]; local width [reconstructed], [3]_).  With constant
    mu_E and no drag these are the ODEs solved by eqs. (2)-(3) of [2]_ [paper];
    mu_E varying along the flow is [derived] ([3]_: "integrate the ODE").  The
    drag terms are the along-path deceleration :math:`g v^2/v_t^2` of a stream
    whose particles fall at terminal speed v_t [derived, [3]_; the extension
    suggested in [2]_ section 7.3].

    An adhesive stress :math:`\sigma_a` between stream and liner adds to the wall
    pressure: the extra wall shear :math:`\mu_w\sigma_a` on a stream of depth H
    retards it by :math:`a_c = \mu_w\sigma_a/(\rho_b H) = \mu_w\sigma_a B v/Q_m`
    (hood: :math:`+2Ra_c` in du/dθ, spoon: :math:`-2Ra_c`), and holds it on the
    surface while :math:`N/m + \sigma_a/(\rho_b H) \ge 0` [reconstructed: the
    Korzen-type adhesion of the discharge model carried onto the liner].

    The flow ends early, and the result says why, when

    * the wall reaction per unit mass :math:`N/m = u/R - g\sin\theta` (hood) or
      :math:`u/R + g\sin\theta` (spoon) falls below zero: the stream leaves the
      surface (hood: :math:`v^2 < gR\sin\theta`) [derived, radial force
      balance; [3]_]; or
    * the speed falls to :data:`STALL_SPEED_MPS`: the stream stalls.  The
      reported angle precedes the v = 0 point by about
      :math:`v_{stall}^2/|du/d\theta|` (~1e-7 rad for constant mu_E).

    Parameters
    ----------
    kind : {"hood", "spoon"}
        Which surface (see the module docstring for the angle convention).
    radius_m : float
        Arc radius R [m], > 0.
    theta_in_deg : float
        Entry angle [deg], in [-90, 180].
    theta_out_deg : float
        End angle of the arc [deg], in [-90, 180]; below theta_in_deg for a
        hood, above it for a spoon.
    v_in_mps : float
        Stream speed at entry [m/s], > STALL_SPEED_MPS.
    wall_friction : float
        Wall friction coefficient mu_w [-], >= 0.
    k_v : float
        Pressure ratio K_v [-], >= 0 (0.4-0.6 per [2]_).
    mass_flow_kgs : float
        Mass flow rate Q_m [kg/s], >= 0.
    bulk_density_kgm3 : float
        Bulk density of the stream rho_b [kg/m^3], > 0.
    width_m : float or callable
        Stream width B [m], > 0, or a function of theta [deg] returning it
        (e.g. :func:`converging_width`).
    equivalent_friction : float, optional
        Constant mu_E [-], >= 0.  When given, eq. (1) is not used (mu_w and K_v
        are then only validated); depth is still reported.
    terminal_velocity_mps : float, optional
        Terminal settling speed of the particles v_t [m/s], > 0; None: no drag.
    theta_eval_deg : array_like, optional
        Extra output angles [deg], in [-90, 180], merged into the default grid
        (the covered part of the arc every 0.5 deg, entry and end included);
        those the stream did not cover are left out, so every output sample is
        on the flow.  For values at exactly given angles, NaN where not
        covered, use :meth:`ArcFlow.v_at`.
    enforce_contact : bool, optional
        True (default): stop where the stream leaves the surface.  False: keep
        integrating the same equation through N < 0 (as the closed forms do,
        where the friction term then has the wrong sign) and only report the
        first loss of contact.
    adhesive_stress_pa : float, optional
        Adhesive stress between stream and liner sigma_a [Pa], >= 0 (0: a
        free-flowing solid); needs mass_flow_kgs > 0.
    g : float, optional
        Gravitational acceleration [m/s^2], > 0.

    Returns
    -------
    ArcFlow
        Profiles, exit state and end reason.

    Raises
    ------
    ValueError
        Any argument outside its range, or a flow sense against the
        convention.
    RuntimeError
        The integrator failed (not expected inside the valid ranges).

    Examples
    --------
    Check value of [3]_ with constant mu_E (closed form 6.767225):

    >>> r = arc_flow("hood", 3.0, 90.0, 0.0, 6.0, 0.0, 0.0, 1.0, 500.0, 0.5,
    ...              equivalent_friction=0.7)
    >>> r.ended, round(r.end_speed_mps, 6), r.exit_angle_deg
    ('exit', 6.767225, 90.0)
    """
    arc = _ArcSetting.validated(
        kind, radius_m, theta_in_deg, theta_out_deg, v_in_mps, wall_friction, k_v, mass_flow_kgs,
        bulk_density_kgm3, width_m, equivalent_friction, terminal_velocity_mps, adhesive_stress_pa, g,
    )
    theta_extra = np.empty(0)
    if theta_eval_deg is not None:
        theta_extra = np.atleast_1d(_angles("theta_eval_deg", theta_eval_deg)).ravel()
    run = _integrate_arc(arc, enforce_contact)
    theta = _output_angles(arc, run.end_theta_deg, theta_extra)
    v = _speed_on_path(run.u_of_theta_rad, theta, arc.theta_in_deg, run.end_theta_deg)
    b = np.array([arc.width(t) for t in theta])
    v_safe = np.maximum(v, STALL_SPEED_MPS)
    direction = flow_direction(run.end_theta_deg)
    tx, tz = float(direction[0]), float(direction[1])
    return ArcFlow(
        kind=kind,
        radius_m=arc.radius_m,
        theta_in_deg=arc.theta_in_deg,
        theta_out_deg=arc.theta_out_deg,
        theta_deg=theta,
        v_mps=v,
        depth_m=arc.mass_flow_kgs / (arc.bulk_density_kgm3 * b * v_safe),
        mu_e=np.array([arc.mu_of(vv, bb) for vv, bb in zip(v_safe, b)]),
        width_m=b,
        normal_accel_mps2=v**2 / arc.radius_m - arc.sign * arc.g * np.sin(np.radians(theta)),
        ended=run.ended,
        end_theta_deg=run.end_theta_deg,
        end_speed_mps=_end_speed(arc, run),
        exit_direction=(tx, tz),
        exit_angle_deg=math.degrees(math.atan2(-tz, tx)),
        contact=run.contact_lost_theta_deg is None,
        contact_lost_theta_deg=run.contact_lost_theta_deg,
        stalled=run.ended == "stalled",
        stall_theta_deg=run.stall_theta_deg,
        _u_of_theta_rad=run.u_of_theta_rad,
    )


#: The integrator of :func:`arc_flow` and :func:`straight_flow`: an explicit Runge-Kutta
#: method of order 8 with dense output, accurate at the tight tolerances above.
_ODE_METHOD = "DOP853"
#: Fewest output samples of a flow, entry and end, even when they coincide.
_MIN_SAMPLES = 2


@dataclass(frozen=True)
class _ArcSetting:
    """The validated inputs of :func:`arc_flow` and the equations they define."""

    kind: str
    sign: float  # +1 hood, -1 spoon
    radius_m: float
    theta_in_deg: float
    theta_out_deg: float
    v_in_mps: float
    wall_friction: float
    mass_flow_kgs: float
    bulk_density_kgm3: float
    g: float
    drag_per_u: float  # 1 / v_t^2 [s^2/m^2]; 0 without drag
    adhesive_stress_pa: float
    width: Callable[[float], float]
    mu_of: Callable[[float, float], float]

    @classmethod
    def validated(cls, kind, radius_m, theta_in_deg, theta_out_deg, v_in_mps, wall_friction, k_v, mass_flow_kgs,
                  bulk_density_kgm3, width_m, equivalent_friction, terminal_velocity_mps, adhesive_stress_pa,
                  g) -> "_ArcSetting":
        sign = _kind_sign(kind)
        radius = _positive("radius_m", radius_m)
        th_in = float(_angles("theta_in_deg", theta_in_deg))
        th_out = float(_angles("theta_out_deg", theta_out_deg))
        if kind == "hood" and not th_out < th_in:
            raise ValueError("hood flow runs towards decreasing theta: need theta_out_deg < theta_in_deg")
        if kind == "spoon" and not th_out > th_in:
            raise ValueError("spoon flow runs towards increasing theta: need theta_out_deg > theta_in_deg")
        v_in = _positive("v_in_mps", v_in_mps)
        if v_in <= STALL_SPEED_MPS:
            raise ValueError(f"v_in_mps must exceed STALL_SPEED_MPS = {STALL_SPEED_MPS} m/s")
        mu_w, kv, q, rho, g, drag = _stream_inputs(wall_friction, k_v, mass_flow_kgs, bulk_density_kgm3, g,
                                                   terminal_velocity_mps)
        sigma_a = _non_negative("adhesive_stress_pa", adhesive_stress_pa)
        if sigma_a > 0.0 and q <= 0.0:
            raise ValueError("adhesive_stress_pa > 0 needs mass_flow_kgs > 0 (the stream depth)")
        return cls(kind, sign, radius, th_in, th_out, v_in, mu_w, q, rho, g, drag, sigma_a,
                   _width_function(width_m), _mu_function(mu_w, kv, q, rho, equivalent_friction))

    def adhesion_per_v(self, b: float) -> float:
        """Adhesive pull per unit mass over speed, sigma_a / (rho_b H v) = sigma_a B / Q_m [1/s]."""
        return self.adhesive_stress_pa * b / self.mass_flow_kgs if self.adhesive_stress_pa > 0.0 else 0.0

    def normal(self, theta: float, u: float) -> float:
        """Wall reaction per unit mass [m/s^2]: centripetal need minus gravity's outward pull,
        plus the adhesive pull that holds the stream on the liner."""
        v = math.sqrt(max(u, STALL_SPEED_MPS**2))
        return u / self.radius_m - self.sign * self.g * math.sin(theta) + self.adhesion_per_v(self.width(math.degrees(theta))) * v

    def du_dtheta(self, theta: float, y: NDArray[np.float64]) -> list[float]:
        """The hood or spoon equation in u = v^2 against theta [rad] (see :func:`arc_flow`)."""
        u = y[0]
        v = math.sqrt(max(u, STALL_SPEED_MPS**2))  # the stall event ends the run before u < u_stall
        b = self.width(math.degrees(theta))
        mu = self.mu_of(v, b)
        s, c = math.sin(theta), math.cos(theta)
        gR = self.g * self.radius_m
        retard = 2.0 * self.radius_m * self.wall_friction * self.adhesion_per_v(b) * v
        if self.sign > 0.0:
            du = 2.0 * mu * u - 2.0 * gR * (c + mu * s) + 2.0 * gR * self.drag_per_u * u + retard
        else:
            du = 2.0 * gR * (c - mu * s) - 2.0 * mu * u - 2.0 * gR * self.drag_per_u * u - retard
        return [du]


@dataclass(frozen=True)
class _ArcRun:
    """How the integration of one arc ended."""

    u_of_theta_rad: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    end_theta_deg: float
    ended: Ended
    contact_lost_theta_deg: float | None
    stall_theta_deg: float | None


def _integrate_arc(arc: _ArcSetting, enforce_contact: bool) -> _ArcRun:
    """Integrate from the entry until the arc's end, a loss of contact (if enforced) or a stall."""
    u_stall = STALL_SPEED_MPS**2

    def contact_event(theta, y):
        return arc.normal(theta, y[0])

    contact_event.terminal = enforce_contact
    contact_event.direction = -1.0

    def stall_event(theta, y):
        return y[0] - u_stall

    stall_event.terminal = True
    stall_event.direction = -1.0

    t_in, t_out = math.radians(arc.theta_in_deg), math.radians(arc.theta_out_deg)
    u_in = arc.v_in_mps * arc.v_in_mps
    no_contact_at_entry = arc.normal(t_in, u_in) < 0.0
    if no_contact_at_entry and enforce_contact:
        # the stream never presses on the surface: nothing to integrate
        return _ArcRun(lambda t: np.full(np.shape(t), u_in), arc.theta_in_deg, "left_surface", arc.theta_in_deg, None)

    from scipy.integrate import solve_ivp  # here, not at import: the DEM deck needs only the arc geometry

    sol = solve_ivp(arc.du_dtheta, (t_in, t_out), [u_in], method=_ODE_METHOD, rtol=_RTOL, atol=_ATOL,
                    dense_output=True, events=[contact_event, stall_event])
    if sol.status < 0:
        raise RuntimeError(f"arc_flow integration failed: {sol.message}")
    contact_events, stall_events = sol.t_events
    contact_lost = None
    if no_contact_at_entry:
        contact_lost = arc.theta_in_deg
    elif contact_events.size:
        contact_lost = math.degrees(contact_events[0])
    stall_theta = math.degrees(stall_events[0]) if stall_events.size else None
    if stall_theta is not None:
        end, ended = stall_theta, "stalled"
    elif enforce_contact and contact_lost is not None:
        end, ended = contact_lost, "left_surface"
    else:
        end, ended = arc.theta_out_deg, "exit"
    return _ArcRun(lambda t: sol.sol(t)[0], end, ended, contact_lost, stall_theta)


def _output_angles(arc: _ArcSetting, end_theta_deg: float, theta_extra: NDArray[np.float64]) -> NDArray[np.float64]:
    """The covered part of the arc every :data:`_GRID_STEP_DEG`, entry and end included, with the
    extra angles that fall on it; in flow order."""
    th_in = arc.theta_in_deg
    n = max(_MIN_SAMPLES, 1 + math.ceil(abs(end_theta_deg - th_in) / _GRID_STEP_DEG))
    lo, hi = min(th_in, end_theta_deg), max(th_in, end_theta_deg)
    covered = theta_extra[(theta_extra >= lo) & (theta_extra <= hi)]
    theta = np.unique(np.r_[np.linspace(th_in, end_theta_deg, n), covered])
    return theta[::-1] if arc.sign > 0.0 else theta  # flow order: decreasing theta on a hood


def _end_speed(arc: _ArcSetting, run: _ArcRun) -> float:
    """Stream speed where the flow ended [m/s]: 0 at a stall, the entry speed if it never touched."""
    if run.ended == "stalled":
        return 0.0
    if run.ended == "left_surface" and run.end_theta_deg == arc.theta_in_deg:
        return arc.v_in_mps
    return float(np.sqrt(max(float(run.u_of_theta_rad(math.radians(run.end_theta_deg))), 0.0)))


@dataclass(frozen=True)
class StraightFlow:
    """Result of :func:`straight_flow`: the stream on a straight chute.

    Attributes
    ----------
    length_m : float
        Chute length L [m].
    slope_deg : float
        Slope alpha below the horizontal [deg].
    s_m : ndarray
        Distance along the chute [m], from 0 to ``end_s_m``.
    v_mps : ndarray
        Stream speed [m/s].
    depth_m : ndarray
        Stream depth [m].
    mu_e : ndarray
        Equivalent friction used [-].
    width_m : ndarray
        Stream width [m].
    ended : {"exit", "stalled"}
        Why the flow ended.
    end_s_m : float
        Where the flow ended [m].
    end_speed_mps : float
        Speed there [m/s] (0.0 when stalled).
    exit_direction : tuple of float
        Unit flow direction (cos alpha, -sin alpha) [-].
    exit_angle_deg : float
        Angle below the horizontal [deg] (= slope).
    stalled : bool
        True if the speed fell to zero.
    stall_s_m : float or None
        Where it stalled [m].
    closed_form : bool
        True if the closed form was used (constant mu_E, no drag).
    """

    length_m: float
    slope_deg: float
    s_m: NDArray[np.float64]
    v_mps: NDArray[np.float64]
    depth_m: NDArray[np.float64]
    mu_e: NDArray[np.float64]
    width_m: NDArray[np.float64]
    ended: Literal["exit", "stalled"]
    end_s_m: float
    end_speed_mps: float
    exit_direction: tuple[float, float]
    exit_angle_deg: float
    stalled: bool
    stall_s_m: float | None
    closed_form: bool


def straight_flow(
    length_m: float,
    slope_deg: float,
    v_in_mps: float,
    wall_friction: float,
    k_v: float,
    mass_flow_kgs: float,
    bulk_density_kgm3: float,
    width_m: WidthSpec,
    *,
    equivalent_friction: float | None = None,
    terminal_velocity_mps: float | None = None,
    n: int = 101,
    g: float = G,
) -> StraightFlow:
    r"""Stream flow down a straight chute.

    With constant mu_E and no drag, the closed form

    .. math:: v^2 = v_0^2 + 2gL(\sin\alpha - \mu_E\cos\alpha)

    [derived, [3]_]; otherwise the ODE in arc length s, integrated like
    :func:`arc_flow`:

    .. math::
        \frac{d(v^2)}{ds} = 2g(\sin\alpha - \mu_E\cos\alpha) - 2g\frac{v^2}{v_t^2}

    with mu_E from eq. (1) of [2]_ and H = Q_m/(rho_b B v) [paper; local width
    reconstructed, [3]_], drag term [derived, [3]_].  The flow stops early if
    the speed falls to zero (the ODE path stops at :data:`STALL_SPEED_MPS`,
    about :math:`v_{stall}^2/|d(v^2)/ds|` ahead of v = 0).

    Parameters
    ----------
    length_m : float
        Chute length L [m], > 0.
    slope_deg : float
        Slope alpha below the horizontal [deg], in [-90, 90] (negative: the
        stream runs uphill).
    v_in_mps : float
        Entry speed [m/s], >= 0 for the closed form, > STALL_SPEED_MPS for the
        ODE.
    wall_friction : float
        Wall friction coefficient mu_w [-], >= 0.
    k_v : float
        Pressure ratio K_v [-], >= 0.
    mass_flow_kgs : float
        Mass flow rate Q_m [kg/s], >= 0.
    bulk_density_kgm3 : float
        Bulk density rho_b [kg/m^3], > 0.
    width_m : float or callable
        Stream width B [m], > 0, or a function of s [m] returning it.
    equivalent_friction : float, optional
        Constant mu_E [-], >= 0; eq. (1) is then not used.
    terminal_velocity_mps : float, optional
        Terminal settling speed v_t [m/s], > 0; None: no drag.
    n : int, optional
        Number of output points, >= 2.
    g : float, optional
        Gravitational acceleration [m/s^2], > 0.

    Returns
    -------
    StraightFlow
        Profiles, exit state and end reason.

    Raises
    ------
    ValueError
        Any argument outside its range.
    RuntimeError
        The integrator failed.

    Examples
    --------
    A 2 m chute at 45 deg, mu_E 0.5, entry 3 m/s:
    v = sqrt(9 + 2*9.81*2*(0.70711 - 0.35355)) = 4.7826 m/s.

    >>> r = straight_flow(2.0, 45.0, 3.0, 0.0, 0.0, 1.0, 500.0, 0.5,
    ...                   equivalent_friction=0.5)
    >>> round(r.end_speed_mps, 4), r.closed_form
    (4.7826, True)
    """
    length = _positive("length_m", length_m)
    alpha_deg = _finite("slope_deg", slope_deg)
    if not -90.0 <= alpha_deg <= 90.0:
        raise ValueError(f"slope_deg must lie in [-90, 90], got {alpha_deg!r}")
    v_in = _non_negative("v_in_mps", v_in_mps)
    mu_w, kv, q, rho, g, drag = _stream_inputs(wall_friction, k_v, mass_flow_kgs, bulk_density_kgm3, g,
                                               terminal_velocity_mps)
    if int(n) != n or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    n = int(n)
    width = _width_function(width_m)
    mu_of = _mu_function(mu_w, kv, q, rho, equivalent_friction)
    alpha = math.radians(alpha_deg)
    sa, ca = math.sin(alpha), math.cos(alpha)
    closed = equivalent_friction is not None and terminal_velocity_mps is None
    if closed:
        s, v, stalled = _straight_closed_form(length, v_in, 2.0 * g * (sa - float(equivalent_friction) * ca), n)
    else:
        if v_in <= STALL_SPEED_MPS:
            raise ValueError(
                f"v_in_mps must exceed STALL_SPEED_MPS = {STALL_SPEED_MPS} m/s unless "
                "equivalent_friction is given without drag"
            )

        def du_ds(s_: float, y: NDArray[np.float64]) -> list[float]:
            u = y[0]
            mu_ = mu_of(math.sqrt(max(u, STALL_SPEED_MPS**2)), width(s_))
            return [2.0 * g * (sa - mu_ * ca) - 2.0 * g * drag * u]

        s, v, stalled = _straight_ode(length, v_in, du_ds, n)
    s_exit = float(s[-1])
    v_exit = 0.0 if stalled else float(v[-1])

    b = np.array([width(x) for x in s])
    v_safe = np.maximum(v, STALL_SPEED_MPS)
    depth = q / (rho * b * v_safe)
    mu_arr = np.array([mu_of(vv, bb) for vv, bb in zip(v_safe, b)])
    return StraightFlow(
        length_m=length,
        slope_deg=alpha_deg,
        s_m=s,
        v_mps=v,
        depth_m=depth,
        mu_e=mu_arr,
        width_m=b,
        ended="stalled" if stalled else "exit",
        end_s_m=s_exit,
        end_speed_mps=v_exit,
        exit_direction=(ca, -sa),
        exit_angle_deg=alpha_deg,
        stalled=stalled,
        stall_s_m=s_exit if stalled else None,
        closed_form=closed,
    )


def _straight_closed_form(length: float, v_in: float, accel: float, n: int):
    """(s, v, stalled) of v^2 = v_0^2 + accel s, accel = d(v^2)/ds constant, up to the end or the stall."""
    stall_s = -v_in**2 / accel if accel < 0.0 else math.inf
    s = np.linspace(0.0, min(length, stall_s), n)
    return s, np.sqrt(np.clip(v_in**2 + accel * s, 0.0, None)), stall_s <= length


def _straight_ode(length: float, v_in: float, du_ds, n: int):
    """(s, v, stalled) of the ODE in u = v^2 along the chute, stopped at :data:`STALL_SPEED_MPS`."""
    def stall_event(s_, y):
        return y[0] - STALL_SPEED_MPS**2

    stall_event.terminal = True
    stall_event.direction = -1.0
    from scipy.integrate import solve_ivp

    sol = solve_ivp(du_ds, (0.0, length), [v_in**2], method=_ODE_METHOD, rtol=_RTOL,
                    atol=_ATOL, dense_output=True, events=[stall_event])
    if sol.status < 0:
        raise RuntimeError(f"straight_flow integration failed: {sol.message}")
    stalled = sol.t_events[0].size > 0
    s = np.linspace(0.0, float(sol.t_events[0][0]) if stalled else length, n)
    return s, np.sqrt(np.clip(sol.sol(s)[0], 0.0, None)), stalled


# ----------------------------------------------------------------------------
# impact
# ----------------------------------------------------------------------------

def impact_speed(
    v_in_vec: tuple[float, float],
    surface_tangent: tuple[float, float],
    mu_e: float,
    loss_factor: float = 1.0,
) -> tuple[float, float]:
    r"""Stream speed along a surface just after the stream strikes it.

    .. math::
        v_{after} = \lambda\, v_{before}\,\max(0,\ \cos\theta_i - \mu_E\sin\theta_i)

    theta_i is the incidence between the incoming velocity and the surface's
    flow direction; lambda an optional extra loss factor.  [reconstructed --
    Roberts' exact impact rule is not seen; [3]_]  The normal component of the
    incoming momentum is taken as lost and its impulse as the normal load on
    which friction acts, which is what the form expresses.

    Parameters
    ----------
    v_in_vec : tuple of float
        Incoming velocity (v_x, v_z) [m/s], not zero.
    surface_tangent : tuple of float
        Direction of flow along the surface at the impact point (t_x, t_z)
        [-], any non-zero length (normalised here); e.g. :func:`flow_direction`.
    mu_e : float
        Equivalent friction during the impact mu_E [-], >= 0.
    loss_factor : float, optional
        Extra multiplicative loss lambda [-], in [0, 1].

    Returns
    -------
    speed_after : float
        Speed along the surface after impact [m/s], >= 0.
    incidence_deg : float
        Incidence theta_i [deg], in [0, 180].

    Raises
    ------
    ValueError
        Zero vectors or coefficients outside their range.

    Examples
    --------
    A vertical 4 m/s stream onto a spoon at theta = 30 deg, where the spoon
    runs 60 deg below the horizontal (incidence 30 deg), mu_E 0.5:
    4 (cos 30 - 0.5 sin 30) = 2.4641 m/s.

    >>> sp, inc = impact_speed((0.0, -4.0), tuple(flow_direction(30.0)), 0.5)
    >>> round(sp, 4), round(inc, 6)
    (2.4641, 30.0)
    """
    vx, vz = (_finite("v_in_vec", c) for c in v_in_vec)
    tx, tz = (_finite("surface_tangent", c) for c in surface_tangent)
    mu = _non_negative("mu_e", mu_e)
    lam = _non_negative("loss_factor", loss_factor)
    if lam > 1.0:
        raise ValueError(f"loss_factor must lie in [0, 1], got {lam!r}")
    speed = math.hypot(vx, vz)
    t_norm = math.hypot(tx, tz)
    if speed == 0.0:
        raise ValueError("v_in_vec must be non-zero: the incidence is undefined")
    if t_norm == 0.0:
        raise ValueError("surface_tangent must be non-zero")
    cos_i = (vx * tx + vz * tz) / (speed * t_norm)
    sin_i = abs(vx * tz - vz * tx) / (speed * t_norm)
    # atan2 of the two keeps full precision near 0 and 180 deg where acos does not
    incidence = math.degrees(math.atan2(sin_i, cos_i))
    after = lam * speed * max(0.0, cos_i - mu * sin_i)
    return after, incidence
