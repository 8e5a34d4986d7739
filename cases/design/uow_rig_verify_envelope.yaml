# The verification brief (cases/design/uow_rig_verify.yaml) over the rig's whole feed-rate range, 5 and
# 28 t/h, so that --verify-dem runs all four corners (docs/design.md, "The whole envelope in DEM"):
#   chute design cases/design/uow_rig_verify_envelope.yaml --out out/verify_envelope --verify-dem --np 1
# Changed from that brief: design.envelope.feed_rates_tph [5] -> [5, 28], and a larger search
# (40 generations of 10 instead of 15 of 6: with the smaller one no design kept every rule over
# both rates: landing 30.3 deg against 30, and the spoon's bounce).  Everything else as there:
#   chute design cases/design/uow_rig_verify.yaml --out out/verify --verify-dem --np 1
# the rig's pellets at both of its belt speeds (2 and 3 m/s) at 5 t/h, run coarse-grained at
# k = 1.5 (7 mm parcels: the largest validated k keeping the 5 t/h burden 1.5 parcels deep at both
# speeds, docs/coarse-graining.md).  As a designer would lay out the receiving end: a 0.6 m
# receiving belt with skirt boards 0.3 m apart under the spoon's 0.2 m converging exit (the
# smoke brief's 0.3 m belt without skirts lost 20-45 % of its mass beside the belt), a
# clearance of 8 mm (one 7 mm parcel and a little: parcels ride proud of the pellets' burden),
# and a hood that turns the stream onto the spoon rather than dropping it down the spoon's lip:
# its end angle is chute's between 10 and 35 deg (with the hood ending vertical, 0 deg, the
# design put the spoon's lip 8-13 mm inside the model's 3 mm stream, and in DEM part of the
# 2-3 parcel deep stream fell behind the spoon: 7.8 % of the mass lost, docs/design.md).
# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 2 m/s, 5 t/h, hood recorded by high-speed video
# (the paper's Table 2).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW rig, design verified in DEM over its envelope (2 and 3 m/s, 5 and 28 t/h)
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
  belt_width_m: 0.6                 # design brief: wider than the feed belt, as a receiving belt under a chute usually is
  skirts: {spacing_m: 0.3, height_m: 0.15, length_m: 1.4, liner: polystone}   # 1.5 x the spoon's 0.2 m exit apart, past the landing
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
design:
  hood: {liner: polystone, width_m: 0.3, radius_min_m: 0.2, radius_max_m: 1.5,
         theta_end_deg: 10, theta_end_max_deg: 35}   # the stream leaves the hood moving forward, onto the spoon
  spoon: {liner: polystone, width_m: 0.3, radius_min_m: 0.2, radius_max_m: 1.5,
          converging_exit_width_m: 0.2}   # the rig's Figure 13 taper: the stream lands between the skirts
  space: {x_min_m: -0.6, x_max_m: 1.8, z_min_m: -1.3, z_max_m: 0.4}   # not stated: the rig's frame, about
  envelope:
    belt_speeds_mps: [2.0, 3.0]
    feed_rates_tph: [5, 28]
    receiving_follows_feed: false   # the receiving belt runs at receiving_conveyor.belt_speed_mps throughout
  rules: {min_clearance_m: 0.008}   # one 7 mm parcel (k = 1.5) and a little: parcels ride proud of the pellets' burden
  search: {generations: 40, population: 10, pareto_points: 2}
dem:                                # k = 1.5 is chosen by --verify-dem (docs/design.md); short lengths keep it cheap
  feed_length_m: 0.3
  receiving_length_m: 1.0           # past the spoon's exit: the stream lands about 0.6 m past it
  duration_s: 2.5                   # the stream reaches the receiving belt after about 1.2 s
  dump_interval_s: 0.02
