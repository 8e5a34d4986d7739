"""Synthetic rig recordings (chutecli.analysis.synth) sampled from the dump frames recorded
from a real LIGGGHTS run of the smoke case (tests/data/smoke_run/README.md).

The recording keeps two frames (t = 0.60 s and 1.20 s) of a run whose steady window
starts at 0.66 s; both are taken as the steady window here (``steady_from_s``), which
is what a rig's camera would see of two instants of an established stream.
"""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from chutecli.analysis.dem_reduce import reduce_run
from chutecli.analysis.synth import (
    SPEED_NOISE_MPS,
    SamplingSettings,
    binned_frame,
    read_envelope,
    read_speed,
    sample_zone,
    synthesize,
    write_recordings,
)
from chutecli.spec.loader import load_case
from chutecli.spec.overrides import with_overrides, write_case
from chutecli.spec.recordings import load_recordings, read_recording_csv
from tests.conftest import CASES, ROOT

RUN = ROOT / "tests" / "data" / "smoke_run"


def recorded_run_dir(target):
    """The recorded run laid out as a run directory (run.json + dumps/), files copied as they are."""
    (target / "dumps").mkdir(parents=True)
    shutil.copyfile(RUN / "run.json", target / "run.json")
    for dump in RUN.glob("particles_*.dump"):
        shutil.copyfile(dump, target / "dumps" / dump.name)
    return target


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return reduce_run(recorded_run_dir(tmp_path_factory.mktemp("recorded") / "run"), steady_from_s=0.5, keep_samples=True)


def _bins(theta):
    return np.floor(np.asarray(theta) / 5 + 0.5).astype(int) * 5


def test_samples_are_kept_and_match_the_tables(result):
    """The kept liner-layer samples are exactly what the tables bin (one row per particle per frame)."""
    assert set(result.layer_samples) == {"hood", "spoon"}
    for zone, s in result.layer_samples.items():
        assert list(s.columns) == ["id", "t_s", "theta_deg", "speed_mps"]
        assert s.id.dtype == np.int64 and not s.duplicated(["id", "t_s"]).any()
        assert set(np.round(s.t_s, 6)) <= set(np.round(result.times_s, 6))
        t = result.tables[zone]
        n = pd.Series(_bins(s.theta_deg)).value_counts()
        assert all(n[int(th)] == k for th, k in zip(t.theta_deg, t.n))
    fp = result.free_points
    assert list(fp.columns) == ["id", "t_s", "x_m", "z_m"] and len(fp) > 100
    assert "steady window given from 0.5 s, not found from the flow" in result.warnings


def test_at_most_n_per_bin_distinct_particles_one_reading_each(result):
    settings = SamplingSettings()
    rec = synthesize(result, np.random.default_rng(11), settings)
    assert set(rec.tables) == {"hood", "spoon"}
    for zone, table in rec.tables.items():
        read = rec.readings[zone]
        b = _bins(read.theta_deg)
        per_bin = read.assign(bin=b).groupby("bin")
        assert (per_bin.id.nunique() == per_bin.size()).all()  # one reading per particle and bin
        assert per_bin.size().max() <= settings.n_per_bin and per_bin.size().min() >= settings.min_per_bin
        assert dict(zip(table.theta_deg.astype(int), table.n.astype(int))) == per_bin.size().to_dict()
        # every reading is one of the particle's real samples, on one of its frames
        merged = read.merge(result.layer_samples[zone], on=["id", "t_s", "theta_deg", "speed_mps"], how="left",
                            indicator=True)
        assert (merged["_merge"] == "both").all()
        assert np.all(np.isnan(table.v_std_mps))  # the rig reports no standard deviation
        assert np.all((table.v_min_mps <= table.v_avg_mps) & (table.v_avg_mps <= table.v_max_mps))
    # the recorded bins with enough distinct particles are all there: hood 0..50 deg at these counts
    assert rec.tables["hood"].theta_deg.tolist() == [50, 45, 40, 35, 30, 25, 20, 15, 10, 5, 0]
    assert np.all(rec.tables["hood"].n == 14)


def test_same_seed_same_files_other_seed_other_files(result, tmp_path):
    header = ["synthetic"]
    texts = {}
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        files = write_recordings(synthesize(result, np.random.default_rng(seed)), tmp_path / name, header)
        texts[name] = {z: p.read_text() for z, p in files.items()}
    assert texts["a"] == texts["b"]
    assert texts["a"]["hood"] != texts["c"]["hood"] and texts["a"]["spoon"] != texts["c"]["spoon"]


def test_noise_free_sampling_of_every_particle_reproduces_the_dem_bins(result):
    """With no noise and no limit, each bin's mean is the mean of one random sample per
    particle: within one standard error (v_std / sqrt(n)) of reduce_run's mean of all
    samples.  In these two frames, 0.6 s apart, no particle is in a bin twice, so the two
    are in fact equal; the standard error is the tolerance the sampling may use."""
    settings = SamplingSettings(n_per_bin=10**9, min_per_bin=1, speed_noise_mps=0.0)
    rec = synthesize(result, np.random.default_rng(3), settings)
    for zone, table in rec.tables.items():
        dem = result.tables[zone]
        assert table.theta_deg.tolist() == dem.theta_deg.tolist()
        se = np.nan_to_num(dem.v_std_mps / np.sqrt(dem.n), nan=0.0)
        assert np.all(np.abs(table.v_avg_mps - dem.v_avg_mps) <= se + 1e-12)
        ids = result.layer_samples[zone].assign(bin=_bins(result.layer_samples[zone].theta_deg))
        assert table.n.tolist() == [ids[ids.bin == th].id.nunique() for th in table.theta_deg]


def test_one_random_frame_per_particle():
    """Hand-made samples (not dumps): three particles seen on four frames each in one bin.
    With two tracked per bin, each particle is chosen with probability 2/3 and each of its
    frames with 1/4; over 300 draws the counts stay within 4.5 binomial sigmas."""
    samples = pd.DataFrame({"id": np.repeat([1, 2, 3], 4), "t_s": np.tile([0.1, 0.2, 0.3, 0.4], 3),
                            "theta_deg": 30.0, "speed_mps": np.arange(12.0)})
    settings = SamplingSettings(n_per_bin=2, min_per_bin=1, speed_noise_mps=0.0)
    rng = np.random.default_rng(0)
    chosen = pd.concat([sample_zone("hood", samples, (70, 0), rng, settings)[1] for _ in range(300)])
    n = 300
    ids = chosen.id.value_counts()
    assert all(abs(ids[i] - n * 2 / 3) < 4.5 * np.sqrt(n * 2 / 9) for i in (1, 2, 3))
    frames = chosen[chosen.id == 1].t_s.value_counts()
    m = ids[1]
    assert all(abs(frames[t] - m / 4) < 4.5 * np.sqrt(m * 3 / 16) for t in (0.1, 0.2, 0.3, 0.4))
    assert set(chosen.speed_mps) <= set(samples.speed_mps)


def test_tracking_noise_model():
    """|v + e| with e ~ N(0, sigma^2 I): mean v + sigma^2 / (2v) (to O(sigma^4/v^3) = 3e-5 here),
    standard deviation sigma, never negative; 200 000 draws resolve the mean to 3e-4 (1 SE)."""
    rng = np.random.default_rng(1)
    v, sigma, n = 2.5, SPEED_NOISE_MPS, 200_000
    read = read_speed(np.full(n, v), sigma, rng)
    assert np.all(read >= 0)
    assert read.mean() == pytest.approx(v + sigma**2 / (2 * v), abs=4 * sigma / np.sqrt(n) + 1e-4)
    assert read.std() == pytest.approx(sigma, rel=0.01)
    assert SPEED_NOISE_MPS == pytest.approx(np.sqrt(2) * 0.5e-3 / 5e-3)
    assert np.array_equal(read_speed(np.array([1.0, 2.0]), 0.0, rng), [1.0, 2.0])


def test_envelope_is_read_off_the_grid(result):
    """Stations on multiples of 25 mm, limits on multiples of 10 mm, each limit within half a
    grid step of the lowest / highest free particle seen near that station.  Only the throw
    above the pulley centre (z > 0) is used: the recording lacks the run's first frames, so
    strays that left the hood earlier would pass for free stream (reduce_run warns)."""
    assert any("not to be trusted" in w for w in result.warnings)
    fp = result.free_points[result.free_points.z_m > 0]
    settings = SamplingSettings()
    env = read_envelope(fp, np.random.default_rng(2), settings)
    assert env is not None and env.x_m.size >= 4
    assert np.allclose(env.x_m / 0.025, np.round(env.x_m / 0.025))
    for z in (env.z_lower_m, env.z_upper_m):
        assert np.allclose(z / 0.01, np.round(z / 0.01))
    assert np.all(env.z_lower_m <= env.z_upper_m)
    for x, lo, hi in zip(env.x_m, env.z_lower_m, env.z_upper_m):
        near = fp[np.abs(fp.x_m - x) <= settings.station_halfwidth_m]
        assert near.z_m.min() - 0.005 - 1e-12 <= lo and hi <= near.z_m.max() + 0.005 + 1e-12
    # a single photograph sees fewer particles than all frames do, never more
    one = read_envelope(fp, np.random.default_rng(2), SamplingSettings(n_photos=1, min_per_station=1))
    assert one is not None and one.x_m.size >= env.x_m.size


def test_recordings_load_back_through_the_case(result, tmp_path):
    rec = synthesize(result, np.random.default_rng(4))
    rec.envelope = read_envelope(result.free_points[result.free_points.z_m > 0], np.random.default_rng(4))
    files = write_recordings(rec, tmp_path / "recordings", ["SYNTHETIC", "second comment line"])
    for zone, path in files.items():
        text = path.read_text()
        assert text.startswith("# SYNTHETIC\n# second comment line\n")
        data = read_recording_csv(path, zone)
        if zone == "trajectory":
            assert np.allclose(data.x_m, rec.envelope.x_m) and np.allclose(data.z_upper_m, rec.envelope.z_upper_m)
        else:
            assert "v_std_mps" not in text
            assert np.allclose(data.v_avg_mps, rec.tables[zone].v_avg_mps, atol=5e-4)  # written to 1 mm/s
            assert np.array_equal(data.n, rec.tables[zone].n)
            assert list(binned_frame(data).columns) == ["theta_deg", "v_avg_mps", "v_min_mps", "v_max_mps", "n"]
    case = load_case(CASES / "smoke_hood.yaml")
    recs = [{"zone": z, "file": f"recordings/{p.name}"} for z, p in files.items()]
    path = write_case(with_overrides(case, {"recordings": recs}), tmp_path / "case.yaml", recordings_from=tmp_path)
    loaded = load_recordings(load_case(path))
    assert sorted(r.zone for r in loaded) == ["hood", "spoon", "trajectory"]
