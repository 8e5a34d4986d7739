name: UOW hood, 2 m/s, 5 t/h
description: Hastie, Grima & Wypych (2008), section 5 - hood at 2 m/s and 5 t/h against
  Table 2
material:
  particle_diameter_m: 0.00465
  particle_density_kgm3: 919.2
  bulk_density_kgm3: 514.5
  sphericity: 0.873
  restitution: 0.65
  particle_friction: 0.222
  restraint: 0.8
  terminal_velocity_mps: 6.675
  youngs_modulus_pa: 5.0e6
  poisson_ratio: 0.3
liners:
  polystone:
    wall_friction: 0.282
  belt:
    wall_friction: 0.48
feed_conveyor:
  belt_speed_mps: 2.0
  feed_rate_tph: 5
  belt_width_m: 0.3
  inclination_deg: 5
  pulley_diameter_m: 0.3
  belt_thickness_m: 0.006
  trough_angle_deg: 0
  surcharge_angle_deg: 20
  liner: belt
hood:
  centre_m:
  - -0.25
  - -0.36
  radius_m: 0.66
  theta_start_deg: 70
  theta_end_deg: 0
  width_m: 0.3
  liner: polystone
spoon:
  centre_m:
  - 3.0
  - -0.615
  radius_m: 0.5
  theta_start_deg: 15
  theta_end_deg: 80
  width_m: 0.3
  converging:
    from_theta_deg: 55
    exit_width_m: 0.2
  liner: polystone
receiving_conveyor:
  belt_speed_mps: 2.0
  inclination_deg: 0
  surface_z_m: -1.3
  liner: belt
chute_flow:
  k_v: 0.4
  hood_entry:
    theta_deg: 47
    speed_mps: 2.15
recordings:
- zone: hood
  file: recordings/table2_5tph.csv
