"""The discharge-trajectory study of a case: every method, every stream.

Maps the case file onto :class:`~chutecli.physics.trajectory_methods.OperatingPoint`
(burden profile from the feed rate, radii, friction, adhesion, terminal velocity),
runs the registry's methods and collects their paths and launch summaries.  A method
that does not apply (Dunlop below 312 mm pulleys) is reported with its reason rather
than dropped silently.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Optional

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from chutecli.errors import CaseError
from chutecli.physics.burden import BurdenProfile, burden_profile
from chutecli.physics.discharge import release
from chutecli.physics.terminal_velocity import terminal_velocity
from chutecli.physics.trajectory_methods import (
    STREAMS,
    TRAJECTORY_METHODS,
    OperatingPoint,
    compute_trajectories,
    launch_summary,
)
from chutecli.spec.model import Case
from chutecli.tables import Envelope

#: Lowest level drawn when the case has no receiving belt [m below the pulley centre].
DEFAULT_DROP_M = 1.5

#: The discharge the chute-flow model starts from (its burden centroid's path): the
#: per-layer discharge test with each layer's own radius and speed.
CHUTE_FLOW_METHOD = "cema_6"


def burden(case: Case) -> BurdenProfile:
    """Cross-section of the burden on the feed belt from feed rate, bulk density and belt speed."""
    fc = case.feed_conveyor
    area = fc.mass_flow_kgs / (case.material.bulk_density_kgm3 * fc.belt_speed_mps)
    try:
        return _burden_profile(area, fc.belt_width_m, fc.trough_angle_deg, fc.surcharge_angle_deg, fc.centre_roll_fraction)
    except ValueError as exc:
        raise CaseError(case.source or "<case>", "feed_conveyor", str(exc)) from None


# The profile is a root-find over polygon areas and is asked for several times per
# prediction (width, launch, depth): the diagnosis makes hundreds of predictions.
_burden_profile = functools.lru_cache(maxsize=256)(burden_profile)


def material_terminal_velocity(case: Case) -> float:
    """The case's terminal velocity [m/s], or one computed from sphericity."""
    m = case.material
    if m.terminal_velocity_mps is not None:
        return m.terminal_velocity_mps
    env = case.environment
    try:
        return terminal_velocity(
            m.mean_diameter_m,
            m.particle_density_kgm3,
            m.sphericity,
            method=m.terminal_velocity_method,
            air_density_kgm3=env.air_density_kgm3,
            air_viscosity_pas=env.air_viscosity_pas,
        )
    except ValueError as exc:  # outside the correlation's range: the user can give the velocity
        raise CaseError(case.source or "<case>", "material.terminal_velocity_method",
                        f"{exc}; give material.terminal_velocity_mps instead") from None


def stream_width(case: Case) -> float:
    """Width B of the stream in Roberts' eq. 1 [m]: the case's, else the burden's on the belt."""
    if case.chute_flow.stream_width_m is not None:
        return case.chute_flow.stream_width_m
    return burden(case).width_m


def operating_point(case: Case) -> OperatingPoint:
    fc = case.feed_conveyor
    b = burden(case)
    tr = case.trajectory
    mu = case.liner(fc.liner).wall_friction
    return OperatingPoint(
        belt_speed_mps=fc.belt_speed_mps,
        pulley_radius_m=fc.pulley_diameter_m / 2,
        belt_thickness_m=fc.belt_thickness_m,
        inclination_deg=fc.inclination_deg,
        burden_height_m=b.height_m,
        centroid_height_m=b.centroid_height_m,
        belt_width_m=fc.belt_width_m,
        belt_friction=mu,
        friction_static=tr.belt_friction_static if tr.belt_friction_static is not None else mu,
        friction_kinetic=tr.belt_friction_kinetic if tr.belt_friction_kinetic is not None else mu,
        adhesive_stress_pa=case.material.adhesive_stress_pa,
        bulk_density_kgm3=case.material.bulk_density_kgm3,
        terminal_velocity_mps=material_terminal_velocity(case),
        golka_divergence_upper=tr.golka_divergence.upper,
        golka_divergence_lower=tr.golka_divergence.lower,
    )


def stream_launches(case: Case) -> dict[str, tuple[float, float, float, float]]:
    """Launch state (x0, z0, vx0, vz0) of the lower, centroid and upper streams.

    The per-layer discharge test of :data:`CHUTE_FLOW_METHOD` (each layer at its own
    radius with the rigid-rotation speed), plus the case's adhesive stress, which holds
    each layer on the belt like extra weight (``a = sigma_a / (rho_b g h)`` in
    :func:`chutecli.physics.discharge.release`) [reconstructed]; with no adhesion this
    is exactly ``cema_6``.
    """
    op = operating_point(case)
    fc = case.feed_conveyor
    b = burden(case)
    r_b = fc.belt_radius_m
    a = float(np.asarray(op.adhesion_ratio()).reshape(-1)[0])
    if a >= 1.0:
        raise CaseError(case.source or "<case>", "material.adhesive_stress_pa",
                        f"adhesion holds the burden on the belt (ratio {a:.2f} >= 1): it never leaves the pulley")
    out = {}
    for stream, r in zip(STREAMS, (r_b, r_b + b.centroid_height_m, r_b + b.height_m)):
        lo = release(r, fc.belt_speed_mps * r / r_b, fc.inclination_deg, adhesion_ratio=a)
        out[stream] = (float(lo.x0), float(lo.z0), float(lo.vx0), float(lo.vz0))
    return out


def stream_launch(case: Case, stream: str = "centroid") -> tuple[float, float, float, float]:
    """Launch position and velocity (x0, z0, vx0, vz0) of one stream for the chute-flow model."""
    return stream_launches(case)[stream]


#: The method whose drag-free streams size the DEM model's receiving belt when there is no
#: chute: CEMA 6th edition (rigid rotation of the burden's layers, the widest of the vacuum throws).
REACH_METHOD = "cema_6"


def free_stream_reach_m(case: Case) -> Optional[float]:
    """Farthest x [m] at which the drag-free lower, centroid or upper stream (:data:`REACH_METHOD`)
    falls to the receiving belt's surface; None without a receiving belt."""
    if case.receiving_conveyor is None:
        return None
    paths = compute_trajectories(REACH_METHOD, operating_point(case), case.receiving_conveyor.surface_z_m)
    return max(float(np.max(x)) for x, _ in paths.values())


def z_end(case: Case) -> float:
    if case.trajectory.z_end_m is not None:
        return case.trajectory.z_end_m
    if case.receiving_conveyor is not None:
        return case.receiving_conveyor.surface_z_m
    return -DEFAULT_DROP_M


@dataclass
class MethodResult:
    name: str
    label: str
    reference: str
    reconstructed: bool
    drag: bool
    applicable: bool
    reason: Optional[str] = None
    paths: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    launch: dict[str, dict] = field(default_factory=dict)


@dataclass
class TrajectoryStudy:
    case: Case
    burden: BurdenProfile
    terminal_velocity_mps: float
    z_end_m: float
    methods: dict[str, MethodResult]
    envelopes: list[Envelope] = field(default_factory=list)

    def table(self) -> "pd.DataFrame":
        import pandas as pd  # here: a DEM deck needs the burden, not pandas

        rows = []
        for res in self.methods.values():
            for stream, (x, z) in res.paths.items():
                rows.append(pd.DataFrame({"method": res.name, "stream": stream, "x_m": x, "z_m": z}))
        if not rows:
            return pd.DataFrame(columns=["method", "stream", "x_m", "z_m"])
        return pd.concat(rows, ignore_index=True)

    def summary(self) -> dict:
        b = self.burden
        fc = self.case.feed_conveyor
        out = {
            "case": self.case.name,
            "belt_speed_mps": fc.belt_speed_mps,
            "feed_rate_tph": fc.feed_rate_tph,
            "belt_radius_m": fc.belt_radius_m,
            "burden": {
                "area_m2": b.area_m2,
                "width_m": b.width_m,
                "height_m": b.height_m,
                "centroid_height_m": b.centroid_height_m,
                "surcharge_angle_deg": b.surcharge_angle_deg,
                "overloaded": b.overloaded,
            },
            "terminal_velocity_mps": self.terminal_velocity_mps,
            "z_end_m": self.z_end_m,
            "methods": {},
        }
        for name, res in self.methods.items():
            out["methods"][name] = {
                "label": res.label,
                "reference": res.reference,
                "reconstructed": res.reconstructed,
                "air_drag": res.drag,
                "applicable": res.applicable,
                "reason": res.reason,
                "streams": res.launch,
            }
        return out

    def describe(self) -> list[str]:
        b = self.burden
        fc = self.case.feed_conveyor
        lines = [
            f"{self.case.name}: belt {fc.belt_speed_mps:g} m/s, {fc.feed_rate_tph:g} t/h; burden "
            f"{1000 * b.width_m:.0f} mm wide, {1000 * b.height_m:.1f} mm high"
            + (f" (overloaded: surcharge raised to {b.surcharge_angle_deg:.1f} deg)" if b.overloaded else "")
        ]
        for res in self.methods.values():
            if not res.applicable:
                lines.append(f"  {res.name:16s} not applicable: {res.reason}")
                continue
            parts = []
            for stream in ("lower", "upper"):
                s = res.launch[stream]
                parts.append(f"{stream} {s['regime']} speed, leaves {s['release_angle_deg']:.1f} deg past TDC")
            tag = " [reconstructed]" if res.reconstructed else ""
            lines.append(f"  {res.name:16s} " + "; ".join(parts) + tag)
        return lines


def study_trajectories(case: Case, methods: Optional[list[str]] = None, recordings=None) -> TrajectoryStudy:
    """Every requested method's paths and launch summary for the case."""
    names = methods or list(case.trajectory.methods)
    for name in names:
        if name not in TRAJECTORY_METHODS:
            raise CaseError(case.source or "<case>", "trajectory.methods",
                            f"unknown method {name!r} (known: {', '.join(TRAJECTORY_METHODS)})")
    op = operating_point(case)
    level = z_end(case)
    results: dict[str, MethodResult] = {}
    for name in names:
        m = TRAJECTORY_METHODS[name]
        res = MethodResult(name, m.label, m.reference, m.reconstructed, m.drag, True)
        reason = m.applicable(op)
        if reason is not None:
            res.applicable, res.reason = False, reason
        else:
            try:
                paths = compute_trajectories(name, op, level)
            except ValueError as exc:
                # The physics refuses what it cannot follow (a drag flight at a terminal velocity
                # of centimetres a second does not come down within its step limit): a stated
                # outcome for this method, not a crash of the study.
                res.applicable, res.reason = False, f"flight not followed to z = {level:g} m: {exc}"
                results[name] = res
                continue
            res.paths = {s: (np.asarray(x, dtype=float), np.asarray(z, dtype=float)) for s, (x, z) in paths.items()}
            summary = launch_summary(name, op)
            res.launch = {
                s: {k: (v.item() if isinstance(v, np.ndarray) else v) for k, v in summary[s].items()} for s in STREAMS
            }
        results[name] = res
    envelopes = [r.data for r in (recordings or []) if isinstance(r.data, Envelope)]
    return TrajectoryStudy(case, burden(case), float(op.terminal_velocity_mps), level, results, envelopes)
