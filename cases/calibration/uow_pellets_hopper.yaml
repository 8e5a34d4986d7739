# The hopper test of Hastie, Grima & Wypych (2008), section 2.1.2, for the polyethylene
# pellets of the UOW rig: "a small acrylic hopper was produced, with the hopper outlet
# positioned 75mm above a flat section of conveyor belt. The hopper was filled with
# material and then allowed to form a heap on the conveyor belt."  The paper calibrated
# restraint from 0 % and 100 % runs "under dynamic conditions": "an overall restraint of
# 88%", confirming run "an averaged error of 5.2%".  Only the outlet height is given; the
# hopper's other dimensions below are chute's plausible choices.
#
#   chute calibrate hopper cases/calibration/uow_pellets_hopper.yaml \
#       --measured cases/calibration/uow_pellets_hopper_measured.csv --out out/calibrate_hopper
#
# The rest of the case is the paper's hood at 2 m/s, 5 t/h (Table 3's hood-only model), so
# the calibrated case written by chute runs the transfer as it stands.
name: UOW pellets, hopper test
description: Hastie, Grima & Wypych (2008), section 2.1.2 - hopper test calibration of restraint
material:
  particle_diameter_m: 0.00465      # Table 1: equivalent volume diameter (50 particles)
  particle_density_kgm3: 919.2      # Table 1
  bulk_density_kgm3: 514.5          # Table 1: loose-poured (the hopper is filled to this density)
  sphericity: 0.873                 # Table 1
  restitution: 0.65                 # Table 1: average
  particle_friction: 0.222          # section 6.3 / Table 3 test 2
  restraint: 0.8                    # the prior (section 5.3's 80 %); chute calibrate brackets it with 0 and 1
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
dem:
  # Coarser than the pellets (6 mm instead of 4.65 mm spheres, 2.2x fewer particles, a
  # 1.3x longer step): a full-size slump run would take about 13 min on this shared 2-core
  # machine, the 6 mm hopper runs took 2.7-4.3 min.  The outlet is 6.7 particle diameters wide
  # (8.6 at full size).  Delete this line for the full-size calibration.
  particle_diameter_m: 0.006
  timestep_fraction: 0.15
calibration:
  hopper:
    outlet_height_m: 0.075          # section 2.1.2: "outlet positioned 75mm above a flat section of conveyor belt"
    outlet_diameter_m: 0.04         # not stated; 8.6 pellet diameters, clear of arching (Beverloo: about 1 s to empty)
    top_diameter_m: 0.12            # not stated; a "small" hopper holding about 0.19 kg at bulk density
    half_angle_deg: 30              # not stated; a cone steep enough for mass flow on acrylic (19.1 deg wall friction)
    hopper_liner: acrylic           # section 2.1.2: "a small acrylic hopper"
    surface_liner: belt             # section 2.1.2: "a flat section of conveyor belt"
    gate_speed_mps: 0.5             # not stated; a slide gate pulled by hand
    surface_size_m: 0.6             # modelled piece of belt; not a dimension of the rig
    fill_time_s: 0.4                # time for the poured fill to settle (chute's choice)
    duration_s: 1.6                 # simulated from the gate's opening (chute's choice)
    dump_interval_s: 0.02
