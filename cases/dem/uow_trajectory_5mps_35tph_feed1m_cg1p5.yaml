# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 5 m/s, 35 t/h, free trajectory
# (the paper's section 4: trajectories with hood and spoon removed).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW trajectory, 5 m/s, 35 t/h, DEM, 1 m of feed belt, coarse-grained k = 1.5
description: Hastie, Grima & Wypych (2008), section 4 - trajectory at 5 m/s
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
  belt_speed_mps: 5
  feed_rate_tph: 35  # section 4.1: about 35 t/h at 5-7 m/s (the feed valve's limit)
  belt_width_m: 0.3                 # not stated in the paper; plausible for the 4.5 m rig conveyor
  inclination_deg: 5                # section 3: first conveyor inclined at 5 deg
  pulley_diameter_m: 0.3            # section 4.2: below Dunlop's 312 mm limit, so 300 mm assumed
  belt_thickness_m: 0.006           # not stated; plausible
  trough_angle_deg: 0               # "smooth belt" on the feed conveyor; taken as flat
  surcharge_angle_deg: 20           # not stated; CEMA's usual value for free-flowing pellets
  liner: belt
receiving_conveyor:                 # the stream lands on a belt at the hood case's level
  belt_speed_mps: 5
  surface_z_m: -1.3
  liner: belt
trajectory:
  z_end_m: -1.3                     # the receiving conveyor's level in the hood case
dem:                                # what the paper's DEM package could not run: both streams at 35 t/h
  coarse_graining: 1.5              # parcels 1.5 x 4.65 mm (docs/coarse-graining.md)
  feed_length_m: 1.0                # long enough for the inserted particles to settle on the belt (issue 11)
  receiving_length_m: 0.2
  duration_s: 1.0
  dump_interval_s: 0.01
  timestep_fraction: 0.15
# Figure 7 (the measured trajectories) is printed only as a plot: no recordings.
