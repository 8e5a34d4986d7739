"""The verdict of a diagnosis from its tests and the posterior probabilities.

Four kinds of verdict (:data:`VERDICT_KINDS`):

* an **effect name** - one effect explains the located mismatch: it passes the tests
  (likelihood ratio, BIC, held-out bins, off its search bounds), it is the most probable
  explanation a posteriori, and no rival that fits clearly better is left aside;
* ``none`` - no significant mismatch;
* ``ambiguous`` - a group of rivals the data cannot tell apart, named together with the
  measurement that would separate them.  This includes the case the issue warns of: the most
  probable effect fits *clearly worse* (chi-square higher by :data:`CLEARLY_WORSE_DCHI2` or
  more) than a rival that is merely less likely a priori - the prior may not overrule the
  data alone, so both are named;
* ``unexplained`` - a significant mismatch that no effect of the library explains (none
  passes the tests, or the null stays more probable than every effect): the baseline model
  itself, or physics outside the library, is the cause.

The plausibility flag (``in_range``: the fitted value inside the prior's central 95 %) is
reported and enters through the prior; it no longer vetoes an effect by itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

#: Every verdict is an effect name or one of these.
VERDICT_KINDS = ("none", "ambiguous", "unexplained")
#: A rival whose chi-square is lower by this much fits "clearly" better (a likelihood ratio
#: of e = 2.7, "positive" evidence in Kass & Raftery's 1995 scale, on a BIC difference of 2).
CLEARLY_WORSE_DCHI2 = 2.0
#: Posterior odds below which two accepted effects are not told apart (a Bayes factor under 3
#: is "not worth more than a bare mention", Kass & Raftery 1995).
POSTERIOR_ODDS_DISTINCT = 3.0


@dataclass
class Candidate:
    """What the verdict needs of one fitted effect."""

    effect: str
    chi2: float
    probability: float
    passes_tests: bool


@dataclass
class Verdict:
    verdict: str
    #: the groups of rivals (one group for ``ambiguous``)
    groups: list[list[str]] = field(default_factory=list)
    #: why, in words
    reason: str = ""


def decide(significant: bool, candidates: Sequence[Candidate], p_null: float) -> Verdict:
    """The verdict (see the module docstring)."""
    if not significant:
        return Verdict("none", reason="no significant mismatch")
    passing = [c for c in candidates if c.passes_tests]
    if not passing:
        return Verdict("unexplained", reason="no effect of the library passes the tests")
    top = max(passing, key=lambda c: c.probability)
    if top.probability <= p_null:
        return Verdict("unexplained", reason=f"the baseline without any effect stays more probable "
                                             f"({p_null:.2g} against {top.probability:.2g} for {top.effect})")
    better_fits = [c for c in passing if c is not top and c.chi2 <= top.chi2 - CLEARLY_WORSE_DCHI2]
    close_odds = [c for c in passing if c is not top and c not in better_fits
                  and c.probability * POSTERIOR_ODDS_DISTINCT > top.probability]
    group = [top, *sorted(better_fits + close_odds, key=lambda c: c.chi2)]
    if len(group) > 1:
        why = []
        if better_fits:
            why.append(f"{', '.join(c.effect for c in better_fits)} fit(s) clearly better than the most probable "
                       f"{top.effect} (chi-square lower by {CLEARLY_WORSE_DCHI2:g} or more)")
        if close_odds:
            why.append(f"posterior odds of {top.effect} against {', '.join(c.effect for c in close_odds)} "
                       f"below {POSTERIOR_ODDS_DISTINCT:g}")
        return Verdict("ambiguous", [[c.effect for c in group]], "; ".join(why))
    return Verdict(top.effect, reason=f"most probable ({top.probability:.2g}) and no rival fits clearly better")
