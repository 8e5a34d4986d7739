"""The report's liner and belt section: what a designer picks liners, wear plates and skirts with.

Per operating point, from the DEM run's ``summary.json`` (:mod:`chutecli.analysis.liners`,
:mod:`chutecli.analysis.belt_load`) and Roberts' analytic loads
(:meth:`chutecli.predict.transfer.TransferFlow.liner_loads`):

* the DEM liner maps (``liners.png`` of the run, embedded) and the peaks per liner with where
  they are;
* DEM against the analytic model for each chute: the impact pressure (momentum flux) and where,
  the impact force, the peak pressure along the arc;
* the receiving belt's load (centring, spread, landing, settling, spill);
* with a wear constant (``chute compare --wear-constant``), the wear life of a liner of the
  stated thickness at each peak, with the constant's source as given and what its uncertainty
  means for the life.  chute knows no measured constant for the paper's materials and prints
  no life without one.

Every value reaches the page through the report's autoescaping Jinja environment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from chutecli.physics.liner_loads import wear_depth_rate_mps, wear_life_s

#: Seconds in a year of continuous running (365 days x 24 h) [s].
YEAR_S = 365.0 * 24 * 3600
#: What chute says about the wear constant, whatever was given.
WEAR_CONSTANT_NOTE = (
    "The wear life is the liner thickness over k times the DEM's Finnie wear power (per unit k, at the peak facet, "
    "continuous running). It is exactly as uncertain as k: published erosion and abrasion constants for polymers span "
    "orders of magnitude between sources and test methods, so a k known to a factor of 10 gives a life known to a "
    "factor of 10. chute knows no measured k for polyethylene pellets on UHMWPE (the paper's Polystone); calibrate k "
    "from a worn liner's measured depth before trusting an absolute life. Finnie's is an erosion model: pure sliding "
    "adds no wear in it, so a liner worn mainly by sliding wears faster than this life says.")


@dataclass(frozen=True)
class WearBasis:
    """A liner wear constant as the user states it, and the liner thickness to wear through."""

    constant_m3_per_j: float
    thickness_m: float
    source: str


def _f(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def _at(entry: Optional[dict]) -> str:
    if not entry:
        return "–"
    theta = entry.get("theta_deg")
    where = f"θ = {theta:.1f}°" if theta is not None else f"x = {entry.get('x_m', math.nan):.3f} m"
    return f"{where}, y = {1000 * entry.get('y_m', math.nan):+.0f} mm"


def _life(wear_power_wm2: Optional[float], wear: Optional[WearBasis]) -> str:
    if wear is None or wear_power_wm2 is None:
        return "–"
    life_s = float(wear_life_s(wear.thickness_m, wear_depth_rate_mps(wear_power_wm2, wear.constant_m3_per_j)))
    if not math.isfinite(life_s):
        return "no wear"
    return f"{life_s / YEAR_S:.3g} years" if life_s >= YEAR_S else f"{life_s / 3600:.3g} h"


def liner_rows(liners: dict, wear: Optional[WearBasis]) -> list[dict]:
    """One row per DEM liner mesh: peak normal pressure, shear and wear power and where, wear life."""
    rows = []
    for mesh, peaks in (liners.get("peaks") or {}).items():
        p, t, w = (peaks.get(k) or {} for k in ("normal_pressure_pa", "shear_stress_pa", "wear_power_wm2"))
        rows.append({"mesh": mesh, "pressure": _f(p.get("peak")), "pressure_at": _at(p),
                     "shear": _f(t.get("peak")), "wear": _f(w.get("peak")), "wear_at": _at(w),
                     "life": _life(w.get("peak"), wear), "samples": peaks.get("samples", "–")})
    return rows


def analytic_rows(flow_loads: dict, liners: Optional[dict]) -> list[dict]:
    """Per chute: Roberts' impact pressure and arc pressure beside the DEM's peak and impact force."""
    dem_peaks = (liners or {}).get("peaks") or {}
    dem_force = (liners or {}).get("impact_force_n") or {}
    rows = []
    for zone, a in flow_loads.items():
        d = (dem_peaks.get(zone) or {}).get("normal_pressure_pa") or {}
        f = dem_force.get(zone) or {}
        theta = a.get("impact_theta_deg")
        rows.append({
            "zone": zone,
            "impact": _f(a.get("impact_pressure_pa")), "impact_at": f"θ = {theta:.1f}°" if theta is not None else "–",
            "arc_peak": _f(a.get("peak_arc_pressure_pa")),
            "arc_at": f"θ = {a['peak_arc_theta_deg']:.1f}°" if a.get("peak_arc_theta_deg") is not None else "–",
            "dem_peak": _f(d.get("peak")), "dem_at": _at(d) if d else "–",
            "force": _f(a.get("impact_normal_force_n")), "dem_force": _f(f.get("force_n")),
            "dem_force_at": f"θ = {f['theta_deg']:.0f}°" if f.get("theta_deg") is not None else "–",
        })
    return rows


def contact_rows(contacts: Optional[dict]) -> list[dict]:
    """Per liner: impacts, peak impact rate and where, and the build-up shares of its area."""
    if not contacts:
        return []
    rows = []
    for mesh, c in (contacts.get("meshes") or {}).items():
        theta, y = c.get("peak_impact_theta_deg"), c.get("peak_impact_y_m")
        where = "–" if theta is None else f"θ = {theta:.1f}°" + ("" if y is None else f", y = {1000 * y:+.0f} mm")
        over = c.get("area_share_residence_over") or {}
        rows.append({"mesh": mesh, "impacts": c.get("impacts", "–"), "peak_rate": _f(c.get("peak_impact_rate_hz_m2")),
                     "peak_at": where,
                     "residence": ", ".join(f"> {k} s: {100 * v:.1f} %" for k, v in over.items()) or "–",
                     "slow": f"{100 * c.get('area_share_slow_layer', math.nan):.1f} %",
                     "touched": f"{100 * c.get('area_share_in_contact', math.nan):.1f} %"})
    return rows


def belt_rows(belt: dict) -> list[tuple[str, str]]:
    """The receiving belt's load, one (what, value) per line."""
    mm = lambda v: "–" if v is None else f"{1000 * v:.1f} mm"  # noqa: E731
    share = lambda v: "–" if v is None else f"{100 * v:.1f} %"  # noqa: E731
    rows = [
        ("centroid offset from the centre line (+ left of travel)",
         f"{mm(belt.get('centroid_offset_m'))} ± {mm(belt.get('centroid_offset_se_m'))} (standard error, "
         f"{belt.get('particles', '–')} particles)"),
        ("spread across the belt (standard deviation)", mm(belt.get("spread_m"))),
        ("landing (10 % of the load upstream), along the belt", "–" if belt.get("landing_s_m") is None
         else f"{belt['landing_s_m']:.3f} m"),
        ("distance to settle (within 5 % of belt speed)", "not settled on the modelled belt"
         if belt.get("settle_distance_m") is None else f"{belt['settle_distance_m']:.3f} m"),
        ("settled speed against belt speed", f"{_f(belt.get('settled_speed_mps'))} m/s against "
                                             f"{_f(belt.get('belt_speed_mps'))} m/s"),
        ("spill (a lower bound: particles seen off the belt or outside the skirts)", share(belt.get("spill_share"))),
    ]
    if belt.get("skirts"):
        rows += [("  of it beside the belt", share(belt.get("off_belt_share"))),
                 ("  of it on the belt outside the skirt boards", share(belt.get("outside_skirts_share")))]
    return rows


def liner_section(dem_summary: Optional[dict], dem_directory: Optional[Path], flow_loads: dict,
                  wear: Optional[WearBasis]) -> Optional[dict]:
    """What the template's liner section of one operating point shows; None when there is nothing."""
    liners = (dem_summary or {}).get("liners")
    belt = (dem_summary or {}).get("belt_load")
    not_computed = (dem_summary or {}).get("liner_maps")  # a run made with dem.liner_maps: false
    if not liners and not belt and not flow_loads and not not_computed:
        return None
    png = None
    if liners and dem_directory is not None and (Path(dem_directory) / "liners.png").is_file():
        png = (Path(dem_directory) / "liners.png").read_bytes()
    return {
        "liners": liner_rows(liners, wear) if liners else [],
        "not_computed": not_computed,
        "analytic": analytic_rows(flow_loads, liners),
        "contacts": contact_rows((liners or {}).get("contacts")),
        "contacts_window": None if not (liners or {}).get("contacts") else {
            "window": " – ".join(f"{t:.3f}" for t in liners["contacts"]["window_s"]),
            "samples": liners["contacts"]["samples"], "interval": f"{1000 * liners['contacts']['sample_interval_s']:.3g} ms",
            "slow": f"{liners['contacts']['slow_layer_mps']:g} m/s"},
        "belt": belt_rows(belt) if belt else [],
        "png": png,
        "wear": None if wear is None else {
            "constant": f"{wear.constant_m3_per_j:.3g} m³/J", "thickness": f"{1000 * wear.thickness_m:.3g} mm",
            "source": wear.source},
        "wear_note": WEAR_CONSTANT_NOTE,
        "force_check": {m: _f(c.get("max_difference_n")) for m, c in ((liners or {}).get("force_check") or {}).items()},
    }
