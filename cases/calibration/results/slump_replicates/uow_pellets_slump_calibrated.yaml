# Written by chute calibrate slump from cases/calibration/uow_pellets_slump.yaml against cases/calibration/uow_pellets_slump_measured.csv:
# material.restraint = 0.698 (± 0.14, bracket 0.5, 1);
# confirming run: average error 4.2 %.
# Details: cases/calibration/results/slump_replicates/calibration.json
name: UOW pellets, slump test
description: Hastie, Grima & Wypych (2008), section 2.1.1 - slump test calibration
  of restraint
material:
  particle_diameter_m: 0.00465
  particle_density_kgm3: 919.2
  bulk_density_kgm3: 514.5
  sphericity: 0.873
  restitution: 0.65
  particle_friction: 0.222
  restraint: 0.698
  terminal_velocity_mps: 6.675
liners:
  polystone:
    wall_friction: 0.282
  belt:
    wall_friction: 0.48
  acrylic:
    wall_friction: 0.346
feed_conveyor:
  belt_speed_mps: 2.0
  feed_rate_tph: 5.0
  belt_width_m: 0.3
  inclination_deg: 5.0
  pulley_diameter_m: 0.3
  belt_thickness_m: 0.006
  liner: belt
hood:
  centre_m:
  - -0.25
  - -0.36
  radius_m: 0.66
  theta_start_deg: 70.0
  theta_end_deg: 0.0
  width_m: 0.3
  liner: polystone
receiving_conveyor:
  belt_speed_mps: 2.0
  surface_z_m: -1.3
  liner: belt
chute_flow:
  hood_entry:
    theta_deg: 47.0
    speed_mps: 2.15
dem:
  particle_diameter_m: 0.006
calibration:
  slump:
    fill_time_s: 0.5
    duration_s: 1.4
