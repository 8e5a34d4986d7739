# The University of Wollongong transfer rig of Hastie, Grima & Wypych (2008):
# polyethylene pellets, feed belt at 2 m/s, 28 t/h, hood recorded by high-speed video
# (the paper's Table 2).  Where the paper gives no dimension, the value below is a
# plausible choice and its comment says so.
name: UOW hood, 2 m/s, 28 t/h, DEM Table 3 test 2, coarse-grained k = 3
description: Hastie, Grima & Wypych (2008), section 5 - hood at 2 m/s and 28 t/h against Table 2
material:
  particle_diameter_m: 0.00465      # Table 1: equivalent volume diameter (50 particles)
  particle_density_kgm3: 919.2      # Table 1
  bulk_density_kgm3: 514.5          # Table 1: loose-poured
  sphericity: 0.873                 # Table 1
  restitution: 0.65                 # Table 1: average
  particle_friction: 0.222            # Table 3, test 2
  restraint: 0.8                    # Table 3, test 2
  terminal_velocity_mps: 6.675      # Table 1: "based on sphericity"
  youngs_modulus_pa: 5.0e6          # DEM only: reduced modulus, common practice (not from the paper)
  poisson_ratio: 0.3                # DEM only: not from the paper
liners:
  polystone: {wall_friction: 0.282}   # Table 3, test 2
  belt: {wall_friction: 0.48}         # Table 1: 25.7 deg on smooth 3 mm Aerobelt, tan(25.7) = 0.481
feed_conveyor:
  belt_speed_mps: 2.0
  feed_rate_tph: 28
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
# no spoon: Table 3 studies the hood
receiving_conveyor:
  belt_speed_mps: 2.0
  inclination_deg: 0                # straight-through conveying; the 23 deg incline starts later
  surface_z_m: -1.3                 # not stated; plausible
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
dem:                                # Table 3 run settings (chute's choice; the paper's are not stated)
  coarse_graining: 3                # parcels 3 x 4.65 mm; validated against the k = 1 run (docs/coarse-graining.md)
  feed_length_m: 0.3
  receiving_length_m: 0.3
  duration_s: 1.3
  dump_interval_s: 0.02
  timestep_fraction: 0.15
recordings:
  - {zone: hood, file: ../recordings/uow_hood_2mps_28tph.csv, label: "Table 2, 28 t/h"}
