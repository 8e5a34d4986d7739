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
import re
from typing import Annotated, Literal, Optional, Union

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, PrivateAttr, model_validator

from chutecli.physics.trajectory_methods import TRAJECTORY_METHODS

#: Friction coefficients outside this range are a typing mistake, not a material.
FRICTION_RANGE = (0.0, 1.5)


#: Exponent numbers without a sign after the ``e`` (``5e6``, ``5.0e6``): YAML 1.2 numbers
#: that PyYAML (YAML 1.1) leaves as text.  The only text a number field converts.
_YAML11_EXPONENT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][0-9]+$")


def _yaml12_number(value):
    if isinstance(value, str) and _YAML11_EXPONENT.match(value.strip()):
        return float(value)
    return value


def bounded(lo: float, hi: float, why: str, *, lo_open: bool = False, hi_open: bool = False):
    """A finite number in [lo, hi] (open ends where asked), with the reason for the bounds.

    Every number of a case goes through one of these: ``strict`` refuses ``true`` and
    ``"0.3"`` for a number (only ``5e6``, which PyYAML reads as text, is converted),
    ``allow_inf_nan=False`` refuses ``.inf`` and ``.nan``, and the
    bounds keep each value inside the range the models were written for, so that a case
    ``chute check`` accepts can be run by every command.  ``why`` becomes the field's
    description (the case-file reference is generated from it).
    """
    limits = {"gt" if lo_open else "ge": lo, "lt" if hi_open else "le": hi}
    shown = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    return Annotated[float, BeforeValidator(_yaml12_number),
                     Field(strict=True, allow_inf_nan=False, description=f"{shown}: {why}", **limits)]


Friction = bounded(*FRICTION_RANGE, "a friction coefficient above 1.5 (56 deg) is a typing mistake, not a material")
Fraction = bounded(0, 1, "a share")
Restitution = bounded(0.01, 1, "LIGGGHTS needs e > 0; below 0.01 the damping of the contact model diverges")
Angle = bounded(-360, 360, "an angle in degrees")
ArcAngle = bounded(-10, 180, "hood and spoon angles in the project's convention (see Hood, Spoon)")
BeltIncline = bounded(-30, 30, "steeper belts do not carry bulk material")
Coordinate = bounded(-50, 50, "a position in the pulley frame [m]; a transfer is smaller than 50 m")
ParticleDiameter = bounded(1e-5, 0.5, "10 um powder to 0.5 m lumps: the range of the drag and contact models", lo_open=False)
ArcRadius = bounded(0.01, 20, "hood and spoon radii [m]: 10 mm to 20 m")
SurfaceWidth = bounded(0.005, 5, "chute, stream and belt widths [m]: 5 mm to 5 m (the widest belts are 3.2 m)")
BeltSpeed = bounded(0.05, 15, "belt speeds [m/s]: 0.05 m/s creep to 15 m/s, beyond the fastest conveyors (~12 m/s)")
StreamSpeed = bounded(0.01, 30, "stream speeds [m/s]: 0.01 m/s (a stalled stream) to 30 m/s (a 45 m drop)")
BenchLength = bounded(0.005, 5, "bench-test dimensions [m]")
BenchSpeed = bounded(1e-3, 10, "bench-test speeds [m/s]")
SimTime = bounded(1e-4, 3600, "simulated times [s]: up to an hour of model time")
ModelLength = bounded(0.01, 10, "lengths of belt modelled in DEM [m]")

#: Keys that reach a DEM deck as identifiers (liner names): a letter, then letters,
#: digits or underscores, at most 64 characters.  Nothing else can start a new deck
#: command, expand a variable (``$``) or continue a line (``&``).
IDENTIFIER_PATTERN = r"^[A-Za-z][A-Za-z0-9_]{0,63}$"
Identifier = Annotated[str, Field(strict=True, pattern=IDENTIFIER_PATTERN,
                                  description="a name: a letter, then letters, digits or _ (at most 64)")]


def _one_printable_line(text: str) -> str:
    if any(not ch.isprintable() for ch in text):
        raise ValueError("expected one line of printable text (no line breaks, tabs or control characters)")
    return text


#: Free text (case name, description, labels): one printable line.  It reaches decks
#: only inside comments, and the deck's comment filter strips what LIGGGHTS would read there.
Text = Annotated[str, Field(strict=True, max_length=2000), AfterValidator(_one_printable_line)]


class _Section(BaseModel):
    """A case-file section: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)


Flag = Annotated[bool, Field(strict=True)]


class SizeFraction(_Section):
    diameter_m: ParticleDiameter
    mass_fraction: bounded(0, 1, "a share of the mass", lo_open=True)


class Material(_Section):
    """Bench-test properties of the bulk material (the paper's Table 1)."""

    #: Equivalent-volume diameter of the particles [m]; give it or size_distribution.
    particle_diameter_m: Optional[ParticleDiameter] = None
    #: At most 50 sizes: each becomes two particle templates of the DEM deck.
    size_distribution: Optional[Annotated[list[SizeFraction], Field(min_length=1, max_length=50)]] = None
    particle_density_kgm3: bounded(50, 25000, "lighter than polystyrene beads to heavier than tungsten [kg/m^3]")
    bulk_density_kgm3: bounded(20, 25000, "loose-poured bulk density [kg/m^3], at most the particle density")
    sphericity: bounded(0.1, 1, "Wadell sphericity; the drag correlations are fitted above about 0.1", lo_open=False) = 1.0
    restitution: Restitution
    particle_friction: Friction
    #: Share of particles that slide rather than roll (the paper's "% restrain"), 0..1.
    restraint: Fraction = 1.0
    #: Rolling-friction coefficient mu_r of the engine's rolling model (dem.rolling_model) on
    #: every contact, particle and wall alike; when given it replaces the two populations of
    #: ``restraint`` (docs/calibration.md#rolling-friction: mu_r = mu (1 - (1 - r)^2)).
    rolling_friction: Optional[bounded(0, 1, "rolling-friction coefficient mu_r: 0 rolls freely; "
                                             "above about 0.5 a sphere no longer rolls at all")] = None
    #: Measured terminal settling velocity [m/s]; default: computed by terminal_velocity_method.
    terminal_velocity_mps: Optional[bounded(0.05, 200, "terminal velocity [m/s]: fine powder to large lumps")] = None
    #: Drag correlation that computes the terminal velocity when none is given.
    terminal_velocity_method: Literal["pettyjohn", "haider_levenspiel"] = "pettyjohn"
    #: Adhesive (cohesive) stress between burden and belt; 0 for a free-flowing solid.
    adhesive_stress_pa: bounded(0, 1e4, "adhesive stress [Pa]: 10 kPa is a sticky clay") = 0.0
    youngs_modulus_pa: bounded(1e4, 1e12, "Young's modulus [Pa]: reduced DEM moduli (1e4) to steel (2e11)") = 5.0e6
    poisson_ratio: bounded(0, 0.5, "Poisson's ratio of an elastic solid", lo_open=True, hi_open=True) = 0.3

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
    #: Restitution of a particle on this liner (DEM); default: the material's.
    restitution: Optional[Restitution] = None


class FeedConveyor(_Section):
    """The feed belt and its head pulley, from which the burden is discharged."""

    belt_speed_mps: BeltSpeed
    feed_rate_tph: bounded(0.01, 20000, "feed rate [t/h]: a trickle to beyond the largest conveyors (~15,000 t/h)")
    belt_width_m: SurfaceWidth
    inclination_deg: BeltIncline = 0.0
    pulley_diameter_m: bounded(0.05, 4, "head pulley diameter [m]: 50 mm to 4 m")
    belt_thickness_m: bounded(0, 0.1, "belt thickness [m]: at most 100 mm") = 0.0
    trough_angle_deg: bounded(0, 60, "idler trough angle [deg]: flat to deep trough") = 0.0
    surcharge_angle_deg: bounded(0, 45, "surcharge angle [deg]", lo_open=True) = 20.0
    #: Length of the centre roll as a share of the belt width (troughed belts).
    centre_roll_fraction: bounded(0, 1, "a share of the belt width", lo_open=True) = 1.0 / 3.0
    liner: Identifier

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
    exit_width_m: SurfaceWidth


def _flow_direction(theta_deg: float) -> tuple[float, float]:
    # The same unit tangent for hood and spoon (chutecli.physics.chute_flow.flow_direction);
    # repeated here as two lines so the model stays free of the physics stack.
    t = math.radians(theta_deg)
    return math.sin(t), -math.cos(t)


class _Arc(_Section):
    centre_m: tuple[Coordinate, Coordinate]
    radius_m: ArcRadius
    theta_start_deg: ArcAngle
    theta_end_deg: ArcAngle
    width_m: SurfaceWidth
    liner: Identifier
    #: Optional straight section tangent to the arc at its exit.
    exit_straight_m: bounded(0, 20, "straight exit section [m]") = 0.0

    def point(self, theta_deg: float) -> tuple[float, float]:  # pragma: no cover - defined by each arc
        raise NotImplementedError

    def exit_point(self) -> tuple[float, float]:
        """Where the stream leaves the surface at its exit (end of the straight, if any) [m]."""
        x, z = self.point(self.theta_end_deg)
        tx, tz = _flow_direction(self.theta_end_deg)
        return x + tx * self.exit_straight_m, z + tz * self.exit_straight_m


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


#: Deepest level followed below the head pulley [m]: free falls are followed for
#: 1.6 s (chutecli.predict.transfer.FLIGHT_T_MAX_S), a 12.5 m drop from rest.
LOWEST_LEVEL_M = -10.0


#: Skirt boards without ``from_x_m`` start this far upstream of the last chute's exit [m]
#: (the receiving belt of the DEM model starts there too: chutecli.geometry.transfer).
SKIRT_UPSTREAM_M = 0.3


class Skirts(_Section):
    """Skirt boards: two vertical boards along the receiving belt, symmetric about its centre line,
    that keep the load on the belt where it lands (CEMA's skirtboard, without the rubber seal)."""

    #: Clear distance between the two boards [m]; each stands spacing/2 from the centre line.
    spacing_m: SurfaceWidth
    height_m: bounded(0.005, 2, "skirt board height above its lower edge [m]")
    #: Gap between a board's lower edge and the belt's surface [m]: particles smaller than it pass under.
    gap_m: bounded(0, 0.1, "gap between the boards' lower edge and the belt [m]: at most 100 mm") = 0.0
    length_m: bounded(0.05, 20, "skirted length along the belt [m]")
    #: Where the boards start, as x in the pulley frame [m]; default SKIRT_UPSTREAM_M before the last chute's exit.
    from_x_m: Optional[Coordinate] = None
    liner: Identifier


class ReceivingConveyor(_Section):
    """The belt the stream lands on: its speed for the exit-velocity check, its surface level."""
    belt_speed_mps: bounded(0, 15, "receiving belt speed [m/s]; 0 for a stopped belt or a bin")
    inclination_deg: BeltIncline = 0.0
    #: Level of the belt's surface below the stream's landing [m]: below the head pulley,
    #: below the exit of the last surface, and within the 10 m a free fall is followed for.
    surface_z_m: bounded(LOWEST_LEVEL_M, 0, "below the head pulley's centre and at most 10 m below it [m]")
    liner: Identifier
    #: Width of the belt's surface [m]; default: the widest of the feed belt, hood and spoon.
    belt_width_m: Optional[SurfaceWidth] = None
    skirts: Optional[Skirts] = None


class Entry(_Section):
    """A measured impact: where the stream meets the surface and at what speed."""

    theta_deg: Angle
    speed_mps: StreamSpeed


class ChuteFlow(_Section):
    """Settings of Roberts' continuum model."""

    #: Ratio of lateral to normal pressure in the stream, K_v (Roberts: 0.4–0.6).
    k_v: bounded(0, 2, "Roberts' lateral-to-normal pressure ratio K_v (0.4-0.6 in practice)") = 0.4
    #: Start the hood from a measured impact instead of the computed trajectory.
    hood_entry: Optional[Entry] = None
    #: Start the spoon from a measured impact instead of the computed free fall.
    spoon_entry: Optional[Entry] = None
    #: A constant equivalent friction μ_E instead of eq. 1 along the flow.
    equivalent_friction: Optional[bounded(0, FRICTION_RANGE[1], "a constant equivalent friction", lo_open=True)] = None
    #: Width B of the stream in eq. 1; default: the burden's width on the feed belt,
    #: capped by each surface's width.
    stream_width_m: Optional[SurfaceWidth] = None
    #: Add quadratic air drag (terminal velocity from the material) to chute and free fall.
    air_drag: Flag = False
    #: Extra factor on the speed kept at an impact (1: only the friction rule).
    impact_loss_factor: bounded(0, 1, "share of the speed kept at an impact", lo_open=True) = 1.0


class GolkaDivergence(_Section):
    """Golka's divergent coefficients of the upper and lower streams (method golka_divergent)."""
    upper: Fraction = 0.0
    lower: Fraction = 0.0


#: The trajectory methods a case may name: the registry's keys (never a hand copy).
TRAJECTORY_METHOD_NAMES = tuple(TRAJECTORY_METHODS)


def _distinct(names: list[str]) -> list[str]:
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"method {repeated[0]!r} is listed more than once")
    return names


class Trajectory(_Section):
    """Settings of the discharge-trajectory study."""

    #: The trajectory methods to compute (``chute methods`` lists them); default: all.
    methods: Annotated[list[Literal[TRAJECTORY_METHOD_NAMES]], Field(min_length=1),  # type: ignore[valid-type]
                       AfterValidator(_distinct)] = list(TRAJECTORY_METHOD_NAMES)
    #: Lowest level drawn [m]; default: the receiving belt's surface, else 1.5 m below the pulley.
    z_end_m: Optional[bounded(LOWEST_LEVEL_M, 0, "below the head pulley and at most 10 m below it [m]")] = None
    #: Static and kinetic friction of the burden on the belt; default: the belt liner's.
    belt_friction_static: Optional[Friction] = None
    #: Kinetic friction of the burden on the belt; default: the belt liner's.
    belt_friction_kinetic: Optional[Friction] = None
    golka_divergence: GolkaDivergence = GolkaDivergence()


class Environment(_Section):
    """The air round the stream: it enters the computed terminal velocity."""

    air_density_kgm3: bounded(0.05, 5, "air density [kg/m^3]: high altitude to compressed air") = 1.2
    air_viscosity_pas: bounded(1e-6, 1e-3, "dynamic viscosity of air [Pa s] (1.8e-5 at 20 C)") = 1.81e-5


class DEM(_Section):
    """Settings of the LIGGGHTS model of the transfer (the physics comes from the rest of the case)."""

    #: Length of feed belt modelled upstream of the pulley's tangent point [m].
    feed_length_m: ModelLength = 0.6
    #: How the stream enters the feed belt: ``belt`` - inserted in a layer on the belt at belt
    #: velocity (the default); ``drop`` - poured from ``DROP_HEIGHT_M`` above the belt, moving
    #: with the belt but falling onto it, so it lands, bounces and packs into its own burden
    #: (a set-up difference the recordings cannot see; used for the observation nulls).
    insertion: Literal["belt", "drop"] = "belt"
    #: Length of receiving belt modelled past the spoon's exit (or the stream's landing) [m].
    receiving_length_m: ModelLength = 0.6
    #: Height of the hood's and spoon's side walls, measured from the liner [m].
    side_wall_height_m: bounded(0.005, 2, "side wall height [m]") = 0.15
    #: Largest gap between a facetted arc and the true arc, as a share of the particle diameter.
    chord_tolerance: bounded(0.001, 0.5, "a share of the particle diameter") = 0.05
    #: Largest facet angle on curved surfaces [deg] (coarser pulley facets make particles bounce).
    max_facet_deg: bounded(0.01, 10, "facet angle [deg]") = 1.0
    #: Time step as a share of the Rayleigh time.
    timestep_fraction: bounded(0.001, 0.5, "a share of the Rayleigh time") = 0.15
    #: Simulated time [s].
    duration_s: SimTime = 2.0
    #: Interval between particle dumps [s].
    dump_interval_s: SimTime = 0.01
    #: Rolling-resistance model of LIGGGHTS (how `restraint` enters: see the deck).
    rolling_model: Literal["epsd2", "cdt", "none"] = "epsd2"
    #: Quadratic air drag on every particle (terminal velocity from the material).
    air_drag: Flag = False
    #: Liner maps: per-facet stress and Finnie wear of the hood's and spoon's liners
    #: (``fix mesh/surface/stress``, ``dump mesh/vtk``) and the per-contact dump for their
    #: impact-rate maps (``compute wall/gran/local``).  They change no force on a particle, and
    #: cost 15-23 % of the engine's CPU and 8 % respectively (docs/benchmarks-dem.md); ``false``
    #: leaves them out of the deck: the velocity tables, envelope and mass balance are the same,
    #: ``liners.csv`` is not written and the analysis says "liner maps not computed".
    liner_maps: Flag = True
    #: Cohesion energy density of the SJKR model [J/m^3]; 0 switches cohesion off.
    cohesion_energy_density_jm3: bounded(0, 1e8, "SJKR cohesion energy density [J/m^3]") = 0.0
    #: Speed of the stream leaving the pulley as a share of belt speed (belt slip), 0..1.
    belt_slip_factor: bounded(0, 1, "a share of the belt speed", lo_open=True) = 1.0
    #: Seed of the particle insertion (LIGGGHTS takes seeds above 10000 and below 2^31; the
    #: deck uses the next primes after it, so smaller seeds would all give the same stream).
    seed: Annotated[int, Field(strict=True, gt=10000, lt=2**31 - 1000)] = 32452843
    #: Particle diameter used in the simulation instead of the material's (a coarse-grained smoke run).
    particle_diameter_m: Optional[ParticleDiameter] = None
    #: Coarse-graining factor k: each simulated parcel is k times the particle diameter, with
    #: the scaling rules of docs/coarse-graining.md (density, friction, restitution and
    #: Young's modulus kept, cohesion energy density x k, mass rate kept, time step from the
    #: parcel's Rayleigh time).  1 = full size.  Applied in the deck (LIGGGHTS-PUBLIC 3.8
    #: has no coarse-graining command).
    coarse_graining: bounded(1, 10, "coarse-graining factor: full size to parcels of 10 particle diameters") = 1.0

    @model_validator(mode="after")
    def _dumps(self) -> "DEM":
        if self.dump_interval_s > self.duration_s:
            raise ValueError("dump_interval_s must not exceed duration_s")
        return self


def counted(hi: int, why: str):
    """A whole count in [1, hi], with the reason for the bound (as :func:`bounded` for numbers)."""
    return Annotated[int, Field(strict=True, ge=1, le=hi, description=f"[1, {hi}]: {why}")]


class TrackedParticles(_Section):
    """Speeds of particles tracked by hand on high-speed video, a few per angular bin.

    Defaults: the paper's hood recordings (Hastie, Grima & Wypych 2008, section 5.1 and
    Table 2): a Redlake X3 camera at 1000 frames per second, particles tracked manually
    "at five degree increments" next to the liner, 8-31 per bin (14: Table 2's 45 deg bin
    at 5 t/h).  The tracking error is chute's estimate (the paper gives none):
    ``position_error_m`` half a pixel of a 1280 px frame over a ~1.3 m field of view, a
    speed read over ``frames_apart`` frames, so the noise per velocity component is
    sqrt(2) x position error / (frames_apart / frame rate) = 0.141 m/s.
    """

    kind: Literal["tracked_particles"]
    #: Which particles are tracked: ``liner`` - the layer next to the liner (centre within one
    #: diameter of it), where the paper's Matlab analysis of DEM read its velocities (section 5.3).
    layer: Literal["liner"] = "liner"
    #: Most distinct particles tracked per bin, each read once.
    count_per_bin: counted(1000000000, "particles tracked per bin") = 14
    #: Fewer distinct particles than this in a bin and nothing is reported there.
    min_per_bin: counted(1000000000, "particles per bin") = 5
    #: Angular bin width [deg] (section 5.1: "five degree increments").
    bin_width_deg: bounded(0.1, 30, "angular bin width [deg]") = 5.0
    #: Camera frame rate [1/s] (section 5.1: 1000 frames per second).
    frame_rate_hz: bounded(1, 1e7, "camera frame rates [1/s]") = 1000.0
    #: Frames between the two positions a speed is read from.
    frames_apart: counted(100000, "frames between the two positions of a speed") = 5
    #: Error of a hand-clicked particle centre, per coordinate [m].
    position_error_m: bounded(0, 0.1, "a clicked position's error [m]") = 0.5e-3
    #: Tracking noise per velocity component [m/s]; default from the three keys above.
    tracking_noise_mps: Optional[bounded(0, 10, "tracking noise [m/s]")] = None

    @property
    def speed_noise_mps(self) -> float:
        """Tracking noise per velocity component [m/s]."""
        if self.tracking_noise_mps is not None:
            return float(self.tracking_noise_mps)
        return math.sqrt(2) * self.position_error_m * self.frame_rate_hz / self.frames_apart


class GridEnvelope(_Section):
    """A free stream's lower and upper limit read off a grid behind it on a few photographs.

    Defaults: the paper's trajectory recordings (section 4.1): a 100 mm square grid behind
    the hoodless stream, still photographs of small regions.  The number of photographs per
    station, the stations' spacing and the reading resolution are chute's estimates (the
    paper gives none): 3 photographs, a station every quarter grid square (25 mm), limits
    read by eye to a tenth of a square (10 mm), at the particles' visible outline (``edge``),
    lone particles more than half a square away from the stream not taken for its edge.
    """

    kind: Literal["grid_envelope"]
    #: Side of the grid's squares [m] (section 4.1: 100 mm).
    grid_spacing_m: bounded(0.001, 10, "grid squares [m]") = 0.1
    #: Spacing of the x stations the limits are read at [m].
    station_spacing_m: bounded(0.001, 10, "station spacing [m]") = 0.025
    #: Particles within this distance of a station's line are read there [m].
    station_halfwidth_m: bounded(1e-4, 1, "half width of a station's strip [m]") = 0.005
    #: Photographs looked at per station.
    photographs: counted(100000, "photographs per station") = 3
    #: Resolution the limits are read to [m].
    reading_resolution_m: bounded(1e-6, 1, "reading resolution [m]") = 0.010
    #: What is read: ``edge`` - the particles' outline (lowest bottom, highest top), as a
    #: photograph shows it; ``centre`` - the particles' centres.
    reads: Literal["edge", "centre"] = "edge"
    #: Stations with fewer particles on their photographs are dropped.
    min_per_station: counted(1000000, "particles per station") = 5
    #: An outermost particle further than this from the next one inwards (centre to centre)
    #: is a stray, not the stream's edge, and is not read [m]; default half a grid square
    #: (what a reader judges "apart from the stream" by against the grid).
    stray_gap_m: Optional[bounded(1e-4, 10, "a gap between particles [m]")] = None

    @property
    def stray_gap(self) -> float:
        """The stray gap in force [m]."""
        return float(self.stray_gap_m) if self.stray_gap_m is not None else 0.5 * self.grid_spacing_m


class RawTracks(_Section):
    """Raw particle tracks (``track_id,t_s,x_m,z_m``), binned like DEM speeds: every position counts."""

    kind: Literal["raw_tracks"]


RecordingMethod = Annotated[Union[TrackedParticles, GridEnvelope, RawTracks], Field(discriminator="kind")]


class Recording(_Section):
    """A recording of the stream, from a rig or synthetic: one CSV file for one zone."""

    #: The zone recorded: speeds on the hood or spoon, or the free stream's envelope.
    zone: Literal["hood", "spoon", "trajectory"]
    #: CSV path, relative to the case file's folder.
    file: Annotated[Text, Field(min_length=1, max_length=4096)]
    #: Name of the recording in tables, plots and the report; default: the file's name without extension.
    label: Optional[Annotated[Text, Field(max_length=200)]] = None
    #: How the recording was taken (docs/observation-model.md).  Default: the ``# method:``
    #: line of the file's header, else the paper's method for the file's kind (binned:
    #: ``tracked_particles``, envelope: ``grid_envelope``, tracks: ``raw_tracks``).
    method: Optional[RecordingMethod] = None


class SlumpTest(_Section):
    """The paper's slump test (section 2.1.1): a tube on a belt, filled, then lifted.

    Frame of the bench model: origin on the belt surface at the tube's axis, z up.
    """

    #: Inner diameter of the acrylic tube [m]; the paper gives "NB 64mm" (nominal bore).
    tube_inner_diameter_m: BenchLength = 0.064
    #: Length of the tube [m] ("L=184mm"); it is filled to its rim.
    tube_length_m: BenchLength = 0.184
    #: Lifting speed [m/s].  The paper: "slowly lifted" (its DEM removed 23 ring cells
    #: one after the other, i.e. lifted the tube in steps of L/23); not stated: chute's choice.
    lift_speed_mps: BenchSpeed = 0.1
    #: How far the tube is lifted [m]; default its own length.
    lift_height_m: Optional[BenchLength] = None
    #: Liner of the tube (a key of ``liners``).
    tube_liner: Identifier = "acrylic"
    #: Liner of the surface the heap forms on ("on smooth belt").
    surface_liner: Identifier = "belt"
    #: Side of the square piece of belt modelled [m]; particles rolling off it are lost.
    surface_size_m: BenchLength = 0.6
    #: Time for the poured fill to come to rest before the lift [s].
    fill_time_s: SimTime = 0.4
    #: Simulated time from the start of the lift [s].
    duration_s: SimTime = 1.6
    #: Interval between particle dumps [s] (the resolution of the heap's time).
    dump_interval_s: SimTime = 0.02


class HopperTest(_Section):
    """The paper's hopper test (section 2.1.2): a conical hopper discharging onto a belt.

    Only the outlet's height above the belt is given by the paper; the other
    dimensions are chute's plausible choices.  Origin on the belt below the outlet.
    """

    #: Height of the outlet above the belt [m] ("75mm above a flat section of conveyor belt").
    outlet_height_m: BenchLength = 0.075
    #: Outlet diameter [m] (not stated; about 9 pellet diameters, well clear of arching).
    outlet_diameter_m: BenchLength = 0.04
    #: Diameter of the hopper's top [m] (not stated; a "small" hopper holding about 0.2 kg).
    top_diameter_m: BenchLength = 0.12
    #: Half angle of the cone from the vertical [deg] (not stated; steep enough for mass flow).
    half_angle_deg: bounded(0, 80, "cone half angle from the vertical [deg]", lo_open=True, hi_open=True) = 30.0
    #: Liner of the hopper walls (a key of ``liners``).
    hopper_liner: Identifier = "acrylic"
    #: Liner of the surface the heap forms on.
    surface_liner: Identifier = "belt"
    #: Speed of the slide gate pulled from under the outlet [m/s] (not stated).
    gate_speed_mps: BenchSpeed = 0.5
    #: Side of the square piece of belt modelled [m].
    surface_size_m: BenchLength = 0.6
    #: Time for the poured fill to come to rest before the gate opens [s].
    fill_time_s: SimTime = 0.4
    #: Simulated time from the gate's opening [s].
    duration_s: SimTime = 1.8
    #: Interval between particle dumps [s].
    dump_interval_s: SimTime = 0.02

    @model_validator(mode="after")
    def _cone(self) -> "HopperTest":
        if not self.top_diameter_m > self.outlet_diameter_m:
            raise ValueError("top_diameter_m must exceed outlet_diameter_m")
        return self


class Calibration(_Section):
    """Bench tests that calibrate the DEM material (``chute calibrate``)."""

    slump: SlumpTest = SlumpTest()
    hopper: HopperTest = HopperTest()


# ---------------------------------------------------------------- design (chute design; docs/design.md)
class DesignSpace(_Section):
    """The box hood and spoon must fit in, in the pulley frame [m]; the stream's landing is below it."""

    x_min_m: Coordinate = -2.0
    x_max_m: Coordinate = 5.0
    z_min_m: Coordinate = -10.0
    z_max_m: Coordinate = 2.0

    @model_validator(mode="after")
    def _ordered(self) -> "DesignSpace":
        if not (self.x_min_m < self.x_max_m and self.z_min_m < self.z_max_m):
            raise ValueError("expected x_min_m < x_max_m and z_min_m < z_max_m")
        return self


class DesignSurface(_Section):
    """What the designer fixes of one surface; chute chooses its centre, radius and angles."""

    liner: Identifier
    width_m: SurfaceWidth
    radius_min_m: ArcRadius = 0.2
    radius_max_m: ArcRadius = 3.0
    #: Hood only: the angle its arc ends at (0: the stream leaves it vertical, as the rig's hood);
    #: with theta_end_max_deg, the lowest end angle chute may choose.
    theta_end_deg: ArcAngle = 0.0
    #: Hood only: let chute choose the hood's end angle between theta_end_deg and this, with the
    #: spoon (the end angle sets where and how steeply the stream falls onto it); default: fixed.
    theta_end_max_deg: Optional[ArcAngle] = None
    #: Spoon only: longest straight run tangent to its exit chute may add [m] (0: none).
    exit_straight_max_m: bounded(0, 20, "straight exit section [m]") = 0.0
    #: Spoon only: narrow the spoon linearly to this width at its exit (the rig's Figure 13); default: no taper.
    converging_exit_width_m: Optional[SurfaceWidth] = None
    #: Spoon only: where the taper starts, as a share of the arc from its start to its exit.
    converging_from_share: bounded(0, 1, "a share of the spoon's arc", hi_open=True) = 0.6

    @model_validator(mode="after")
    def _radii(self) -> "DesignSurface":
        if self.radius_min_m > self.radius_max_m:
            raise ValueError("radius_min_m must not exceed radius_max_m")
        if self.converging_exit_width_m is not None and self.converging_exit_width_m > self.width_m:
            raise ValueError("converging_exit_width_m must not exceed width_m")
        if self.theta_end_max_deg is not None and self.theta_end_max_deg < self.theta_end_deg:
            raise ValueError("theta_end_max_deg must not be below theta_end_deg")
        return self


DesignSpeeds = Annotated[list[BeltSpeed], Field(min_length=1, max_length=5)]
DesignRates = Annotated[list[bounded(0.01, 20000, "feed rate [t/h]")], Field(min_length=1, max_length=5)]


class DesignEnvelope(_Section):
    """The operating points the design must serve: every belt speed with every feed rate."""

    belt_speeds_mps: DesignSpeeds
    feed_rates_tph: DesignRates
    #: True: the receiving belt runs at the feed belt's speed at each point (the rig's straight-through
    #: conveying); false: at receiving_conveyor.belt_speed_mps throughout.
    receiving_follows_feed: Flag = False


class DesignRules(_Section):
    """The rules every operating point must keep (sources in docs/design.md)."""

    max_impact_angle_deg: bounded(1, 60, "impact angle between stream and surface [deg]") = 20.0
    max_depth_over_width: bounded(0.01, 1, "stream depth over its width (Roberts' thin stream)") = 0.25
    #: Speed along the receiving belt within this share of the belt speed.
    belt_speed_band: bounded(0.01, 1, "a share of the belt speed") = 0.10
    #: Largest angle between the landing stream and the receiving belt's surface [deg].
    max_landing_angle_deg: bounded(1, 90, "landing angle to the belt [deg]") = 30.0
    #: Largest rebound off the spoon, in particle diameters.
    max_bounce_diameters: bounded(0.1, 1000, "rebound height in particle diameters") = 10.0
    #: Least gap between the hood and the burden's top on the pulley, and between any two parts
    #: (surfaces_clear) [m]; default: one particle diameter (a lump standing proud of the burden).
    min_clearance_m: Optional[bounded(0, 1, "clearance [m]")] = None


class DesignObjective(_Section):
    """Weights of what a feasible design minimises (worst case over the envelope)."""

    impact: bounded(0, 100, "weight") = 1.0
    belt_speed: bounded(0, 100, "weight") = 1.0
    #: Surface length of hood and spoon (wear, weight, cost), per metre.
    size: bounded(0, 100, "weight") = 0.1


class DesignSearch(_Section):
    """Effort of the optimiser (scipy's differential evolution, then Nelder-Mead)."""

    generations: counted(200, "generations of differential evolution per stage") = 12
    population: counted(50, "population per variable") = 6
    seed: Annotated[int, Field(strict=True, ge=0, lt=2**31)] = 17
    #: Designs of the Pareto table (objective weights from all-impact to all-belt-speed).
    pareto_points: counted(11, "designs in the Pareto table") = 5
    #: Nelder-Mead evaluations per variable polishing each stage's best (the Pareto rows get 60 %
    #: of it): a smaller budget makes a quick search (the property tests), never a weaker check.
    polish_per_variable: counted(200, "Nelder-Mead evaluations per variable") = 20


class Design(_Section):
    """What ``chute design`` needs besides the conveyors and the material."""

    hood: Optional[DesignSurface] = None
    spoon: DesignSurface
    space: DesignSpace = DesignSpace()
    envelope: DesignEnvelope
    rules: DesignRules = DesignRules()
    objective: DesignObjective = DesignObjective()
    search: DesignSearch = DesignSearch()
# ---------------------------------------------------------------- end of design


class Case(_Section):
    """One transfer at one operating point."""

    #: Name of the case, shown in every output and report.
    name: Annotated[Text, Field(min_length=1, max_length=200)]
    #: One line shown under the name in the report.
    description: Optional[Text] = None
    material: Material
    #: Surface materials by name; the names reach DEM decks, so they are identifiers.
    liners: Annotated[dict[Identifier, Liner], Field(max_length=50)]
    environment: Environment = Environment()
    feed_conveyor: FeedConveyor
    hood: Optional[Hood] = None
    spoon: Optional[Spoon] = None
    receiving_conveyor: Optional[ReceivingConveyor] = None
    chute_flow: ChuteFlow = ChuteFlow()
    trajectory: Trajectory = Trajectory()
    dem: DEM = DEM()
    recordings: Annotated[list[Recording], Field(max_length=100)] = []
    #: Bench-test geometry for ``chute calibrate`` (defaults: the paper's tests).
    calibration: Calibration = Calibration()
    #: The brief of ``chute design`` (docs/design.md); other commands ignore it.
    design: Optional[Design] = None

    _source: Optional[str] = PrivateAttr(default=None)

    @property
    def source(self) -> Optional[str]:
        """Path of the file the case was read from (``None`` when built in code)."""
        return self._source

    def liner(self, name: str) -> Liner:
        return self.liners[name]

    @property
    def receiving_belt_width_m(self) -> Optional[float]:
        """Width of the receiving belt's surface [m]: as stated, else the widest of the feed belt and the chutes."""
        rc = self.receiving_conveyor
        if rc is None:
            return None
        if rc.belt_width_m is not None:
            return rc.belt_width_m
        return max([self.feed_conveyor.belt_width_m] + [a.width_m for a in (self.hood, self.spoon) if a is not None])

    def skirts_x_m(self) -> Optional[tuple[float, float]]:
        """Where the skirt boards start and end, as x in the pulley frame [m] (None without skirts).

        The start is ``from_x_m``, else SKIRT_UPSTREAM_M before the last chute's exit (the
        pulley centre without chutes); the end is ``length_m`` further along the belt.
        """
        rc = self.receiving_conveyor
        if rc is None or rc.skirts is None:
            return None
        sk = rc.skirts
        if sk.from_x_m is not None:
            start = sk.from_x_m
        else:
            last = self.spoon if self.spoon is not None else self.hood
            start = (last.exit_point()[0] if last is not None else 0.0) - SKIRT_UPSTREAM_M
        return start, start + sk.length_m * math.cos(math.radians(rc.inclination_deg))
