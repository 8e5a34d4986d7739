# Benchmark case of issue 11 (`make bench`): a 5 mm, 2 t/h transfer through hood, spoon and
# free trajectory, 2 s simulated; the smoke transfer of cases/diagnose/smoke_transfer.yaml
# (the UOW rig at 2 m/s) with 5 mm spheres and the spoons' feed rate of Table 4.
name: Bench - UOW transfer, 2 m/s, 2 t/h, 5 mm spheres
description: the DEM benchmark transfer of issue 11 (hood, spoon, trajectory; 2 s)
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
  feed_rate_tph: 2                  # Table 4: the spoon tests ran at 2 t/h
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
dem:                                # a benchmark, not a result
  particle_diameter_m: 0.005        # 5 mm spheres (issue 11's benchmark)
  feed_length_m: 0.3
  receiving_length_m: 0.3
  duration_s: 2.0
  dump_interval_s: 0.02
  timestep_fraction: 0.15
  liner_maps: false                 # hood, spoon and trajectory tables only: no liner stress/wear or contact dumps (-15 % engine CPU, docs/benchmarks-dem.md)
