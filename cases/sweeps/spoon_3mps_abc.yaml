# The paper's spoon positions at 3 m/s (section 6, Table 4): A (2 t/h, Phi = 9.5 deg),
# B (10 t/h, 19.5 deg), C (10 t/h, 6.5 deg), with the spoon centres of the shipped cases
# cases/uow_spoon_3mps_{A,B,C}.yaml.  Base case: cases/uow_spoon_3mps_A.yaml.
# For DEM (--model dem), the base case cases/dem/uow_spoon_3mps_A_cg1p5.yaml adds dem.coarse_graining: 1.5
# (validated on the hood at 5 t/h, docs/coarse-graining.md); its results are in docs/liners.md.
runs:
  - {run: A, feed_conveyor.feed_rate_tph: 2, spoon.centre_m: [0.8869, -0.6601], spoon.theta_start_deg: 9.5}
  - {run: B, feed_conveyor.feed_rate_tph: 10, spoon.centre_m: [0.8535, -0.5794], spoon.theta_start_deg: 19.5}
  - {run: C, feed_conveyor.feed_rate_tph: 10, spoon.centre_m: [0.8941, -0.685], spoon.theta_start_deg: 6.5}
