# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 2 m/s, 5 t/h, hood recorded by high-speed video
# (the paper's Table 2).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW hood, 2 m/s, 5 t/h
description: Hastie, Grima & Wypych (2008), section 5 - hood at 2 m/s and 5 t/h against Table 2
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
  belt_speed_mps: 2.0
  inclination_deg: 0                # straight-through conveying; the 23 deg incline starts later
  surface_z_m: -1.3                 # not stated; plausible
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
  hood_entry: {theta_deg: 47, speed_mps: 2.15}   # section 5.2 and Table 2: measured impact
recordings:
  - zone: hood
    file: recordings/uow_hood_2mps_5tph.csv
    label: "Table 2, 5 t/h"
    method:                         # how Table 2 was taken (section 5.1; docs/observation-model.md)
      kind: tracked_particles       # particles tracked manually (Image Pro Plus) on high-speed video
      layer: liner                  # the layer next to the Polystone liner (section 5.3: "along the boundary")
      count_per_bin: 20             # Table 2's N per 5 deg bin runs 8-31 (its median here; the n column is per bin)
      bin_width_deg: 5              # "at five degree increments"
      frame_rate_hz: 1000           # Redlake X3 MotionPro at 1000 frames per second
      frames_apart: 5               # not stated: a speed read over 5 frames (10-15 mm of travel at 2-3 m/s)
      position_error_m: 0.0005      # not stated: half a pixel of 1280 px over a ~1.3 m field of view
