# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 2 m/s, 5 t/h, hood recorded by high-speed video
# (the paper's Table 2).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW spoon, 3 m/s, 2 t/h, Phi 9.5 deg (3mps_A), DEM coarse-grained k = 1.5
description: Hastie, Grima & Wypych (2008), section 6 and Table 4 - spoon at 3 m/s, 2 t/h, Phi = 9.5 deg; spoon placed on chute's stream 8 deg past Phi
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
  belt_speed_mps: 3
  feed_rate_tph: 2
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
spoon:                              # Table 4: Phi = 9.5 deg; radius and centre not stated:
  centre_m: [0.8869, -0.6601]          # placed on chute's stream 8 deg past the start (docs/design.md, the rig's spoons)
  radius_m: 0.5
  theta_start_deg: 9.5
  theta_end_deg: 80
  width_m: 0.3
  converging: {from_theta_deg: 55, exit_width_m: 0.2}   # Figure 13 shows a converging exit; sizes assumed
  liner: polystone
receiving_conveyor:
  belt_speed_mps: 3
  inclination_deg: 0                # straight-through conveying; the 23 deg incline starts later
  surface_z_m: -1.3                 # not stated; plausible
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
  # entries computed from the trajectory (the paper gives none for the spoon runs)
dem:                                # the spoon sweep's DEM settings (docs/liners.md, spoons A, B, C)
  coarse_graining: 1.5              # the largest k validated on a thin stream (the hood at 5 t/h, docs/coarse-graining.md)
  feed_length_m: 0.3
  receiving_length_m: 0.4
  duration_s: 1.6
  dump_interval_s: 0.02
  timestep_fraction: 0.15
# Figure 14 (the spoon's recorded velocities) is printed only as a plot: no recordings.
