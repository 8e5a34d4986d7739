"""chutecli.physics.roots.brentq against scipy.optimize.brentq: the same root, bit for bit.

The burden section and the terminal velocity left scipy for this port (scipy.optimize's import was
0.45 s of CPU on every ``chute dem run``, issue 11).  The port is meant to be the same algorithm in the
same floating-point order, so the comparison is exact equality, not a tolerance: any difference would
change the rendered decks, whose reference tests are byte-for-byte.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from chutecli.physics import burden as burden_mod
from chutecli.physics import terminal_velocity as tv_mod
from chutecli.physics.roots import brentq

FUNCTIONS = [
    (lambda x: x * x - 2.0, 0.0, 2.0),
    (lambda x: math.cos(x) - x, 0.0, 1.0),
    (lambda x: x**3 - 2.0 * x - 5.0, 2.0, 3.0),
    (lambda x: math.exp(x) - 10.0, -5.0, 5.0),
    (lambda x: math.tanh(50.0 * (x - 0.3)), -1.0, 1.0),  # steep: bisection steps
    (lambda x: (x - 1e-3) ** 5, -1.0, 1.0),  # flat root: many steps
    (lambda x: math.log(x) + x, 1e-9, 1.0),
    (lambda x: 1.0 / (x - 0.5) - 3.0, 0.6, 5.0),
]


@pytest.mark.parametrize("i", range(len(FUNCTIONS)))
@pytest.mark.parametrize("xtol, rtol", [(2e-12, 8.881784197001252e-16), (1e-6, 1e-10), (1e-14, 1e-13)])
def test_same_root_as_scipy(i, xtol, rtol):
    f, a, b = FUNCTIONS[i]
    assert brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=200) == scipy_brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=200)
    assert brentq(f, b, a, xtol=xtol, rtol=rtol, maxiter=200) == scipy_brentq(f, b, a, xtol=xtol, rtol=rtol, maxiter=200)


def test_same_root_on_random_cubics():
    rng = np.random.default_rng(11)
    n = 0
    for _ in range(500):
        c = rng.normal(size=4)
        f = lambda x, c=c: ((c[0] * x + c[1]) * x + c[2]) * x + c[3]  # noqa: E731
        a, b = sorted(rng.uniform(-3.0, 3.0, size=2))
        if f(a) * f(b) >= 0.0:
            continue
        n += 1
        assert brentq(f, a, b) == scipy_brentq(f, a, b)
    assert n > 100  # the bracket held often enough for the check to mean something


def test_same_burden_and_terminal_velocity_as_with_scipy(monkeypatch):
    """The two physics functions give the same floats with scipy's brentq put back in their place."""
    cases = [(0.0027, 0.3, 0.0, 20.0), (0.0005, 0.3, 0.0, 20.0), (0.01, 0.8, 35.0, 20.0), (0.05, 0.5, 20.0, 25.0)]
    ours = [burden_mod.burden_profile(a, w, trough_angle_deg=t, surcharge_angle_deg=s) for a, w, t, s in cases]
    v_ours = tv_mod.terminal_velocity_haider_levenspiel(4.65e-3, 919.2, 0.873)
    monkeypatch.setattr(burden_mod, "brentq", scipy_brentq)
    monkeypatch.setattr(tv_mod, "brentq", scipy_brentq)
    theirs = [burden_mod.burden_profile(a, w, trough_angle_deg=t, surcharge_angle_deg=s) for a, w, t, s in cases]
    assert ours == theirs
    assert any(p.overloaded for p in ours) and not all(p.overloaded for p in ours)  # both root-finds ran
    assert v_ours == tv_mod.terminal_velocity_haider_levenspiel(4.65e-3, 919.2, 0.873)


def test_bad_arguments():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="xtol"):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ValueError, match="rtol"):
        brentq(lambda x: x, -1.0, 1.0, rtol=1e-17)
    with pytest.raises(RuntimeError, match="converge"):
        brentq(lambda x: (x - 1e-3) ** 5, -1.0, 1.0, maxiter=3)
    assert brentq(lambda x: x, 0.0, 1.0) == 0.0  # a root at an end is returned as is
