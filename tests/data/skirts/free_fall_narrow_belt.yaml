# The skirt test's case (tests/dem/test_skirts.py): the paper's pellets as 10 mm spheres fall
# freely from a 100 mm feed belt at 2 m/s, 2 t/h, 0.6 m onto a 120 mm receiving belt, where
# they bounce (restitution 0.65) and a third of them leave the belt's sides.  The test runs it
# as it is and with skirt boards 90 mm apart (receiving_conveyor.skirts, added by the test).
name: skirt test - free fall onto a narrow belt
description: spill with and without skirt boards (tests/dem/test_skirts.py); coarse, short, not a result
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
  polystone: {wall_friction: 0.282}
  belt: {wall_friction: 0.48}
feed_conveyor:
  belt_speed_mps: 2.0
  feed_rate_tph: 2
  belt_width_m: 0.1
  inclination_deg: 5
  pulley_diameter_m: 0.3
  belt_thickness_m: 0.006
  liner: belt
receiving_conveyor:
  belt_speed_mps: 2.0
  surface_z_m: -0.6
  belt_width_m: 0.12
  liner: belt
dem:
  particle_diameter_m: 0.01
  feed_length_m: 0.3
  receiving_length_m: 0.4
  duration_s: 0.8
  dump_interval_s: 0.02
  timestep_fraction: 0.15
