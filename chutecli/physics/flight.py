r"""Free flight of the discharged streams, vectorised over many launches.

Two models, in the pulley frame of [1]_ (x along travel, z up):

* vacuum, closed form [derived]:
  :math:`x = x_0 + v_{x0} t,\ z = z_0 + v_{z0} t - g t^2/2`
  (CEMA's tangent-line construction draws the same curve [1]_);
* quadratic air drag (phase 3 of the Korzen-type model, [1]_ section 1):

  .. math::
      \ddot x = -k |v| \dot x, \qquad \ddot z = -g - k |v| \dot z,
      \qquad k = g / v_t^2

  integrated with a fixed-step classical Runge-Kutta (RK4) scheme on all
  launches at once, and sampled at the requested times by cubic Hermite
  interpolation between the steps. Source tag: the equations are [reconstructed] (Korzen
  [2]_ not seen; [1]_), the integration is [derived] and checked against
  ``scipy.integrate.solve_ivp`` and the check values of [1]_.

Arrays of launch states have shape ``(n_launch,)`` (scalars count as one
launch); paths have shape ``(n_launch, n_t)``.

References
----------
.. [1] Project methods notes, section 1 (``/work/shared/reference/methods.md``).
.. [2] Korzen, Z. "Mechanics of Belt Conveyor Discharge Process as Affected by
   Air Drag." Bulk Solids Handling 9, no. 3 (1989): 289-297 (not seen).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from chutecli.constants import G

__all__ = [
    "fly",
    "fly_states",
    "time_to_level",
    "fly_to_level",
    "cut_at_level",
    "drag_constant",
    "MAX_STEP_S",
    "DRAG_STEP_FRACTION",
]

#: Default largest RK4 step [s]; gravity alone is integrated exactly by RK4,
#: so the step only has to resolve the drag time scale (see below).
MAX_STEP_S = 0.01

#: Largest drag rate times step, :math:`k\,v_{max}\,h`, with
#: :math:`v_{max} = \max(|v_0|, v_t)` (the speed never exceeds it). The RK4
#: local error scales with :math:`(k v h)^5`; 0.03 keeps positions within
#: about 1e-8 m of the converged result over a few seconds of flight [-].
DRAG_STEP_FRACTION = 0.03

_MAX_STEPS = 200_000
_BISECTION_STEPS = 60


def _launch_arrays(x0, z0, vx0, vz0):
    arrays = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float)) for a in (x0, z0, vx0, vz0)))
    if arrays[0].ndim != 1:
        raise ValueError("launch states must be scalars or 1-D arrays")
    return [a.copy() for a in arrays]


def drag_constant(terminal_velocity_mps: ArrayLike | None, n_launch: int, g: float = G) -> np.ndarray:
    r"""Drag constant of the quadratic law per launch.

    .. math::
        k = g / v_t^2

    Source tag: [derived] (at :math:`|v| = v_t` falling, drag balances weight).

    Parameters
    ----------
    terminal_velocity_mps : None, float or array_like
        Terminal velocity per launch, > 0; ``None`` or ``inf`` means vacuum,
        [m/s]
    n_launch : int
        Number of launches to broadcast to, [-]
    g : float, optional
        Gravitational acceleration, [m/s^2]

    Returns
    -------
    k : ndarray of shape (n_launch,)
        Drag constant, [1/m]
    """
    if terminal_velocity_mps is None:
        return np.zeros(n_launch)
    vt = np.broadcast_to(np.atleast_1d(np.asarray(terminal_velocity_mps, dtype=float)), (n_launch,))
    if not np.all(vt > 0.0):
        raise ValueError("terminal_velocity_mps must be > 0 (inf for vacuum)")
    return g / (vt * vt)


def _step_cap(k, vx0, vz0, g, max_step_s):
    # Speed is bounded by max(|v0|, v_t) under quadratic drag, so this caps
    # k |v| h for the whole flight.
    v_max = np.maximum(np.hypot(vx0, vz0), np.sqrt(g / k))
    return min(max_step_s, DRAG_STEP_FRACTION / float(np.max(k * v_max)))


def _accel(vx, vz, k, g):
    s = np.sqrt(vx * vx + vz * vz)
    ks = k * s
    return -ks * vx, -g - ks * vz


def _rk4(x, z, vx, vz, h, k, g):
    ax1, az1 = _accel(vx, vz, k, g)
    vx2 = vx + 0.5 * h * ax1
    vz2 = vz + 0.5 * h * az1
    ax2, az2 = _accel(vx2, vz2, k, g)
    vx3 = vx + 0.5 * h * ax2
    vz3 = vz + 0.5 * h * az2
    ax3, az3 = _accel(vx3, vz3, k, g)
    vx4 = vx + h * ax3
    vz4 = vz + h * az3
    ax4, az4 = _accel(vx4, vz4, k, g)
    h6 = h / 6.0
    return (
        x + h6 * (vx + 2.0 * (vx2 + vx3) + vx4),
        z + h6 * (vz + 2.0 * (vz2 + vz3) + vz4),
        vx + h6 * (ax1 + 2.0 * (ax2 + ax3) + ax4),
        vz + h6 * (az1 + 2.0 * (az2 + az3) + az4),
    )


def _rk4_path_scalar(x: float, z: float, vx: float, vz: float, h: float, k: float, g: float, m: int) -> np.ndarray:
    """:func:`_rk4` stepped m times for one launch on scalars (no one-element arrays); states at the m + 1 steps."""
    out = np.empty((m + 1, 4))
    state = out[0] = (x, z, vx, vz)
    for i in range(1, m + 1):
        state = out[i] = _rk4(*state, h, k, g)
    return out


def fly_states(
    x0: ArrayLike, z0: ArrayLike, vx0: ArrayLike, vz0: ArrayLike, t: ArrayLike,
    terminal_velocity_mps: ArrayLike | None = None, g: float = G, max_step_s: float = MAX_STEP_S,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Positions and velocities of free flights at given times.

    Vacuum launches use the closed form; launches with a finite terminal
    velocity are integrated with RK4 (see the module notes).

    Parameters
    ----------
    x0, z0 : array_like
        Launch positions, shape ``(n_launch,)`` or scalars, [m]
    vx0, vz0 : array_like
        Launch velocities, [m/s]
    t : array_like
        Times since launch, shape ``(n_t,)`` shared by all launches or
        ``(n_launch, n_t)``; non-negative and non-decreasing along each row,
        [s]
    terminal_velocity_mps : None, float or array_like, optional
        Terminal velocity per launch; ``None``/``inf`` for vacuum, [m/s]
    g : float, optional
        Gravitational acceleration, [m/s^2]
    max_step_s : float, optional
        Largest RK4 step; the step is further limited by
        :data:`DRAG_STEP_FRACTION`, [s]

    Returns
    -------
    x, z, vx, vz : ndarray of shape (n_launch, n_t)
        Positions [m] and velocities [m/s]
    """
    x0, z0, vx0, vz0 = _launch_arrays(x0, z0, vx0, vz0)
    n = x0.shape[0]
    tt = np.asarray(t, dtype=float)
    if tt.ndim == 1:
        tt = np.broadcast_to(tt, (n, tt.shape[0]))
    elif tt.ndim != 2 or tt.shape[0] != n:
        raise ValueError(f"t must have shape (n_t,) or ({n}, n_t), got {tt.shape}")
    if tt.shape[1] == 0:
        raise ValueError("t must hold at least one time")
    if np.any(tt < 0.0) or np.any(np.diff(tt, axis=1) < 0.0) or not np.all(np.isfinite(tt)):
        raise ValueError("t must be finite, non-negative and non-decreasing along each launch")
    if not max_step_s > 0.0:
        raise ValueError(f"max_step_s must be > 0, got {max_step_s!r}")
    k = drag_constant(terminal_velocity_mps, n, g)

    x = x0[:, None] + vx0[:, None] * tt
    z = z0[:, None] + vz0[:, None] * tt - 0.5 * g * tt * tt
    vx = np.broadcast_to(vx0[:, None], tt.shape).copy()
    vz = vz0[:, None] - g * tt
    drag = k > 0.0
    if not np.any(drag):
        return x, z, vx, vz

    # Integrate only the launches with drag; vacuum rows keep the closed form.
    kd = k[drag]
    td = tt[drag]
    state = (x0[drag], z0[drag], vx0[drag], vz0[drag])
    h_cap = _step_cap(kd, state[2], state[3], g, max_step_s)
    # RK4 on its own uniform grid, then cubic Hermite interpolation to the requested
    # times (positions with the velocities as slopes, velocities with the
    # accelerations): densely sampled paths cost as many steps as the flight needs,
    # not one per sample, at an interpolation error O(h^4) far below RK4's own.
    t_end = float(td.max())
    m = max(1, int(np.ceil(t_end / h_cap - 1e-9)))
    if m > _MAX_STEPS:
        raise ValueError(f"flight of {t_end:g} s needs more than {_MAX_STEPS} steps")
    h = t_end / m if t_end > 0 else 0.0
    if td.shape[0] == 1:
        # one launch (the chute-flow model's usual call): plain floats, no array overhead
        g_states = _rk4_path_scalar(*(float(v[0]) for v in state), h, float(kd[0]), g, m)
        gx, gz, gvx, gvz = (g_states[:, i][None, :] for i in range(4))
    else:
        grid = [state]
        for _ in range(m):
            state = _rk4(*state, h, kd, g)
            grid.append(state)
        gx, gz, gvx, gvz = (np.stack([st[i] for st in grid], axis=1) for i in range(4))  # (rows, m + 1)
    gax, gaz = _accel(gvx, gvz, kd[:, None], g)
    out = [np.empty_like(td) for _ in range(4)]
    rows = np.arange(td.shape[0])[:, None]
    if h == 0.0:
        for o, a in zip(out, (gx, gz, gvx, gvz)):
            o[:] = a[:, :1]
    else:
        k_lo = np.clip(np.floor(td / h).astype(int), 0, m - 1)
        s_ = td / h - k_lo
        h00 = 2 * s_**3 - 3 * s_**2 + 1
        h10 = s_**3 - 2 * s_**2 + s_
        h01 = -2 * s_**3 + 3 * s_**2
        h11 = s_**3 - s_**2
        for o, val, slope in zip(out, (gx, gz, gvx, gvz), (gvx, gvz, gax, gaz)):
            o[:] = (h00 * val[rows, k_lo] + h10 * h * slope[rows, k_lo]
                    + h01 * val[rows, k_lo + 1] + h11 * h * slope[rows, k_lo + 1])
    x[drag], z[drag], vx[drag], vz[drag] = out
    return x, z, vx, vz


def fly(
    x0: ArrayLike, z0: ArrayLike, vx0: ArrayLike, vz0: ArrayLike, t: ArrayLike,
    terminal_velocity_mps: ArrayLike | None = None, g: float = G, max_step_s: float = MAX_STEP_S,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Paths of free flights at given times (vacuum or quadratic drag).

    .. math::
        \ddot x = -k |v| \dot x, \quad \ddot z = -g - k |v| \dot z,
        \quad k = g/v_t^2 \ (k = 0 \text{ in vacuum})

    Source tag: vacuum [derived]; drag equations [reconstructed] ([1]_,
    Korzen-type phase 3), RK4 integration [derived].

    Parameters
    ----------
    x0, z0 : array_like
        Launch positions, shape ``(n_launch,)`` or scalars, [m]
    vx0, vz0 : array_like
        Launch velocities, [m/s]
    t : array_like
        Times since launch, ``(n_t,)`` or ``(n_launch, n_t)``, [s]
    terminal_velocity_mps : None, float or array_like, optional
        Terminal velocity per launch, > 0; ``None``/``inf`` for vacuum, [m/s]
    g : float, optional
        Gravitational acceleration, [m/s^2]
    max_step_s : float, optional
        Largest RK4 step; the step is further limited by
        :data:`DRAG_STEP_FRACTION`, [s]

    Returns
    -------
    x, z : ndarray of shape (n_launch, n_t)
        Path coordinates, [m]

    Examples
    --------
    Check values of [1]_ (horizontal launch at 4 m/s, v_t = 6.675 m/s):

    >>> x, z = fly(0.0, 0.0, 4.0, 0.0, [0.3, 0.5], terminal_velocity_mps=6.675)
    >>> [round(float(v), 4) for v in (x[0, 0], z[0, 0], x[0, 1], z[0, 1])]
    [1.0595, -0.4064, 1.6248, -1.0643]
    """
    x, z, _, _ = fly_states(x0, z0, vx0, vz0, t, terminal_velocity_mps, g, max_step_s)
    return x, z


def time_to_level(
    x0: ArrayLike, z0: ArrayLike, vx0: ArrayLike, vz0: ArrayLike, z_end_m: ArrayLike,
    terminal_velocity_mps: ArrayLike | None = None, g: float = G, max_step_s: float = MAX_STEP_S,
) -> np.ndarray:
    r"""Time for each flight to descend to the level :math:`z_{end}`.

    Vacuum (closed form, [derived]):

    .. math::
        t_{end} = \frac{v_{z0} + \sqrt{v_{z0}^2 + 2 g (z_0 - z_{end})}}{g}

    With drag the flights are stepped with RK4 until every launch is below
    the level, then the crossing inside the last step is found by bisection
    on the length of a single RK4 step from its start ([derived]).

    Parameters
    ----------
    x0, z0 : array_like
        Launch positions, ``(n_launch,)`` or scalars, [m]
    vx0, vz0 : array_like
        Launch velocities, [m/s]
    z_end_m : float or array_like
        Level to reach, below every launch point, [m]
    terminal_velocity_mps : None, float or array_like, optional
        Terminal velocity per launch; ``None``/``inf`` for vacuum, [m/s]
    g : float, optional
        Gravitational acceleration, [m/s^2]
    max_step_s : float, optional
        Largest RK4 step (further limited by :data:`DRAG_STEP_FRACTION`), [s]

    Returns
    -------
    t_end : ndarray of shape (n_launch,)
        Time of the (single, descending) crossing, [s]
    """
    x0, z0, vx0, vz0 = _launch_arrays(x0, z0, vx0, vz0)
    n = x0.shape[0]
    z_end = np.broadcast_to(np.atleast_1d(np.asarray(z_end_m, dtype=float)), (n,))
    if not np.all(z_end < z0):
        raise ValueError("z_end_m must lie below every launch point")
    k = drag_constant(terminal_velocity_mps, n, g)
    t_end = (vz0 + np.sqrt(vz0 * vz0 + 2.0 * g * (z0 - z_end))) / g
    drag = k > 0.0
    if not np.any(drag):
        return t_end

    kd, ze = k[drag], z_end[drag]
    state = (x0[drag], z0[drag], vx0[drag], vz0[drag])
    m = kd.shape[0]
    done = np.zeros(m, dtype=bool)
    start = [np.empty(m) for _ in range(4)]
    t_start = np.empty(m)
    t = 0.0
    step = _step_cap(kd, state[2], state[3], g, max_step_s)
    h = np.full(m, step)
    for _ in range(_MAX_STEPS):
        new = _rk4(*state, h, kd, g)
        crossed = (new[1] <= ze) & ~done
        if np.any(crossed):
            for s_arr, s in zip(start, state):
                s_arr[crossed] = s[crossed]
            t_start[crossed] = t
            done |= crossed
            if done.all():
                break
        state = new
        t += step
    else:
        raise ValueError("a flight did not reach z_end_m within the step limit")

    # The crossing lies inside one step from `start`.
    lo = np.zeros(m)
    hi = np.full(m, step)
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        z_mid = _rk4(*start, mid, kd, g)[1]
        below = z_mid <= ze
        hi = np.where(below, mid, hi)
        lo = np.where(below, lo, mid)
    t_end = t_end.copy()
    t_end[drag] = t_start + 0.5 * (lo + hi)
    return t_end


def fly_to_level(
    x0: ArrayLike, z0: ArrayLike, vx0: ArrayLike, vz0: ArrayLike, z_end_m: ArrayLike,
    n_samples: int = 200, terminal_velocity_mps: ArrayLike | None = None,
    g: float = G, max_step_s: float = MAX_STEP_S,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Paths from launch down to a level, sampled uniformly in time.

    Source tag: [derived] (:func:`time_to_level` then :func:`fly_states`).

    Parameters
    ----------
    x0, z0 : array_like
        Launch positions, ``(n_launch,)`` or scalars, [m]
    vx0, vz0 : array_like
        Launch velocities, [m/s]
    z_end_m : float or array_like
        Level where each path ends, below every launch point, [m]
    n_samples : int, optional
        Samples per path, >= 2, [-]
    terminal_velocity_mps : None, float or array_like, optional
        Terminal velocity per launch; ``None``/``inf`` for vacuum, [m/s]
    g : float, optional
        Gravitational acceleration, [m/s^2]
    max_step_s : float, optional
        Largest RK4 step; the step is further limited by
        :data:`DRAG_STEP_FRACTION`, [s]

    Returns
    -------
    t, x, z, vx, vz : ndarray of shape (n_launch, n_samples)
        Times [s], positions [m] and velocities [m/s]; the last sample lies on
        the level.
    """
    if n_samples < 2:
        raise ValueError(f"n_samples must be >= 2, got {n_samples!r}")
    t_end = time_to_level(x0, z0, vx0, vz0, z_end_m, terminal_velocity_mps, g, max_step_s)
    t = t_end[:, None] * np.linspace(0.0, 1.0, n_samples)[None, :]
    x, z, vx, vz = fly_states(x0, z0, vx0, vz0, t, terminal_velocity_mps, g, max_step_s)
    return t, x, z, vx, vz


def cut_at_level(x: ArrayLike, z: ArrayLike, z_end_m: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    r"""Cut sampled paths where they first descend to a level.

    The first sample at or below the level is replaced by the linear
    interpolation of the crossing; later samples become NaN. Rows that start
    at or below the level become all NaN; rows that never reach it are
    returned unchanged. Source tag: [derived].

    Parameters
    ----------
    x, z : array_like of shape (n_launch, n_t)
        Sampled paths, [m]
    z_end_m : float or array_like of shape (n_launch,)
        Level, [m]

    Returns
    -------
    x_cut, z_cut : ndarray of shape (n_launch, n_t)
        Cut paths, [m]

    Examples
    --------
    >>> xc, zc = cut_at_level([[0.0, 1.0, 2.0]], [[0.0, -1.0, -2.0]], -0.5)
    >>> xc.tolist(), zc.tolist()
    ([[0.0, 0.5, nan]], [[0.0, -0.5, nan]])
    """
    xa = np.array(x, dtype=float, ndmin=2)
    za = np.array(z, dtype=float, ndmin=2)
    if xa.shape != za.shape or xa.ndim != 2:
        raise ValueError("x and z must share one 2-D shape (n_launch, n_t)")
    n, nt = za.shape
    ze = np.broadcast_to(np.atleast_1d(np.asarray(z_end_m, dtype=float)), (n,))
    below = za <= ze[:, None]
    reached = below.any(axis=1)
    first = np.where(reached, below.argmax(axis=1), nt)
    rows = np.arange(n)
    cut = first[:, None] < np.arange(nt)[None, :]
    xa[cut] = np.nan
    za[cut] = np.nan
    inner = reached & (first > 0)
    r, j = rows[inner], first[inner]
    w = (za[r, j - 1] - ze[r]) / (za[r, j - 1] - za[r, j])
    xa[r, j] = xa[r, j - 1] + w * (xa[r, j] - xa[r, j - 1])
    za[r, j] = ze[r]
    start_below = reached & (first == 0)
    xa[start_below] = np.nan
    za[start_below] = np.nan
    return xa, za
