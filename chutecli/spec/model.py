"""The case file's data model: one transfer at one operating point.

Every key carries its unit in its name (``_m``, ``_mps``, ``_deg``, ``_tph``, ``_kgm3``,
``_pa``, ``_s``) and every value is SI.  The frame has its origin at the head pulley
centre, x horizontal in the direction of travel, z up and y across the belt.

The key names of the sections ``material``, ``liners``, ``feed_conveyor``, ``hood``,
``spoon``, ``receiving_conveyor``, ``chute_flow`` and ``recordings`` are a contract with
users and later tools: keys may be added, never renamed.

Validation here is structural and per-value (types, ranges, cross references); the
checks that need physics (can the stream reach the hood?) live in
:mod:`chutecli.spec.loader`, which is the only entry point users should call.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, model_validator

#: Friction coefficients outside this range are a typing mistake, not a material.
FRICTION_RANGE = (0.0, 1.5)

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Friction = Annotated[float, Field(ge=FRICTION_RANGE[0], le=FRICTION_RANGE[1])]
Fraction = Annotated[float, Field(ge=0, le=1)]
Angle = Annotated[float, Field(ge=-360, le=360)]


class _Section(BaseModel):
    """A case-file section: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class SizeFraction(_Section):
    diameter_m: Positive
    mass_fraction: Annotated[float, Field(gt=0, le=1)]


class Material(_Section):
    """Bench-test properties of the bulk material (the paper's Table 1)."""

    particle_diameter_m: Optional[Positive] = None
    size_distribution: Optional[list[SizeFraction]] = None
    particle_density_kgm3: Positive
    bulk_density_kgm3: Positive
    sphericity: Annotated[float, Field(gt=0, le=1)] = 1.0
    restitution: Annotated[float, Field(gt=0, le=1)]
    particle_friction: Friction
    #: Share of particles that slide rather than roll (the paper's "% restrain"), 0..1.
    restraint: Fraction = 1.0
    terminal_velocity_mps: Optional[Positive] = None
    terminal_velocity_method: Literal["pettyjohn", "haider_levenspiel"] = "pettyjohn"
    #: Adhesive (cohesive) stress between burden and belt; 0 for a free-flowing solid.
    adhesive_stress_pa: NonNegative = 0.0
    youngs_modulus_pa: Positive = 5.0e6
    poisson_ratio: Annotated[float, Field(gt=0, lt=0.5)] = 0.3

    @model_validator(mode="after")
    def _one_size(self) -> "Material":
        if (self.particle_diameter_m is None) == (self.size_distribution is None):
            raise ValueError("give exactly one of particle_diameter_m and size_distribution")
        if self.size_distribution is not None:
            total = sum(f.mass_fraction for f in self.size_distribution)
            if abs(total - 1.0) > 1e-3:
                raise ValueError(
                    f"size_distribution mass fractions must add up to 1, got {total:.4g}"
                )
        if self.bulk_density_kgm3 > self.particle_density_kgm3:
            raise ValueError("bulk_density_kgm3 cannot exceed particle_density_kgm3")
        return self

    @property
    def mean_diameter_m(self) -> float:
        """Mass-weighted mean diameter [m] (the single diameter when no distribution)."""
        if self.particle_diameter_m is not None:
            return self.particle_diameter_m
        return sum(f.diameter_m * f.mass_fraction for f in self.size_distribution)


class Liner(_Section):
    """A surface material; friction is against the case's bulk material."""

    wall_friction: Friction
    restitution: Optional[Annotated[float, Field(gt=0, le=1)]] = None


class FeedConveyor(_Section):
    belt_speed_mps: Positive
    feed_rate_tph: Positive
    belt_width_m: Positive
    inclination_deg: Annotated[float, Field(ge=-30, le=30)] = 0.0
    pulley_diameter_m: Positive
    belt_thickness_m: NonNegative = 0.0
    trough_angle_deg: Annotated[float, Field(ge=0, le=60)] = 0.0
    surcharge_angle_deg: Annotated[float, Field(gt=0, le=45)] = 20.0
    #: Length of the centre roll as a share of the belt width (troughed belts).
    centre_roll_fraction: Annotated[float, Field(gt=0, le=1)] = 1.0 / 3.0
    liner: str

    @property
    def belt_radius_m(self) -> float:
        """Radius of the belt's carrying surface on the pulley [m]."""
        return self.pulley_diameter_m / 2 + self.belt_thickness_m

    @property
    def mass_flow_kgs(self) -> float:
        return self.feed_rate_tph * 1000.0 / 3600.0


class Converging(_Section):
    """Linear taper of the spoon's width from ``from_theta_deg`` to its exit."""

    from_theta_deg: Angle
    exit_width_m: Positive


class _Arc(_Section):
    centre_m: tuple[float, float]
    radius_m: Positive
    theta_start_deg: Annotated[float, Field(ge=-10, le=180)]
    theta_end_deg: Annotated[float, Field(ge=-10, le=180)]
    width_m: Positive
    liner: str
    #: Optional straight section tangent to the arc at its exit.
    exit_straight_m: NonNegative = 0.0


class Hood(_Arc):
    """Hood arc: point = centre + R(cos θ, sin θ); flow towards decreasing θ."""

    @model_validator(mode="after")
    def _direction(self) -> "Hood":
        if not self.theta_start_deg > self.theta_end_deg:
            raise ValueError("the hood flows towards decreasing θ: theta_start_deg must exceed theta_end_deg")
        return self

    def point(self, theta_deg: float) -> tuple[float, float]:
        t = math.radians(theta_deg)
        return (self.centre_m[0] + self.radius_m * math.cos(t), self.centre_m[1] + self.radius_m * math.sin(t))


class Spoon(_Arc):
    """Spoon arc: point = centre + R(−cos θ, −sin θ); flow towards increasing θ."""

    converging: Optional[Converging] = None

    @model_validator(mode="after")
    def _direction(self) -> "Spoon":
        if not self.theta_start_deg < self.theta_end_deg:
            raise ValueError("the spoon flows towards increasing θ: theta_start_deg must be below theta_end_deg")
        if self.converging is not None:
            c = self.converging
            if not self.theta_start_deg <= c.from_theta_deg < self.theta_end_deg:
                raise ValueError("converging.from_theta_deg must lie inside the spoon's arc")
            if c.exit_width_m > self.width_m:
                raise ValueError("converging.exit_width_m must not exceed the spoon's width_m")
        return self

    def point(self, theta_deg: float) -> tuple[float, float]:
        t = math.radians(theta_deg)
        return (self.centre_m[0] - self.radius_m * math.cos(t), self.centre_m[1] - self.radius_m * math.sin(t))


class ReceivingConveyor(_Section):
    belt_speed_mps: NonNegative
    inclination_deg: Annotated[float, Field(ge=-30, le=30)] = 0.0
    surface_z_m: float
    liner: str


class Entry(_Section):
    """A measured impact: where the stream meets the surface and at what speed."""

    theta_deg: Angle
    speed_mps: Positive


class ChuteFlow(_Section):
    """Settings of Roberts' continuum model."""

    #: Ratio of lateral to normal pressure in the stream, K_v (Roberts: 0.4–0.6).
    k_v: Annotated[float, Field(ge=0, le=2)] = 0.4
    #: Start the hood from a measured impact instead of the computed trajectory.
    hood_entry: Optional[Entry] = None
    #: Start the spoon from a measured impact instead of the computed free fall.
    spoon_entry: Optional[Entry] = None
    #: A constant equivalent friction μ_E instead of eq. 1 along the flow.
    equivalent_friction: Optional[Annotated[float, Field(gt=0, le=FRICTION_RANGE[1])]] = None
    #: Width B of the stream in eq. 1; default: the burden's width on the feed belt,
    #: capped by each surface's width.
    stream_width_m: Optional[Positive] = None
    #: Add quadratic air drag (terminal velocity from the material) to chute and free fall.
    air_drag: bool = False
    #: Extra factor on the speed kept at an impact (1: only the friction rule).
    impact_loss_factor: Annotated[float, Field(gt=0, le=1)] = 1.0


class GolkaDivergence(_Section):
    upper: Annotated[float, Field(ge=0, le=1)] = 0.0
    lower: Annotated[float, Field(ge=0, le=1)] = 0.0


TRAJECTORY_METHOD_NAMES = (
    "cema_1997",
    "cema_6",
    "mhea",
    "goodyear",
    "booth",
    "dunlop",
    "golka",
    "golka_divergent",
    "korzen",
    "korzen_drag",
)


class Trajectory(_Section):
    """Settings of the discharge-trajectory study."""

    methods: list[Literal[TRAJECTORY_METHOD_NAMES]] = list(TRAJECTORY_METHOD_NAMES)  # type: ignore[valid-type]
    #: Lowest level drawn [m]; default: the receiving belt's surface, else 1.5 m below the pulley.
    z_end_m: Optional[float] = None
    #: Static and kinetic friction of the burden on the belt; default: the belt liner's.
    belt_friction_static: Optional[Friction] = None
    belt_friction_kinetic: Optional[Friction] = None
    golka_divergence: GolkaDivergence = GolkaDivergence()


class Environment(_Section):
    air_density_kgm3: Positive = 1.2
    air_viscosity_pas: Positive = 1.81e-5


class DEM(_Section):
    """Settings of the LIGGGHTS model of the transfer (the physics comes from the rest of the case)."""

    #: Length of feed belt modelled upstream of the pulley's tangent point [m].
    feed_length_m: Positive = 0.6
    #: Length of receiving belt modelled past the spoon's exit (or the stream's landing) [m].
    receiving_length_m: Positive = 0.6
    #: Height of the hood's and spoon's side walls, measured from the liner [m].
    side_wall_height_m: Positive = 0.15
    #: Largest gap between a facetted arc and the true arc, as a share of the particle diameter.
    chord_tolerance: Annotated[float, Field(gt=0, le=0.5)] = 0.05
    #: Largest facet angle on curved surfaces [deg] (coarser pulley facets make particles bounce).
    max_facet_deg: Annotated[float, Field(gt=0, le=10)] = 1.0
    #: Time step as a share of the Rayleigh time.
    timestep_fraction: Annotated[float, Field(gt=0, le=0.5)] = 0.15
    #: Simulated time [s].
    duration_s: Positive = 2.0
    #: Interval between particle dumps [s].
    dump_interval_s: Positive = 0.01
    #: Rolling-resistance model of LIGGGHTS (how `restraint` enters: see the deck).
    rolling_model: Literal["epsd2", "cdt", "none"] = "epsd2"
    #: Quadratic air drag on every particle (terminal velocity from the material).
    air_drag: bool = False
    #: Cohesion energy density of the SJKR model [J/m^3]; 0 switches cohesion off.
    cohesion_energy_density_jm3: NonNegative = 0.0
    #: Speed of the stream leaving the pulley as a share of belt speed (belt slip), 0..1.
    belt_slip_factor: Annotated[float, Field(gt=0, le=1)] = 1.0
    #: Seed of the particle insertion (LIGGGHTS takes seeds above 10000; the deck uses the
    #: next primes after it, so smaller seeds would all give the same stream).
    seed: Annotated[int, Field(gt=10000)] = 32452843
    #: Particle diameter used in the simulation instead of the material's (a coarse-grained smoke run).
    particle_diameter_m: Optional[Positive] = None
    #: Coarse-graining factor k: each simulated parcel is k times the particle diameter, with
    #: the scaling rules of docs/coarse-graining.md (density, friction, restitution and
    #: Young's modulus kept, cohesion energy density x k, mass rate kept, time step from the
    #: parcel's Rayleigh time).  1 = full size.  Applied in the deck (LIGGGHTS-PUBLIC 3.8
    #: has no coarse-graining command).
    coarse_graining: Annotated[float, Field(ge=1, le=10)] = 1.0


class Recording(_Section):
    zone: Literal["hood", "spoon", "trajectory"]
    #: CSV path, relative to the case file's folder.
    file: str
    label: Optional[str] = None


class SlumpTest(_Section):
    """The paper's slump test (section 2.1.1): a tube on a belt, filled, then lifted.

    Frame of the bench model: origin on the belt surface at the tube's axis, z up.
    """

    #: Inner diameter of the acrylic tube [m]; the paper gives "NB 64mm" (nominal bore).
    tube_inner_diameter_m: Positive = 0.064
    #: Length of the tube [m] ("L=184mm"); it is filled to its rim.
    tube_length_m: Positive = 0.184
    #: Lifting speed [m/s].  The paper: "slowly lifted" (its DEM removed 23 ring cells
    #: one after the other, i.e. lifted the tube in steps of L/23); not stated: chute's choice.
    lift_speed_mps: Positive = 0.1
    #: How far the tube is lifted [m]; default its own length.
    lift_height_m: Optional[Positive] = None
    #: Liner of the tube (a key of ``liners``).
    tube_liner: str = "acrylic"
    #: Liner of the surface the heap forms on ("on smooth belt").
    surface_liner: str = "belt"
    #: Side of the square piece of belt modelled [m]; particles rolling off it are lost.
    surface_size_m: Positive = 0.6
    #: Time for the poured fill to come to rest before the lift [s].
    fill_time_s: Positive = 0.4
    #: Simulated time from the start of the lift [s].
    duration_s: Positive = 1.6
    #: Interval between particle dumps [s] (the resolution of the heap's time).
    dump_interval_s: Positive = 0.02


class HopperTest(_Section):
    """The paper's hopper test (section 2.1.2): a conical hopper discharging onto a belt.

    Only the outlet's height above the belt is given by the paper; the other
    dimensions are chute's plausible choices.  Origin on the belt below the outlet.
    """

    #: Height of the outlet above the belt [m] ("75mm above a flat section of conveyor belt").
    outlet_height_m: Positive = 0.075
    #: Outlet diameter [m] (not stated; about 9 pellet diameters, well clear of arching).
    outlet_diameter_m: Positive = 0.04
    #: Diameter of the hopper's top [m] (not stated; a "small" hopper holding about 0.2 kg).
    top_diameter_m: Positive = 0.12
    #: Half angle of the cone from the vertical [deg] (not stated; steep enough for mass flow).
    half_angle_deg: Annotated[float, Field(gt=0, lt=80)] = 30.0
    #: Liner of the hopper walls (a key of ``liners``).
    hopper_liner: str = "acrylic"
    #: Liner of the surface the heap forms on.
    surface_liner: str = "belt"
    #: Speed of the slide gate pulled from under the outlet [m/s] (not stated).
    gate_speed_mps: Positive = 0.5
    #: Side of the square piece of belt modelled [m].
    surface_size_m: Positive = 0.6
    #: Time for the poured fill to come to rest before the gate opens [s].
    fill_time_s: Positive = 0.4
    #: Simulated time from the gate's opening [s].
    duration_s: Positive = 1.8
    #: Interval between particle dumps [s].
    dump_interval_s: Positive = 0.02

    @model_validator(mode="after")
    def _cone(self) -> "HopperTest":
        if not self.top_diameter_m > self.outlet_diameter_m:
            raise ValueError("top_diameter_m must exceed outlet_diameter_m")
        return self


class Calibration(_Section):
    """Bench tests that calibrate the DEM material (``chute calibrate``)."""

    slump: SlumpTest = SlumpTest()
    hopper: HopperTest = HopperTest()


class Case(_Section):
    """One transfer at one operating point."""

    name: Annotated[str, Field(min_length=1)]
    description: Optional[str] = None
    material: Material
    liners: dict[str, Liner]
    environment: Environment = Environment()
    feed_conveyor: FeedConveyor
    hood: Optional[Hood] = None
    spoon: Optional[Spoon] = None
    receiving_conveyor: Optional[ReceivingConveyor] = None
    chute_flow: ChuteFlow = ChuteFlow()
    trajectory: Trajectory = Trajectory()
    dem: DEM = DEM()
    recordings: list[Recording] = []
    #: Bench-test geometry for ``chute calibrate`` (defaults: the paper's tests).
    calibration: Calibration = Calibration()

    _source: Optional[str] = PrivateAttr(default=None)

    @property
    def source(self) -> Optional[str]:
        """Path of the file the case was read from (``None`` when built in code)."""
        return self._source

    def liner(self, name: str) -> Liner:
        return self.liners[name]
