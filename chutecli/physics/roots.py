"""Brent's bracketing root-finder in plain Python, for the physics that runs on every command.

``scipy.optimize`` costs about 0.45 s of CPU to import (scipy 1.17 loads ``linalg``, ``sparse``,
``special`` and ``spatial`` with it).  The burden section and the terminal velocity need one
bracketed root each, on every deck ``chute dem run`` renders, so that import was a third of the
wrapper's own CPU against ``liggghts`` by hand (issue 11).  :func:`brentq` is the same algorithm as
``scipy.optimize.brentq`` (Brent 1973, chapter 4, in the form of scipy's ``Zeros/brentq.c`` by
Charles Harris): the same steps in the same floating-point order, so it returns the same root, bit
for bit, for the same function, bracket and tolerances.  ``tests/physics/test_roots.py`` checks that
against scipy on the burden's and the terminal velocity's own functions and on a set of others.

References
----------
.. [1] Brent, R. P. (1973). *Algorithms for Minimization without Derivatives*, chapter 4.
   Prentice-Hall.
"""

from __future__ import annotations

import math
from typing import Callable

__all__ = ["brentq"]

#: The smallest relative tolerance scipy accepts (4 machine epsilons); the same check here.
_MIN_RTOL = 4.0 * 2.220446049250313e-16


def brentq(
    f: Callable[[float], float],
    a: float,
    b: float,
    xtol: float = 2e-12,
    rtol: float = _MIN_RTOL,
    maxiter: int = 100,
) -> float:
    """Root of ``f`` in the bracket ``[a, b]`` by Brent's method.

    Parameters
    ----------
    f : callable
        Continuous function of one float with ``f(a)`` and ``f(b)`` of opposite signs, [any unit]
    a, b : float
        Ends of the bracket, [the unit of ``f``'s argument]
    xtol : float, optional
        Absolute tolerance on the root, > 0, [the unit of ``f``'s argument]
    rtol : float, optional
        Relative tolerance on the root, >= 4 machine epsilons, [-]
    maxiter : int, optional
        Most iterations, >= 0, [-]

    Returns
    -------
    x : float
        The root, within ``xtol + rtol * |x|`` (the convergence test of ``scipy.optimize.brentq``),
        [the unit of ``f``'s argument]

    Raises
    ------
    ValueError
        For a non-positive ``xtol``, an ``rtol`` below 4 machine epsilons, a negative ``maxiter``,
        or ``f(a)`` and ``f(b)`` of the same sign.
    RuntimeError
        If it has not converged in ``maxiter`` iterations.

    Examples
    --------
    >>> round(brentq(lambda x: x * x - 2.0, 0.0, 2.0), 12)
    1.414213562373
    """
    if not xtol > 0.0:
        raise ValueError(f"xtol must be > 0, got {xtol!r}")
    if not rtol >= _MIN_RTOL:
        raise ValueError(f"rtol must be >= {_MIN_RTOL!r}, got {rtol!r}")
    if maxiter < 0:
        raise ValueError(f"maxiter must be >= 0, got {maxiter!r}")
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre, fcur = float(f(xpre)), float(f(xcur))
    if fpre == 0.0:
        return xpre
    if fcur == 0.0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0.0 and fcur != 0.0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2.0
        sbis = (xblk - xcur) / 2.0
        if fcur == 0.0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate (inverse quadratic)
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2.0 * abs(stry) < min(abs(spre), 3.0 * abs(sbis) - delta):  # good short step
                spre, scur = scur, stry
            else:  # bisect
                spre = scur = sbis
        else:  # bisect
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0.0 else -delta
        fcur = float(f(xcur))
    raise RuntimeError(f"brentq did not converge in {maxiter} iterations (last x = {xcur!r})")
