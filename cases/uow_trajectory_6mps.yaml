# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 6 m/s, 35 t/h, free trajectory
# (the paper's section 4: trajectories with hood and spoon removed).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW trajectory, 6 m/s, 35 t/h
description: Hastie, Grima & Wypych (2008), section 4 - trajectory at 6 m/s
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
  belt_speed_mps: 6
  feed_rate_tph: 35  # section 4.1: about 35 t/h at 5-7 m/s (the feed valve's limit)
  belt_width_m: 0.3                 # not stated in the paper; plausible for the 4.5 m rig conveyor
  inclination_deg: 5                # section 3: first conveyor inclined at 5 deg
  pulley_diameter_m: 0.3            # section 4.2: below Dunlop's 312 mm limit, so 300 mm assumed
  belt_thickness_m: 0.006           # not stated; plausible
  trough_angle_deg: 0               # "smooth belt" on the feed conveyor; taken as flat
  surcharge_angle_deg: 20           # not stated; CEMA's usual value for free-flowing pellets
  liner: belt
trajectory:
  z_end_m: -1.3                     # the receiving conveyor's level in the hood case
# Figure 7 (the measured trajectories) is printed only as a plot, without numbers, and the figure
# is not in the project's reference copy of the paper: chute ships no trajectory recording and
# digitises nothing.  How the rig took them is known (section 4.1), so this is how such a recording
# is described - uncomment it with a file digitised from Figure 7 or measured anew, and every
# simulation is read the same way (docs/observation-model.md):
# recordings:
#   - zone: trajectory
#     file: recordings/uow_trajectory_6mps_figure7.csv   # x_m,z_lower_m,z_upper_m [m] (not shipped)
#     label: "Figure 7"
#     method:
#       kind: grid_envelope        # hood and spoon removed, the stream photographed against a grid
#       grid_spacing_m: 0.1        # "a 100mm square grid ... positioned behind the trajectory stream"
#       photographs: 3             # not stated: "photos of small regions" (a few per region assumed)
#       station_spacing_m: 0.025   # not stated: read every quarter grid square
#       reading_resolution_m: 0.01 # not stated: a tenth of a grid square, read by eye
#       reads: edge                # a photograph shows the pellets' outline
