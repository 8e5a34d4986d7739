"""Bench-scale DEM calibration (the paper's slump and hopper tests) and parameter sweeps."""
