"""The streaming reduction (issue 11): the tables and the envelope accumulated frame by frame
agree with the exact statistics of every sample at once, on the dump frames recorded from a
real LIGGGHTS run of the smoke case (tests/data/smoke_run/README.md).

The two recorded frames (0.60 s and 1.20 s) are taken as the steady window
(``steady_from_s=0.5``), as in tests/analysis/test_synth.py.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from chutecli.analysis.binning import SpeedBins, bin_speeds
from chutecli.analysis.dem_reduce import (
    ENVELOPE_BIN_DIAMETERS,
    ENVELOPE_MIN_BIN_M,
    ENVELOPE_MIN_BIN_POINTS,
    ENVELOPE_PERCENTILES,
    ENVELOPE_Z_RESOLUTION_M,
    EnvelopeCounts,
    reduce_run,
)
from tests.analysis.test_synth import recorded_run_dir


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    return reduce_run(recorded_run_dir(tmp_path_factory.mktemp("recorded") / "run"), steady_from_s=0.5,
                      keep_samples=True)


def test_envelope_from_counts_is_within_half_a_cell_of_the_exact_percentiles(kept):
    """Per x bin, the 1st and 99th percentile of the kept free-stream points by np.percentile
    (the exact, in-memory definition) against the envelope the reduction read from its counts.
    Tolerance: half a z cell (ENVELOPE_Z_RESOLUTION_M / 2 = 0.125 mm), the bound of the
    method (each order statistic is taken at its cell's centre), plus float rounding."""
    fp, env = kept.free_points, kept.envelope
    assert env is not None and len(fp) > 200
    # a run recorded before coarse-graining: its particles are the physical ones
    width = max(ENVELOPE_BIN_DIAMETERS * max(kept.manifest.particle_diameters_m), ENVELOPE_MIN_BIN_M)
    offset = 0.0  # full-size particles: no parcel edge offset
    rows = []
    for b, g in fp.groupby(np.floor(fp.x_m / width).astype(int)):
        if len(g) >= ENVELOPE_MIN_BIN_POINTS:
            lo, hi = np.percentile(g.z_m, ENVELOPE_PERCENTILES)
            rows.append(((b + 0.5) * width, lo - offset, hi + offset))
    exact = np.array(rows)
    assert exact.shape[0] == env.x_m.size >= 4
    np.testing.assert_allclose(env.x_m, exact[:, 0], atol=1e-12)
    tol = ENVELOPE_Z_RESOLUTION_M / 2 + 1e-12
    assert np.max(np.abs(env.z_lower_m - exact[:, 1])) <= tol
    assert np.max(np.abs(env.z_upper_m - exact[:, 2])) <= tol


def test_the_streaming_result_does_not_depend_on_keeping_the_samples(kept, tmp_path):
    lean = reduce_run(recorded_run_dir(tmp_path / "run"), steady_from_s=0.5)
    assert lean.free_points is None and lean.layer_samples == {}
    np.testing.assert_array_equal(lean.envelope.z_upper_m, kept.envelope.z_upper_m)
    for zone in kept.tables:
        pd.testing.assert_frame_equal(lean.tables[zone].to_frame(), kept.tables[zone].to_frame())


def test_speed_bins_frame_by_frame_equal_binning_every_sample_at_once(kept):
    """The liner tables merged frame by frame (Chan et al.'s update) against bin_speeds of all
    samples in one batch: counts and extremes exactly, mean and standard deviation to 1e-12
    relative (summation order only)."""
    for zone, samples in kept.layer_samples.items():
        arc = kept.manifest.arcs[zone]
        theta_range = (arc.theta_start_deg, arc.theta_end_deg)
        streamed = SpeedBins()
        for _, frame in samples.groupby("t_s"):
            streamed.add(frame.theta_deg, frame.speed_mps)
        a = streamed.table(zone, theta_range_deg=theta_range).to_frame()
        b = bin_speeds(zone, samples.theta_deg, samples.speed_mps, theta_range_deg=theta_range).to_frame()
        assert samples.t_s.nunique() == 2 and len(a) >= 5
        pd.testing.assert_frame_equal(a, b, rtol=1e-12, atol=0)
        pd.testing.assert_frame_equal(a, kept.tables[zone].to_frame(), rtol=1e-12, atol=0)


def test_one_sample_bins_have_no_spread_and_empty_bins_no_rows():
    t = SpeedBins().add([44.0], [2.0]).add([], []).add([np.nan, 46.0], [1.0, 3.0]).table("hood")
    assert t.theta_deg.tolist() == [45.0] and t.n.tolist() == [2.0] and t.v_std_mps[0] == pytest.approx(np.std([2.0, 3.0], ddof=1))
    lone = SpeedBins().add([44.0], [2.0]).table("spoon")
    assert np.isnan(lone.v_std_mps[0]) and lone.v_min_mps[0] == lone.v_max_mps[0] == 2.0
    assert SpeedBins().table("hood").theta_deg.size == 0


def test_envelope_counts_memory_is_the_cells_not_the_points():
    """Adding the same frame of points again doubles the counts, not the cells."""
    rng = np.random.default_rng(1)
    x, z = rng.uniform(0, 0.1, 5000), rng.normal(-0.2, 0.01, 5000)
    counts = EnvelopeCounts(0.01)
    counts.add(x, z)
    cells = counts.n_cells
    for _ in range(5):
        counts.add(x, z)
    assert counts.n_cells == cells and counts.n_points == 30000
