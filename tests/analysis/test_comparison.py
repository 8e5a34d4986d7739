"""Alignment and scores of the comparison report (chutecli.analysis.comparison)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from chutecli.analysis.binning import bin_speeds, bin_tracks, track_velocities
from chutecli.analysis.compare import profile_errors
from chutecli.analysis.comparison import (
    PROFILE_ERROR_KEYS,
    RecordedTable,
    MethodProfile,
    align_envelope,
    align_velocity,
    compare_case,
    compare_operating_point,
    envelope_metrics,
    recorded_tables,
    velocity_metrics,
    with_equivalent_friction,
)
from chutecli.analysis.dem_tables import read_dem_results
from chutecli.errors import CaseError
from chutecli.geometry.arcs import arc_theta
from chutecli.predict.transfer import predict_flow
from chutecli.spec.loader import load_case
from chutecli.spec.recordings import LoadedRecording, load_recordings
from chutecli.tables import Envelope, Tracks, VelocityTable
from tests.conftest import HOOD_5TPH


def _hood_tracks(centre=(-0.25, -0.36), radius=0.66, n_tracks=12, seed=1) -> Tracks:
    """Tracks sliding round a hood arc at speeds growing towards the exit, with a little noise."""
    rng = np.random.default_rng(seed)
    ids, ts, xs, zs = [], [], [], []
    for k in range(n_tracks):
        t = np.arange(0.0, 0.35, 0.001)
        theta = np.radians(50.0 - k * 0.7) - (2.0 + 0.1 * k) * t / radius - 1.5 * t**2
        r = radius - 0.002 + 0.0005 * rng.standard_normal(t.size)
        ids.append(np.full(t.size, k))
        ts.append(t)
        xs.append(centre[0] + r * np.cos(theta))
        zs.append(centre[1] + r * np.sin(theta))
    return Tracks(np.concatenate(ids), np.concatenate(ts), np.concatenate(xs), np.concatenate(zs), source="synthetic")


def _same_table(a: VelocityTable, b: VelocityTable) -> None:
    pd.testing.assert_frame_equal(a.to_frame(), b.to_frame(), check_exact=True)


def test_binning_tracks_equals_binning_their_points_through_bin_speeds():
    """One code path: a track set binned by bin_tracks and the same points (central-difference
    speeds at their angles) binned by bin_speeds give identical tables, to the last bit."""
    centre = (-0.25, -0.36)
    tracks = _hood_tracks(centre)
    x, z, v = track_velocities(tracks)
    direct = bin_speeds("hood", arc_theta("hood", centre, x, z), v, theta_range_deg=(0, 70), source=tracks.source)
    via_tracks = bin_tracks("hood", centre, tracks, theta_range_deg=(0, 70))
    assert via_tracks.theta_deg.size >= 8
    _same_table(via_tracks, direct)


def test_raw_track_recordings_are_binned_on_the_arc_of_their_zone():
    case = load_case(HOOD_5TPH)
    tracks = _hood_tracks(case.hood.centre_m)
    rec = LoadedRecording(0, case.recordings[0].model_copy(update={"label": "video tracks"}), HOOD_5TPH, tracks)
    recorded, notes = recorded_tables(case, [rec])
    assert notes == [] and recorded[0].binned_from_tracks
    expected = bin_tracks("hood", case.hood.centre_m, tracks, theta_range_deg=(0, 70))
    _same_table(recorded[0].data, expected)


def test_velocity_metrics_by_hand():
    """Three bins, model 0.1 m/s fast everywhere on a linear profile: every figure by hand."""
    table = VelocityTable("hood", [40, 20, 0], [2.0, 2.5, 3.0], [1.8, 2.0, 2.9], [2.2, 3.0, 3.05],
                          [0.2, np.nan, np.nan], [16, 25, 4])
    m = velocity_metrics(align_velocity([0, 40], [3.1, 2.1], table), "hood")
    assert m["bins"] == 3
    assert m["bias_mps"] == pytest.approx(0.1) and m["rmse_mps"] == pytest.approx(0.1)
    assert m["exit_theta_deg"] == 0 and m["exit_error_pct"] == pytest.approx(100 * 0.1 / 3.0)
    assert m["share_inside_min_max"] == pytest.approx(2 / 3)  # 3.1 is above the exit bin's 3.05
    # z: v_std 0.2 / sqrt(16) = 0.05 -> 2; range/4 = 0.25 / sqrt(25) = 0.05 -> 2; 0.0375 / 2 -> 0.1 / 0.01875
    z = np.array([2.0, 2.0, 0.1 / (0.15 / 4 / 2)])
    assert m["z_rms"] == pytest.approx(math.sqrt(np.mean(z**2)))
    assert m["z_max_abs"] == pytest.approx(z.max())
    assert m["spread_source"] == "range/4+v_std"


def test_model_is_never_extrapolated():
    table = VelocityTable("spoon", [20, 40, 60], [2, 2, 2], [1, 1, 1], [3, 3, 3], None, [5, 5, 5])
    a = align_velocity([30, 70], [2.5, 2.5], table)
    assert np.isnan(a.v_model_mps[0]) and velocity_metrics(a, "spoon")["bins"] == 2
    assert velocity_metrics(a, "spoon")["exit_theta_deg"] == 60  # the spoon's exit is its largest θ
    assert velocity_metrics(align_velocity([80, 90], [1, 1], table), "spoon") == {"bins": 0}
    # no model, no residual; elsewhere the spread is range/4 = 0.5 m/s, standard error 0.5/sqrt(5)
    assert np.isnan(a.z[0]) and a.z[1:].tolist() == pytest.approx([0.5 / (0.5 / math.sqrt(5))] * 2)


def test_profile_errors_is_the_comparison_code_and_gives_the_papers_8_8_percent():
    """compare.profile_errors (chute flow's summary) and the report share one code path; with
    μ_E = 0.303 the hood exit is over-predicted by 8.7 % against the paper's 8.8 % (the hood
    radius 0.66 m is the case's rounding of the 0.65994 m that reproduces the paper, whence 0.1 %)."""
    case = load_case(HOOD_5TPH)
    recs = load_recordings(case)
    flow = predict_flow(with_equivalent_friction(case, 0.303), recordings=recs)
    table = recs[0].data
    full = velocity_metrics(align_velocity(flow.hood.theta_deg, flow.hood.v_mps, table), "hood")
    assert profile_errors(flow.hood, table) == {k: full[k] for k in PROFILE_ERROR_KEYS}
    assert full["exit_error_pct"] == pytest.approx(8.8, abs=0.15)
    # the report reads Roberts as Table 2 was taken (tracked particles: |v + e| is 0.1 % above v)
    observed = profile_errors(flow.hood, table, recs[0].method)
    assert recs[0].method.kind == "tracked_particles"
    assert 0 < observed["exit_error_pct"] - full["exit_error_pct"] < 0.2
    op = compare_operating_point(1, case, recs, [0.303, 0.551])
    rows = {r["method"]: r for r in op.comparison.rows}
    assert rows["Roberts, μE = 0.303"]["exit_error_pct"] == pytest.approx(observed["exit_error_pct"], rel=1e-12)
    # the paper fitted μE = 0.551 on its model's own line; read as tracked it is 0.1 % higher
    raw_551 = profile_errors(predict_flow(with_equivalent_friction(case, 0.551), recordings=recs).hood, table)
    assert abs(raw_551["exit_error_pct"]) < 0.1
    assert 0 < rows["Roberts, μE = 0.551"]["exit_error_pct"] - raw_551["exit_error_pct"] < 0.2
    assert rows["Roberts, μE by eq. 1 (case)"]["spread_source"] == "range/4"


def test_envelope_metrics_lower_and_upper_streams():
    env = Envelope([0.1, 0.2, 0.3], [-0.1, -0.2, -0.3], [0.0, -0.1, -0.2])
    lower = align_envelope([0.0, 0.4], [-0.05, -0.45], env, "lower")  # z = -0.05 - x
    m = envelope_metrics(lower)
    assert m["bins"] == 3 and m["bias_m"] == pytest.approx(-0.05) and m["rmse_m"] == pytest.approx(0.05)
    assert m["share_inside_min_max"] == 0.0 and m["last_x_m"] == 0.3
    upper = envelope_metrics(align_envelope([0.0, 0.4], [0.0, -0.4], env, "upper"))  # z = -x: inside
    assert upper["share_inside_min_max"] == 1.0 and upper["bias_m"] == pytest.approx(-0.1)


def test_trajectory_methods_are_scored_against_a_recorded_envelope():
    env = Envelope([0.1, 0.2], [-0.1, -0.2], [0.0, -0.1])
    rec = RecordedTable("trajectory", "rig envelope", "env.csv", env)
    m = MethodProfile("straight", "trajectory", {}, {"lower": ([0, 1], [0, -1]), "upper": ([0, 1], [0, -1])})
    c = compare_case("c", [rec], [m, MethodProfile("Roberts", "roberts", {"hood": ([0, 45], [2, 3])})])
    assert [(r["method"], r["stream"]) for r in c.rows] == [("straight", "lower"), ("straight", "upper")]
    assert c.rows[0]["share_inside_min_max"] == 1.0


def test_dem_result_directory_errors_are_one_line(tmp_path):
    with pytest.raises(CaseError, match="DEM result directory not found"):
        read_dem_results(tmp_path / "nope")
    with pytest.raises(CaseError, match="missing dem_velocity.csv"):
        read_dem_results(tmp_path)
