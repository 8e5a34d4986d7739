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
  belt_speed_mps: 2.0
  feed_rate_tph: 5
  belt_width_m: 0.3                 # not stated in the paper; plausible for the 4.5 m rig conveyor
  inclination_deg: 5                # section 3: first conveyor inclined at 5 deg
  pulley_diameter_m: 0.3            # section 4.2: below Dunlop's 312 mm limit, so 300 mm assumed
  belt_thickness_m: 0.006           # not stated; plausible
  trough_angle_deg: 0               # "smooth belt" on the feed conveyor; taken as flat
  surcharge_angle_deg: 20           # not stated; CEMA's usual value for free-flowing pellets
  liner: belt
hood:                               # radius and centre not stated: chosen so that the computed
  centre_m: [-0.25, -0.36]          # trajectory meets the hood near the paper's theta_0 = 47 deg
  radius_m: 0.66
  theta_start_deg: 70
  theta_end_deg: 0
  width_m: 0.3                      # not stated; as wide as the belt
  liner: polystone                  # section 3: lined with 6 mm Polystone Ultra
spoon:                              # Table 4: Phi = 14.5 deg at 2 m/s; radius and centre not stated
  centre_m: [0.8703, -0.615]          # placed on chute's stream (docs/design.md, the rig's spoons)
  radius_m: 0.5
  theta_start_deg: 15
  theta_end_deg: 80
  width_m: 0.3
  converging: {from_theta_deg: 55, exit_width_m: 0.2}   # Figure 13 shows a converging exit; sizes assumed
  liner: polystone
receiving_conveyor:
  belt_speed_mps: 3.0               # design brief: a receiving belt at the envelope's top speed (see docs/design.md)
  inclination_deg: 0                # straight-through conveying; the 23 deg incline starts later
  surface_z_m: -1.3                 # not stated; plausible
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
design:
  hood: {liner: polystone, width_m: 0.3, radius_min_m: 0.2, radius_max_m: 1.5}   # theta_end 0: leaves vertical
  spoon: {liner: polystone, width_m: 0.3, radius_min_m: 0.2, radius_max_m: 1.5,
          converging_exit_width_m: 0.2}   # the rig's Figure 13 taper: the stream lands inside the 0.3 m belt
  space: {x_min_m: -0.6, x_max_m: 1.8, z_min_m: -1.3, z_max_m: 0.4}   # not stated: the rig's frame, about
  envelope:
    belt_speeds_mps: [3.0]
    feed_rates_tph: [5]
    receiving_follows_feed: false   # the receiving belt runs at receiving_conveyor.belt_speed_mps throughout
  rules: {min_clearance_m: 0.012}   # one of the run's 10 mm spheres and a little: they ride proud of the pellets' burden
  search: {generations: 15, population: 6, pareto_points: 2}
dem:                                # a smoke run: coarse, short, not a result (as cases/smoke_hood.yaml)
  particle_diameter_m: 0.010
  feed_length_m: 0.3
  receiving_length_m: 0.3
  duration_s: 2.0                   # the stream reaches the spoon's exit later than the hood's
  dump_interval_s: 0.02
