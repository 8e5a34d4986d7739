"""The paper's restraint and the engine's rolling-friction coefficient, one in terms of the other.

chute models the paper's "% restrain" r as two populations of one size distribution
(:mod:`chutecli.dem.deck`): a share r carries a rolling-friction coefficient equal to
the pair's sliding friction μ on every contact it makes, the rest rolls freely.  A
contact between two particles drawn at random involves at least one restrained particle
with probability 1 - (1 - r)², so the contact-averaged rolling coefficient between
particles is

.. math:: \\bar\\mu_r(r) = \\mu \\left(1 - (1 - r)^2\\right) = \\mu\\, r (2 - r)

(0 at r = 0, μ at r = 1).  ``material.rolling_friction`` is that one coefficient applied
to every contact.  The mapping matches the mean torque capacity, not the dynamics: a
mixture of sliders and rollers is not a material of their mean, so a heap at restraint
r and one at μ_r(r) differ; ``benchmarks/calibration_recovery.py`` measures by how much.
Reconstructed (the paper defines restraint in words only, section 5.3).
"""

from __future__ import annotations

import math


def restraint_to_rolling_friction(restraint: float, particle_friction: float) -> float:
    """The contact-averaged rolling-friction coefficient of the two-population model [-].

    Parameters
    ----------
    restraint : share of restrained particles r [-], 0..1
    particle_friction : sliding friction μ between particles [-], ≥ 0

    Returns
    -------
    μ (1 - (1 - r)²) [-], in 0..μ

    >>> round(restraint_to_rolling_friction(0.5, 0.2), 6)
    0.15
    """
    if not 0.0 <= restraint <= 1.0:
        raise ValueError(f"restraint must lie in 0..1, got {restraint!r}")
    if not particle_friction >= 0.0:
        raise ValueError(f"particle_friction must be >= 0, got {particle_friction!r}")
    return particle_friction * (1.0 - (1.0 - restraint) ** 2)


def rolling_friction_to_restraint(rolling_friction: float, particle_friction: float) -> float:
    """The restraint whose contact-averaged rolling coefficient is ``rolling_friction`` [-].

    The inverse of :func:`restraint_to_rolling_friction`: r = 1 - √(1 - μ_r / μ), for
    0 ≤ μ_r ≤ μ (μ > 0); a μ_r above μ has no restraint equivalent (ValueError).

    >>> round(rolling_friction_to_restraint(0.15, 0.2), 6)
    0.5
    """
    if not particle_friction > 0.0:
        raise ValueError(f"particle_friction must be > 0, got {particle_friction!r}")
    share = rolling_friction / particle_friction
    if not 0.0 <= share <= 1.0 + 1e-12:
        raise ValueError(f"rolling_friction {rolling_friction!r} lies outside 0..{particle_friction:g} "
                         "(the sliding friction): no restraint gives it")
    return 1.0 - math.sqrt(max(0.0, 1.0 - share))
