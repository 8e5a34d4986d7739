# The observation-model nulls of issue 18 (docs/observation-model.md): the smoke DEM set-up of
# cases/diagnose/smoke_transfer.yaml with the hood and spoon removed, as the paper's rig was for
# its trajectory photographs (section 4.1): the stream falls freely onto the receiving belt.
# The variants next to it change only how the stream is fed (dem.insertion, dem.feed_length_m)
# or conceal a belt slip; recordings are written by `chute synth --dem-from`.
# THIS VARIANT, fresh pre-registered set (cases/observe/results/fresh_preregistration.md): dropped onto a 0.9 m feed belt, insertion seed 350000 (a null)
#
name: Observation nulls - UOW trajectory, 2 m/s, 5 t/h, coarse DEM
description: the hoodless smoke DEM trajectory (section 4.1 - hood and spoon removed), for the observation-model nulls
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
receiving_conveyor:
  belt_speed_mps: 2.0
  inclination_deg: 0                # straight-through conveying; the 23 deg incline starts later
  surface_z_m: -0.8                 # hoodless: the interception hopper of section 4.1, height chosen
  liner: belt
chute_flow:
  k_v: 0.4                          # section 5.2: estimate used by the paper
dem:                                # a smoke run: coarse, short, not a result
  particle_diameter_m: 0.010        # 10 mm spheres instead of 4.65 mm: 10x fewer particles
  feed_length_m: 0.9
  receiving_length_m: 0.3
  duration_s: 1.8
  dump_interval_s: 0.02
  timestep_fraction: 0.15
  insertion: drop
  seed: 350000

