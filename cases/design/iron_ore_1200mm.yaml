# The industrial example of issue 17: iron ore off a 1200 mm belt troughed at 35 deg, 4.5 m/s,
# 2500 t/h, 1 m pulley, onto an in-line receiving belt 4 m below.  A design brief:
#   chute design cases/design/iron_ore_1200mm.yaml --out out/iron_ore
# Material values are typical of a lump iron ore (not measured for this case): replace them with
# the bench tests of the ore in hand before building anything.
name: Iron ore, 1200 mm belt at 4.5 m/s, 2500 t/h
description: chute design brief - hood and spoon for 1000-2500 t/h at 4.5 m/s onto an in-line belt
material:
  particle_diameter_m: 0.025        # typical lump ore top size 32 mm; mean about 25 mm (assumed)
  particle_density_kgm3: 4500       # haematite-rich lump (assumed)
  bulk_density_kgm3: 2400           # typical loose bulk density of lump iron ore (assumed)
  sphericity: 0.7                   # angular lumps (assumed)
  restitution: 0.3                  # ore on steel, typical of drop tests (assumed)
  particle_friction: 0.6            # assumed
liners:
  ceramic: {wall_friction: 0.45}    # ceramic-tile chute liner against ore (assumed; 24 deg)
  belt: {wall_friction: 0.6}        # rubber belt against ore (assumed)
feed_conveyor:
  belt_speed_mps: 4.5
  feed_rate_tph: 2500
  belt_width_m: 1.2
  inclination_deg: 0
  pulley_diameter_m: 1.0
  belt_thickness_m: 0.02            # a steel-cord belt, about 20 mm (assumed)
  trough_angle_deg: 35
  surcharge_angle_deg: 20           # CEMA's usual surcharge for a free-flowing ore
  liner: belt
receiving_conveyor:
  belt_speed_mps: 4.5               # in line with the feed belt, same speed
  inclination_deg: 0
  surface_z_m: -4.0                 # 4 m below the head pulley's centre (assumed layout)
  liner: belt
chute_flow:
  k_v: 0.4                          # Roberts' usual 0.4-0.6; the paper's estimate
design:
  hood: {liner: ceramic, width_m: 1.2, radius_min_m: 0.5, radius_max_m: 5.0}     # leaves vertical (theta_end 0)
  spoon: {liner: ceramic, width_m: 1.0, radius_min_m: 0.5, radius_max_m: 5.0}
  space: {x_min_m: -2.0, x_max_m: 7.0, z_min_m: -4.0, z_max_m: 2.0}
  envelope:
    belt_speeds_mps: [4.5]
    feed_rates_tph: [1000, 2500]    # turned down to 40 % and the design rate
