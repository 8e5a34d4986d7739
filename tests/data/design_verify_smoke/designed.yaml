# Designed by chute design 0.1.0 from cases/design/uow_rig_verify_smoke.yaml: every rule kept at every operating point.
# Operating points: 3 m/s, 5 t/h; checks per point in checks.csv, the trade-off in pareto.csv.
# The smallest real run of chute design --verify-dem (docs/design.md):
#   chute design cases/design/uow_rig_verify_smoke.yaml --out out/verify --verify-dem
# one operating point and the smoke case's coarse 10 mm spheres for 2 s: it shows the
# machinery end to end, it is not a result.  Otherwise cases/design/uow_rig.yaml: the rig of
# cases/uow_hood_2mps_*.yaml with its shipped hood and spoon, kept here so that the design
# is checked side by side with them over the same envelope.
# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 2 m/s, 5 t/h, hood recorded by high-speed video
# (the paper's Table 2).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW rig, design verified in a DEM smoke run (3 m/s, 5 t/h)
description: chute design brief - the rig of Hastie, Grima & Wypych (2008) over its belt speeds and feed rates
material:
  particle_diameter_m: 0.00465      # Table 1: equivalent volume diameter (50 particles)
  particle_density_kgm3: 919.2      # Table 1
  bulk_density_kgm3: 514.5          # Table 1: loose-poured
  sphericity: 0.873                 # Table 1
  restitution: 0.65                 # Table 1: average
  particle_friction: 0.222          # section 6.3: wall yield locus on a polyethylene sheet
  restraint: 0.8                    # section 5.3: 80 % restraint chosen for the hood DEM runs
  terminal_velocity_mps: 6.675      # Table 1: "based on sphericity"
  youngs_modulus_pa: 5.0e6          # DEM only: reduced modulus, common practice (not from the paper)
  poisson_ratio: 0.3                # DEM only: not from the paper
liners:
  polystone: {wall_friction: 0.282}   # Table 1: 15.75 deg wall friction angle, tan(15.75) = 0.282
  belt: {wall_friction: 0.48}         # Table 1: 25.7 deg on smooth 3 mm Aerobelt, tan(25.7) = 0.481
feed_conveyor:
  belt_speed_mps: 3.0    # the envelope's top point (chute design writes the case there)
  feed_rate_tph: 5.0    # the envelope's top point (chute design writes the case there)
  belt_width_m: 0.3                 # not stated in the paper; plausible for the 4.5 m rig conveyor
  inclination_deg: 5                # section 3: first conveyor inclined at 5 deg
  pulley_diameter_m: 0.3            # section 4.2: below Dunlop's 312 mm limit, so 300 mm assumed
  belt_thickness_m: 0.006           # not stated; plausible
  trough_angle_deg: 0               # "smooth belt" on the feed conveyor; taken as flat
  surcharge_angle_deg: 20           # not stated; CEMA's usual value for free-flowing pellets
  liner: belt
receiving_conveyor:
  belt_speed_mps: 3.0    # at the envelope's top point
  inclination_deg: 0                # straight-through conveying; the 23 deg incline starts later
  surface_z_m: -1.3                 # not stated; plausible
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
design:
  hood: {liner: polystone, width_m: 0.3, radius_min_m: 0.2, radius_max_m: 1.5}   # theta_end 0: leaves vertical
  spoon: {liner: polystone, width_m: 0.3, radius_min_m: 0.2, radius_max_m: 1.5}
  space: {x_min_m: -0.6, x_max_m: 1.8, z_min_m: -1.3, z_max_m: 0.4}   # not stated: the rig's frame, about
  envelope:
    belt_speeds_mps: [3.0]
    feed_rates_tph: [5]
    receiving_follows_feed: false   # the receiving belt runs at receiving_conveyor.belt_speed_mps throughout
  search: {generations: 10, population: 6, pareto_points: 2}
dem:                                # a smoke run: coarse, short, not a result (as cases/smoke_hood.yaml)
  particle_diameter_m: 0.010
  feed_length_m: 0.3
  receiving_length_m: 0.3
  duration_s: 2.0                   # the stream reaches the spoon's exit later than the hood's
  dump_interval_s: 0.02
hood:                               # designed (chute design; docs/design.md)
  centre_m: [1.3067755143795468, -0.9705035126380548]   # the envelope's middle (3 m/s, 5 t/h) meets the hood 0.484 s after discharge at 0.5 deg (hood_impact_angle <= 20: worst 0.476 against 20 at 3 m/s, 5 t/h)
  radius_m: 0.20000000000000012                  # searched in [0.2, 1.5]; hood_contact (v^2 >= g R sin theta): worst 11.7 against 0 at 3 m/s, 5 t/h
  theta_start_deg: 34.46749914103888          # up to 10 deg above the envelope's highest impact, not behind a stream's entry
  theta_end_deg: 0.0              # design.hood.theta_end_deg
  width_m: 0.3                    # design.hood.width_m; hood_thin_stream: worst 0.037 against 0.25 at 3 m/s, 5 t/h
  liner: polystone                   # design.hood.liner
spoon:                              # designed (chute design; docs/design.md)
  centre_m: [1.6978888489068802, -1.0092866124090247]   # the envelope's middle meets the spoon 0.020 s after leaving the hood at 17.1 deg (spoon_impact_angle <= 20: worst 17.1 against 20 at 3 m/s, 5 t/h; spoon_bounce: worst 10 against 10 at 3 m/s, 5 t/h)
  radius_m: 0.2                  # searched in [0.2, 1.5]
  theta_start_deg: 7.1440492906431885          # up to 10 deg before the envelope's lowest impact, not behind a stream's entry
  theta_end_deg: 90.0            # exit_vs_belt_speed within +-10 %: worst 0.0555 against 0.1 at 3 m/s, 5 t/h; landing_angle: worst 22.8 against 30 at 3 m/s, 5 t/h
  width_m: 0.3                    # design.spoon.width_m; spoon_thin_stream: worst 0.056 against 0.25 at 3 m/s, 5 t/h
  liner: polystone                   # design.spoon.liner
