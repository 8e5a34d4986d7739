# The slump test of the calibration-recovery study (benchmarks/calibration_recovery.py,
# docs/calibration.md#recovery): the paper's tube (64 x 184 mm) with the pellets as 10 mm
# spheres (6.4 diameters across the tube; about 630 particles), lifted at 0.3 m/s.  The
# smallest slump that still tells rolling frictions apart on this shared 2-core machine
# (a run takes well under a minute); a study of the procedure, not of the pellets.
name: Calibration recovery - slump, 10 mm spheres
description: slump test of the calibration-recovery study (10 mm spheres in the paper's 64 x 184 mm tube)
material:
  particle_diameter_m: 0.00465      # Table 1: equivalent volume diameter (50 particles)
  particle_density_kgm3: 919.2      # Table 1
  bulk_density_kgm3: 514.5          # Table 1: loose-poured (the tube is filled to this density)
  sphericity: 0.873                 # Table 1
  restitution: 0.65                 # Table 1: average
  particle_friction: 0.222          # section 6.3 / Table 3 test 2
  restraint: 0.8                    # the prior (section 5.3's 80 %); not used once material.rolling_friction is set
  terminal_velocity_mps: 6.675      # Table 1: "based on sphericity"
  youngs_modulus_pa: 5.0e6          # DEM only: reduced modulus, common practice (not from the paper)
  poisson_ratio: 0.3                # DEM only: not from the paper
liners:
  polystone: {wall_friction: 0.282}   # Table 1: 15.75 deg wall friction angle, tan(15.75) = 0.282
  belt: {wall_friction: 0.48}         # Table 1: 25.7 deg on smooth 3 mm Aerobelt, tan(25.7) = 0.481
  acrylic: {wall_friction: 0.346}     # Table 1: 19.1 deg on 6 mm acrylic, tan(19.1) = 0.346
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
receiving_conveyor:
  belt_speed_mps: 2.0
  inclination_deg: 0                # straight-through conveying
  surface_z_m: -1.3                 # not stated; plausible
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
  hood_entry: {theta_deg: 47, speed_mps: 2.15}   # section 5.2 and Table 2: measured impact
dem:                                # coarse: 10 mm spheres for the 4.65 mm pellets
  particle_diameter_m: 0.010
  timestep_fraction: 0.15
calibration:
  slump:
    tube_inner_diameter_m: 0.064
    tube_length_m: 0.184            # section 2.1.1: "L=184mm"
    lift_speed_mps: 0.3             # faster than the paper's "slowly lifted": a shorter run
    tube_liner: acrylic
    surface_liner: belt
    surface_size_m: 0.5
    fill_time_s: 0.4
    duration_s: 1.4
    dump_interval_s: 0.025
