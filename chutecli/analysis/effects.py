"""The library of physics a baseline simulation may have left out.

Each entry of :data:`EFFECTS` is one effect with **one** parameter, written so that
the diagnosis, the synthetic-recording proof and the DEM confirmation all use the same
definition:

* ``null(case)`` - the parameter's value when the effect is absent, i.e. what the case
  file itself says (the baseline);
* ``physical_range(case)`` - the plausible range, set *before looking at any recording*:
  the central 95 % of the effect's prior (:mod:`chutecli.analysis.priors`, from the case's
  own bench measurements and their stated uncertainty).  A fitted value outside it is
  flagged and pays for its improbability in the posterior; it is not refused outright;
* ``search_range(case)`` - where the fit may look (wider than the physical range, so a
  fit that wants an implausible value shows it rather than sticking to a bound);
* ``surrogate(case, value)`` - the changes to the case for the analytic models
  (Roberts' chute flow, the discharge and free flight), as dotted key paths;
* ``dem(case, value)`` - the changes to the case for the DEM deck, or ``None`` where
  DEM has no switch for the effect (then ``dem_note`` says why);
* ``signature`` - where in the transfer the effect shows, in words.

The mapping from a parameter to the case keys is the only place where an effect is
defined; nothing else in the tool has an ``if effect == ...`` branch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

from chutecli.constants import G
from chutecli.spec.model import Case

Overrides = dict[str, object]


@dataclass(frozen=True)
class Effect:
    name: str
    parameter: str
    unit: str
    description: str
    signature: str
    null: Callable[[Case], float]
    physical_range: Callable[[Case], tuple[float, float]]
    search_range: Callable[[Case], tuple[float, float]]
    surrogate: Callable[[Case, float], Overrides]
    dem: Callable[[Case, float], Optional[Overrides]]
    #: What the physical range rests on (printed with the result).
    range_basis: str
    dem_note: str = ""
    #: Why the effect cannot act on this case (None: it can).
    inapplicable: Callable[[Case], Optional[str]] = lambda case: None
    #: The fitted parameter in the engineer's terms, e.g. "a terminal velocity of 6.4 m/s (bench: 6.675)".
    explain: Callable[[Case, float], str] = lambda case, x: f"{x:.4g}"

    #: The parameter as an engineer quotes it (air drag: the terminal velocity), and its name.
    display: Callable[[Case, float], float] = lambda case, x: x
    display_name: str = ""

    def meaning(self, case: Case, value: float) -> str:
        return self.explain(case, value)

    def shown(self, case: Case, value: float) -> float:
        """``value`` in the quoted quantity (NaN-safe)."""
        try:
            return float(self.display(case, value))
        except (ValueError, ZeroDivisionError):
            return math.inf

    def null_on_bound(self, case: Case) -> bool:
        """True when the null value is an end of the search range (the LRT then needs
        the chi-bar-squared correction)."""
        lo, hi = self.search_range(case)
        x0 = self.null(case)
        return math.isclose(x0, lo, abs_tol=1e-12) or math.isclose(x0, hi, abs_tol=1e-12)


def _prior_range(name: str) -> Callable[[Case], tuple[float, float]]:
    """The central 95 % of the effect's prior (the prior lives in chutecli.analysis.priors)."""
    def plausible(case: Case) -> tuple[float, float]:
        from chutecli.analysis.priors import PRIORS

        return PRIORS[name](case).interval95
    return plausible


def chute_liners(case: Case) -> list[str]:
    """The liners of the hood and the spoon (the surfaces the stream rides)."""
    names = [arc.liner for arc in (case.hood, case.spoon) if arc is not None]
    return sorted(set(names))


def bench_terminal_velocity(case: Case) -> float:
    from chutecli.predict.trajectory import material_terminal_velocity

    return material_terminal_velocity(case)


# --- air drag: parameter the terminal velocity v_t [m/s]; internally the drag
# strength x = 1/v_t^2 relative to the bench particle's, so "no drag" is x = 0.

def _drag_value(case: Case, strength: float) -> float:
    return bench_terminal_velocity(case) / math.sqrt(strength)


def _drag_surrogate(case: Case, strength: float) -> Overrides:
    if strength <= 0:
        return {"chute_flow.air_drag": False}
    return {"chute_flow.air_drag": True, "material.terminal_velocity_mps": _drag_value(case, strength)}


def _drag_dem(case: Case, strength: float) -> Overrides:
    if strength <= 0:
        return {"dem.air_drag": False}
    return {"dem.air_drag": True, "material.terminal_velocity_mps": _drag_value(case, strength)}


# --- wall friction: a factor on the bench coefficient of every chute liner.

def _wall_overrides(case: Case, factor: float) -> Overrides:
    return {f"liners.{n}.wall_friction": min(case.liner(n).wall_friction * factor, 1.5) for n in chute_liners(case)}


# --- rolling: restraint r (share of particles that slide); a rolling share 1 - r
# loses no speed to the liner, so every chute liner's friction scales with r / r_0.

def _restraint_null(case: Case) -> float:
    return case.material.restraint


def _rolling_surrogate(case: Case, restraint: float) -> Overrides:
    r0 = max(case.material.restraint, 1e-6)
    return _wall_overrides(case, restraint / r0)


# --- belt slip: the stream leaves the pulley at s x belt speed.

def _slip_surrogate(case: Case, factor: float) -> Overrides:
    return {"feed_conveyor.belt_speed_mps": case.feed_conveyor.belt_speed_mps * factor}


# --- cohesion: adhesive stress sigma_a [Pa] between burden and belt / liner.

def _burden_weight_pa(case: Case) -> float:
    """Weight per area of the burden on the feed belt, rho_b g h [Pa]."""
    from chutecli.predict.trajectory import burden

    return case.material.bulk_density_kgm3 * G * burden(case).height_m


def sjkr_energy_density(case: Case, adhesive_stress_pa: float) -> float:
    r"""Cohesion energy density k [J/m^3] of LIGGGHTS' SJKR model for an adhesive stress.

    SJKR pulls a contact together with :math:`F = kA`, A the contact area.  A particle
    resting on a liner under its own weight (Hertz overlap
    :math:`\delta = (9F^2/(16RE^{*2}))^{1/3}`, :math:`A = \pi R\delta`) on an area
    :math:`d^2` of liner gives :math:`\sigma_a = kA/d^2` [reconstructed: the tool's own
    mapping; the real contact area on a hood is larger where the stream presses, so
    the DEM's equivalent adhesion is if anything larger than this].
    """
    if adhesive_stress_pa <= 0:
        return 0.0
    m = case.material
    d = case.dem.particle_diameter_m or m.mean_diameter_m
    r = d / 2
    e_star = m.youngs_modulus_pa / (2 * (1 - m.poisson_ratio**2))  # sphere on a wall of the same E, nu
    weight = m.particle_density_kgm3 * math.pi * d**3 / 6 * G
    overlap = (9 * weight**2 / (16 * r * e_star**2)) ** (1 / 3)
    area = math.pi * r * overlap
    return adhesive_stress_pa * d**2 / area


def _cohesion_dem(case: Case, sigma: float) -> Overrides:
    return {"dem.cohesion_energy_density_jm3": sjkr_energy_density(case, sigma)}


# --- stream depth: Roberts' K_v (the depth-dependent internal shear of eq. 1).

def _wall_inapplicable(case: Case) -> Optional[str]:
    liners = chute_liners(case)
    if not liners:
        return "the case has no hood or spoon"
    if all(case.liner(n).wall_friction == 0 for n in liners):
        return "the chute liners' bench wall friction is 0, and a factor on it cannot act"
    return None


def _kv_inapplicable(case: Case) -> Optional[str]:
    if case.chute_flow.equivalent_friction is not None:
        return "the case fixes chute_flow.equivalent_friction, so K_v has no effect"
    return None


def _kv_dem(case: Case, k_v: float) -> Overrides:
    # DEM resolves the stream's depth itself: there is no K_v to switch.  A deeper
    # stream than the case says is made by feeding more than the case says; in
    # Roberts' eq. 1 that is the same as K_v scaled by the feed ratio.
    k0 = max(case.chute_flow.k_v, 1e-6)
    return {"feed_conveyor.feed_rate_tph": case.feed_conveyor.feed_rate_tph * k_v / k0}


def _explain_drag(case: Case, strength: float) -> str:
    vt = bench_terminal_velocity(case)
    if strength <= 0:
        return f"no drag (bench terminal velocity {vt:.3f} m/s)"
    return f"a terminal velocity of {_drag_value(case, strength):.2f} m/s (bench: {vt:.3f})"


def _explain_wall(case: Case, factor: float) -> str:
    parts = [f"{n} {case.liner(n).wall_friction * factor:.3f} against a bench {case.liner(n).wall_friction:.3f}"
             for n in chute_liners(case)]
    return "wall friction " + ", ".join(parts)


def _explain_rolling(case: Case, r: float) -> str:
    return f"a restraint of {r:.2f} (case: {case.material.restraint:.2f})"


def _explain_slip(case: Case, s: float) -> str:
    return f"the stream leaving at {s:.3f} of belt speed ({s * case.feed_conveyor.belt_speed_mps:.2f} m/s)"


def _explain_cohesion(case: Case, sigma: float) -> str:
    return f"an adhesive stress of {sigma:.1f} Pa (case: {case.material.adhesive_stress_pa:g})"


def _explain_kv(case: Case, k: float) -> str:
    return f"K_v = {k:.2f} (case: {case.chute_flow.k_v:g})"


EFFECTS: dict[str, Effect] = {
    "air_drag": Effect(
        name="air_drag",
        parameter="drag_strength",
        unit="-",
        description="quadratic air drag on the particles, F = m g v^2 / v_t^2; "
                    "strength 1 is the bench terminal velocity, 0 no drag",
        signature="slows the free stream (lower throw) and every chute in proportion to v^2",
        null=lambda case: 0.0,
        physical_range=_prior_range("air_drag"),
        search_range=lambda case: (0.0, 8.0),
        surrogate=_drag_surrogate,
        dem=_drag_dem,
        range_basis="prior: terminal velocity lognormal about the bench (sphericity) value, log-sd 0.3 "
                    "(95 %: 0.55x-1.8x): particles shielded in a stream fall faster, irregular ones slower",
        explain=_explain_drag,
        display=lambda case, x: _drag_value(case, x) if x > 0 else math.inf,
        display_name="terminal velocity [m/s]",
    ),
    "wall_friction": Effect(
        name="wall_friction",
        parameter="wall_friction_factor",
        unit="-",
        description="the chute liners' friction coefficient times a factor (1: the bench value)",
        signature="changes the speed on hood and spoon in proportion to the wall pressure; "
                  "no effect on the free stream",
        null=lambda case: 1.0,
        physical_range=_prior_range("wall_friction"),
        search_range=lambda case: (0.2, 3.0),
        surrogate=_wall_overrides,
        dem=_wall_overrides,
        range_basis="prior: friction angle normal about the bench wall test, sd 2.5 deg (95 %: +-4.9 deg)",
        inapplicable=_wall_inapplicable,
        explain=_explain_wall,
    ),
    "rolling_resistance": Effect(
        name="rolling_resistance",
        parameter="restraint",
        unit="-",
        description="share of particles that slide (the paper's restraint); the rolling rest "
                    "loses no speed to the liner",
        signature="like a lower (or higher) wall friction on every liner at once; "
                  "no effect on the free stream",
        null=_restraint_null,
        physical_range=_prior_range("rolling_resistance"),
        search_range=lambda case: (0.0, 1.0),
        surrogate=_rolling_surrogate,
        dem=lambda case, r: {"material.restraint": r},
        range_basis="prior: Beta about the case's restraint, a + b = 8 (the paper's calibrations: 63-88 %)",
        inapplicable=lambda case: None if chute_liners(case) else "the case has no hood or spoon",
        explain=_explain_rolling,
    ),
    "belt_slip": Effect(
        name="belt_slip",
        parameter="slip_factor",
        unit="-",
        description="the stream leaves the pulley at this share of belt speed",
        signature="a shorter, lower throw and a slower, earlier impact; downstream "
                  "surfaces see it only through their entry",
        null=lambda case: 1.0,
        physical_range=_prior_range("belt_slip"),
        search_range=lambda case: (0.5, 1.0),
        surrogate=_slip_surrogate,
        dem=lambda case, s: {"dem.belt_slip_factor": s},
        range_basis="prior: slip half-normal, sd 5 % (95 %: up to 10 % slip at discharge)",
        explain=_explain_slip,
    ),
    "cohesion": Effect(
        name="cohesion",
        parameter="adhesive_stress_pa",
        unit="Pa",
        description="adhesive stress between burden and belt / liner",
        signature="later release from the pulley (low speeds) and a steady retardation on "
                  "the liners, stronger where the stream is thin",
        null=lambda case: case.material.adhesive_stress_pa,
        physical_range=_prior_range("cohesion"),
        search_range=lambda case: (case.material.adhesive_stress_pa, 0.95 * _burden_weight_pa(case)),
        surrogate=lambda case, s: {"material.adhesive_stress_pa": s},
        dem=_cohesion_dem,
        range_basis="prior: half-normal above the case's value, sd a quarter of the burden's weight per area "
                    "(95 %: about half of it, beyond which a free-flowing solid would not leave the belt at low speed)",
        dem_note="SJKR cohesion energy density from the adhesive stress by the tool's own "
                 "contact-area mapping (sjkr_energy_density) [reconstructed]",
        explain=_explain_cohesion,
    ),
    "stream_depth": Effect(
        name="stream_depth",
        parameter="k_v",
        unit="-",
        description="Roberts' K_v: internal shear of a deep stream (eq. 1)",
        signature="more friction where the stream is deep: grows with feed rate and "
                  "as the stream slows",
        null=lambda case: case.chute_flow.k_v,
        physical_range=_prior_range("stream_depth"),
        search_range=lambda case: (0.0, 2.0),
        surrogate=lambda case, k: {"chute_flow.k_v": k},
        dem=_kv_dem,
        range_basis="prior: normal about 0.5, sd 0.2 (Roberts' 0.4-0.6, the paper)",
        dem_note="DEM resolves stream depth itself; its 'switch' is a feed rate scaled by K_v / K_v(case)",
        inapplicable=_kv_inapplicable,
        explain=_explain_kv,
    ),
}
