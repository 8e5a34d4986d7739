"""The observation models (chutecli.analysis.observe) against a second, independent reader.

The readers below are written from the method's description (docs/observation-model.md) in plain
Python (the ``random`` module, dicts and loops), sharing no code with chute's observers.  Both read
real LIGGGHTS output: the liner-layer samples of the recorded smoke run (tests/data/smoke_run) and
the free-stream points of a recorded hoodless run (tests/data/observe_run).  Each reader draws many
readings; their means must agree within the readings' stated scatter, and chute's stated scatter
must be the scatter the independent reader sees.
"""

from __future__ import annotations

import json
import math
import random
import statistics

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from chutecli.analysis.dem_reduce import reduce_run
from chutecli.analysis.observe import (
    OBSERVERS,
    default_method,
    expected_tracked_speed,
    grid_reading_of_stream,
    observe_speed_stream,
    tracked_speed_sd,
)
from tests.analysis.test_synth import recorded_run_dir
from tests.conftest import ROOT

OBSERVE_RUN = ROOT / "tests" / "data" / "observe_run"
#: Readings each reader draws (tracked particles: more, because a bin's mean takes only a few
#: distinct values where the bin holds barely more particles than are tracked - 15 particles,
#: 14 tracked give 15 subsets - so its sample standard deviation settles slowly).
DRAWS = 400
DRAWS_TRACKED = 2000
#: Means of two readers agree within this many standard errors of their difference
#: (a 4-sigma band: with ~20 bins or ~35 stations compared, a false failure is ~0.2 % likely).
K_SIGMA = 4.0


@pytest.fixture(scope="module")
def layer(tmp_path_factory):
    return reduce_run(recorded_run_dir(tmp_path_factory.mktemp("recorded") / "run"), steady_from_s=0.5, keep_samples=True)


def recorded_free_points(run: str) -> tuple[pd.DataFrame, float]:
    """Free-stream points of a recorded run (tests/data/observe_run/README.md) and the particle radius."""
    data = np.load(OBSERVE_RUN / f"{run}.npz")
    meta = json.loads((OBSERVE_RUN / "meta.json").read_text())[run]
    fp = pd.DataFrame({k: data[k].astype(float) if k != "id" else data[k] for k in ("id", "t_s", "x_m", "z_m")})
    return fp, 0.5 * max(meta["particle_diameters_m"])


@pytest.fixture(scope="module")
def free_points():
    return recorded_free_points("smoke_trajectory_longfeed")


# ------------------------------------------------------------------ the independent readers
def independent_tracked_reading(samples: pd.DataFrame, theta_range, method, rnd: random.Random) -> dict[float, float]:
    """One Table 2 style reading: bin centre -> mean speed of up to N distinct particles, each read once."""
    lo, hi = sorted(theta_range)
    w = method.bin_width_deg
    pools: dict[int, dict[int, list[float]]] = {}
    for pid, th, v in zip(samples.id.tolist(), samples.theta_deg.tolist(), samples.speed_mps.tolist()):
        b = math.floor(th / w + 0.5)
        pools.setdefault(b, {}).setdefault(pid, []).append(v)
    sigma = math.sqrt(2) * method.position_error_m * method.frame_rate_hz / method.frames_apart
    out = {}
    for b, particles in pools.items():
        if not (lo - 1e-9 <= b * w <= hi + 1e-9) or len(particles) < method.min_per_bin:
            continue
        chosen = rnd.sample(sorted(particles), min(method.count_per_bin, len(particles)))
        reads = []
        for pid in chosen:
            v = rnd.choice(particles[pid])
            reads.append(math.hypot(v + rnd.gauss(0, sigma), rnd.gauss(0, sigma)))
        out[b * w] = statistics.fmean(reads)
    return out


def independent_photos(fp: pd.DataFrame, method) -> dict[int, dict[float, list[float]]]:
    """Station index -> frame time -> z of the particle centres within the station's strip."""
    step, half = method.station_spacing_m, method.station_halfwidth_m
    photos_at: dict[int, dict[float, list[float]]] = {}
    for x, z, t in zip(fp.x_m.tolist(), fp.z_m.tolist(), fp.t_s.tolist()):
        k = math.floor(x / step + 0.5)
        if abs(x - k * step) <= half:
            photos_at.setdefault(k, {}).setdefault(t, []).append(z)
    return photos_at


def independent_grid_reading(photos_at, radius: float, method, rnd: random.Random) -> dict[float, tuple[float, float]]:
    """One envelope read off the grid: station x -> (lower, upper)."""
    gap, res = 0.5 * method.grid_spacing_m, method.reading_resolution_m
    out = {}
    for k, frames in photos_at.items():
        photos = rnd.sample(sorted(frames), min(method.photographs, len(frames)))
        lows, highs, seen = [], [], 0
        for t in photos:
            z = sorted(frames[t])
            seen += len(z)
            while len(z) > 1 and z[1] - z[0] > gap:  # a lone particle below the stream is not its edge
                z.pop(0)
            while len(z) > 1 and z[-1] - z[-2] > gap:
                z.pop()
            lows.append(z[0] - radius)
            highs.append(z[-1] + radius)
        if seen >= method.min_per_station:
            out[k * method.station_spacing_m] = (round(min(lows) / res) * res, round(max(highs) / res) * res)
    return out


def _draws(reader, n):
    rows = [reader() for _ in range(n)]
    keys = sorted(set().union(*rows))
    return {k: [r[k] for r in rows if k in r] for k in keys}


# ------------------------------------------------------------------ tests
def test_tracked_particles_agree_with_an_independent_reader(layer):
    """Per bin, chute's expected Table 2 mean and its stated scatter against 2000 independent readings."""
    method = default_method("tracked_particles")
    rnd = random.Random(7)
    compared = 0
    for zone in ("hood", "spoon"):
        arc = layer.manifest.arcs[zone]
        rng_range = (arc.theta_start_deg, arc.theta_end_deg)
        samples = layer.layer_samples[zone]
        chute = OBSERVERS["tracked_particles"].observe_dem(method, zone, samples, rng_range, np.random.default_rng(3), DRAWS_TRACKED)
        other = _draws(lambda: independent_tracked_reading(samples, rng_range, method, rnd), DRAWS_TRACKED)
        got = chute.frame.set_index("position")
        assert sorted(got.index) == sorted(other), zone  # the same bins are read
        for theta, reads in other.items():
            mean_c, sd_c = got.loc[theta, "expected"], got.loc[theta, "scatter"]
            sd_i = statistics.stdev(reads)
            se = math.sqrt(sd_c**2 / DRAWS_TRACKED + sd_i**2 / len(reads))
            assert abs(mean_c - statistics.fmean(reads)) < K_SIGMA * se, (zone, theta)
            # the stated scatter of one reading is the scatter the other reader sees: a sample standard
            # deviation of n draws has the standard error sd sqrt((kurtosis - 1) / 4n) (delta method; the
            # readings are far from normal where a bin holds barely more particles than are tracked:
            # 15 particles, 14 tracked give 15 possible subsets)
            se_sd = sd_i * math.sqrt((stats.kurtosis(reads, fisher=False) - 1) / (4 * len(reads)))
            assert abs(sd_c - sd_i) < K_SIGMA * math.sqrt(2) * se_sd, (zone, theta)
            compared += 1
    assert compared >= 15


def test_tracked_expectation_is_the_particle_mean_plus_the_rice_bias(layer):
    """Where a bin holds no more particles than are tracked, every one is read: the expected reading
    is then exactly the mean over *particles* of their frame-mean speed, plus the noise's Rice bias -
    not the frame-weighted mean of dem_velocity.csv."""
    method = default_method("tracked_particles").model_copy(update={"count_per_bin": 10**6, "min_per_bin": 1})
    arc = layer.manifest.arcs["hood"]
    samples = layer.layer_samples["hood"]
    chute = OBSERVERS["tracked_particles"].observe_dem(method, "hood", samples, (arc.theta_start_deg, arc.theta_end_deg),
                                                       np.random.default_rng(5), 2000)
    b = np.floor(samples.theta_deg / 5 + 0.5) * 5
    noise = method.speed_noise_mps
    for theta, row in chute.frame.set_index("position").iterrows():
        per_particle = samples[b == theta].groupby("id").speed_mps.mean()
        # each particle's reading is |v + e| of one of its frames: average the Rice mean over them
        exact = samples[b == theta].groupby("id").speed_mps.apply(lambda v: expected_tracked_speed(v.to_numpy(), noise).mean()).mean()
        assert row.expected == pytest.approx(exact, abs=4 * row.scatter / math.sqrt(2000))
        assert exact - per_particle.mean() == pytest.approx(noise**2 / (2 * per_particle.mean()), rel=0.2)


def test_grid_envelope_agrees_with_an_independent_reader(free_points):
    """Per station and quantity (lower, upper, centre, width), chute's expected reading against 400
    independent readings of the recorded hoodless run."""
    fp, radius = free_points
    method = default_method("grid_envelope")
    chute = OBSERVERS["grid_envelope"].observe_dem(method, fp, radius, np.random.default_rng(11), DRAWS)
    rnd = random.Random(13)
    photos = independent_photos(fp, method)
    other = _draws(lambda: independent_grid_reading(photos, radius, method, rnd), DRAWS)
    compared = 0
    for x, reads in other.items():
        if len(reads) < DRAWS / 2:  # chute keeps stations read in at least half the draws
            continue
        lo = [r[0] for r in reads]
        hi = [r[1] for r in reads]
        for quantity, values in (("z_lower", lo), ("z_upper", hi), ("z_centre", [(a + b) / 2 for a, b in reads]),
                                 ("z_width", [b - a for a, b in reads])):
            mean_c, sd_c, _ = (float(v[0]) for v in chute.at(quantity, [x]))
            sd_i = statistics.stdev(values)
            se = math.sqrt(sd_c**2 / DRAWS + sd_i**2 / len(values)) + 1e-12
            assert abs(mean_c - statistics.fmean(values)) < K_SIGMA * se, (x, quantity)
            compared += 1
    assert compared >= 4 * 25


def test_the_edge_reading_is_a_radius_outside_the_centre_reading(free_points):
    fp, radius = free_points
    edge = default_method("grid_envelope")
    centre = edge.model_copy(update={"reads": "centre", "reading_resolution_m": 1e-6})
    edge = edge.model_copy(update={"reading_resolution_m": 1e-6})
    a = OBSERVERS["grid_envelope"].observe_dem(edge, fp, radius, np.random.default_rng(1), 50)
    b = OBSERVERS["grid_envelope"].observe_dem(centre, fp, radius, np.random.default_rng(1), 50)
    x, width_edge = a.profile("z_width")
    assert np.allclose(width_edge - b.at("z_width", x)[0], 2 * radius, atol=1e-5)
    assert np.allclose(a.profile("z_centre")[1], b.at("z_centre", x)[0], atol=1e-5)


def test_analytic_grid_reading_of_a_stream():
    """A stream between two lines, read off the grid: limits pulled inwards by depth/(K+1) (the
    extremes of K particles spread evenly across the depth), centre unmoved, width shrunk."""
    method = default_method("grid_envelope")
    x = np.array([0.1, 0.2])
    out = grid_reading_of_stream(x, np.array([0.0, -0.1]), np.array([0.05, -0.05]), 0.005, 4.0, method)
    k = 3 * 4.0
    depth = 0.05 - 2 * 0.005
    assert out["z_lower"][0] == pytest.approx(np.array([0.0, -0.1]) + depth / (k + 1))
    assert out["z_centre"][0] == pytest.approx([0.025, -0.075])
    assert out["z_width"][0] == pytest.approx(0.05 - 2 * depth / (k + 1))
    # the rig's real feed (hundreds of pellets per photograph): only the rounding is left
    many = grid_reading_of_stream(x, np.array([0.0, -0.1]), np.array([0.05, -0.05]), 0.002325, 1e4, method)
    assert many["z_lower"][1] == pytest.approx(0.01 / math.sqrt(12), rel=1e-3)


def test_analytic_tracked_reading_of_a_stream_is_the_rice_mean():
    method = default_method("tracked_particles")
    got = observe_speed_stream(method, "hood", [45.0, 0.0], [2.2, 3.0])
    rnd = np.random.default_rng(0)
    e = rnd.standard_normal((2, 200_000)) * method.speed_noise_mps
    for v, expected in zip((2.2, 3.0), got.frame.expected):
        assert expected == pytest.approx(np.hypot(v + e[0], e[1]).mean(), abs=4 * method.speed_noise_mps / math.sqrt(200_000))



@pytest.mark.parametrize("ratio", [0.0, 0.3, 1.0, 4.0, 19.9, 20.1, 45.0, 60.0, 1e3, 1e7])
def test_rice_mean_and_spread_hold_at_every_speed_to_noise_ratio(ratio):
    """The tracked reading's mean and scatter for v/σ from 0 to 1e7 (a 7 m/s stream at the default
    0.14 m/s noise is v/σ = 50; the fuzz campaign found a 1e-9 m position error, v/σ ~ 1e7, where
    scipy's rice.mean gave NaN and rice.std ran for minutes).  Against scipy's Rice distribution
    where it is finite (v/σ <= 30, 1e-12 relative: both closed forms), against 400,000 simulated
    readings beyond (4 standard errors of the simulation)."""
    sigma = 0.1
    v = ratio * sigma
    mean, sd = float(expected_tracked_speed(v, sigma)), float(tracked_speed_sd(v, sigma))
    if ratio <= 30:
        assert mean == pytest.approx(stats.rice.mean(ratio, scale=sigma), rel=1e-12)
        assert sd == pytest.approx(stats.rice.std(ratio, scale=sigma), rel=1e-5)
    e = np.random.default_rng(7).standard_normal((2, 400_000)) * sigma
    read = np.hypot(v + e[0], e[1])
    assert mean == pytest.approx(read.mean(), abs=4 * read.std() / math.sqrt(read.size))
    assert sd == pytest.approx(read.std(), rel=4 / math.sqrt(2 * read.size) + 1e-12)

def test_feed_changes_the_width_slip_shifts_the_centre_line():
    """Recorded hoodless runs (10 mm spheres), read off the grid as the rig reads: against the baseline
    (belt insertion, 0.9 m feed), a stream dropped onto the belt and one from a 1.5 m feed keep their
    centre line within one particle diameter on average (measured -7 and +3 mm), while a belt slip of
    0.92 lowers it by more than four diameters (measured -52 mm: -20 mm up to x = 0.5 m, -103 mm beyond); the dropped stream's
    width differs by more than its centre line does.  Means over the stations both read; expected
    readings from 400 resampled sets of photographs each."""
    method = default_method("grid_envelope")
    base_fp, radius = recorded_free_points("smoke_trajectory_longfeed")
    base = OBSERVERS["grid_envelope"].observe_dem(method, base_fp, radius, np.random.default_rng(1), DRAWS)

    def offset(run, quantity):
        fp, r = recorded_free_points(run)
        other = OBSERVERS["grid_envelope"].observe_dem(method, fp, r, np.random.default_rng(2), DRAWS)
        x, value = other.profile(quantity)
        diff = value - base.at(quantity, x)[0]
        return x[np.isfinite(diff)], diff[np.isfinite(diff)]

    d = 2 * radius
    for null in ("smoke_trajectory_droplong", "smoke_trajectory_feed15"):
        x, diff = offset(null, "z_centre")
        assert x.size >= 30 and abs(diff.mean()) < d, null
    x, slip = offset("smoke_trajectory_longfeed_slip092", "z_centre")
    assert x.size >= 30 and slip.mean() < -4 * d
    far = x > 0.5
    assert slip[far].mean() < 2 * slip[~far].mean()  # a slower launch falls away with x: a shift, not an offset
    _, drop_width = offset("smoke_trajectory_droplong", "z_width")
    _, drop_centre = offset("smoke_trajectory_droplong", "z_centre")
    assert abs(drop_width.mean()) > abs(drop_centre.mean())


def test_drop_insertion_raises_only_the_insertion_face():
    """dem.insertion: drop pours the stream from DROP_HEIGHT_M above the belt (along the belt's
    normal); the deck is otherwise the belt-inserted one."""
    from chutecli.dem.deck import DROP_HEIGHT_M, render_deck
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides

    case = load_case(ROOT / "cases" / "observe" / "smoke_trajectory.yaml")
    deck_belt, meshes_belt, _ = render_deck(case)
    deck_drop, meshes_drop, _ = render_deck(with_overrides(case, {"dem.insertion": "drop"}))
    beta = math.radians(case.feed_conveyor.inclination_deg)
    lift = meshes_drop["insert_face"].triangles - meshes_belt["insert_face"].triangles
    assert np.allclose(lift, [-DROP_HEIGHT_M * math.sin(beta), 0.0, DROP_HEIGHT_M * math.cos(beta)])
    # the face is a mesh file: the deck's commands change only where the box grows to hold it
    changed = [(a, b) for a, b in zip(deck_belt.splitlines(), deck_drop.splitlines()) if a != b]
    assert len(deck_belt.splitlines()) == len(deck_drop.splitlines())
    assert changed and all(a.startswith("region") for a, _ in changed), changed


def test_a_recordings_method_from_the_case_else_its_header_else_the_default(tmp_path):
    from chutecli.errors import CaseError
    from chutecli.spec.loader import load_case
    from chutecli.spec.overrides import with_overrides, write_case
    from chutecli.spec.recordings import load_recordings

    case = load_case(ROOT / "cases" / "uow_hood_2mps_5tph.yaml")
    table = (ROOT / "cases" / "recordings" / "uow_hood_2mps_5tph.csv").read_text()
    (tmp_path / "hood.csv").write_text("# method: {kind: tracked_particles, count_per_bin: 31, frames_apart: 10}\n" + table)
    (tmp_path / "plain.csv").write_text(table)

    def loaded(recording):
        write_case(with_overrides(case, {"recordings": [recording]}), tmp_path / "case.yaml")
        return load_recordings(load_case(tmp_path / "case.yaml"))[0].method

    from_header = loaded({"zone": "hood", "file": "hood.csv"})
    assert (from_header.count_per_bin, from_header.frames_apart) == (31, 10)
    assert from_header.speed_noise_mps == pytest.approx(math.sqrt(2) * 0.5e-3 / 0.01)
    from_case = loaded({"zone": "hood", "file": "hood.csv", "method": {"kind": "tracked_particles", "count_per_bin": 8}})
    assert from_case.count_per_bin == 8
    assert loaded({"zone": "hood", "file": "plain.csv"}) == default_method("tracked_particles")
    with pytest.raises(CaseError, match=r"recordings\[0\]\.method\.kind"):
        loaded({"zone": "hood", "file": "plain.csv", "method": {"kind": "grid_envelope"}})
    (tmp_path / "bad.csv").write_text("# method: {kind: tracked_particles, count_per_bin: 0}\n" + table)
    with pytest.raises(CaseError, match=r"line 1 \(# method:\).*count_per_bin"):
        loaded({"zone": "hood", "file": "bad.csv"})


def test_the_set_up_terms_launch_modes_describe_a_real_launch_change():
    """The centre line's set-up term moves every station as one launch change does
    (:func:`chutecli.analysis.diagnosis.launch_modes`).  On the recorded runs whose launch differs
    from the baseline's by far more than a seed's (meta.json ``launch``: the dropped stream -0.7 %
    and -0.45 deg, the slip -8 %), the modes times that change predict the centre line's mean shift
    beyond x = 0.5 m (measured: -15.6 mm against -12.9 predicted, -103 against -89) to within a
    quarter of it plus 5 mm (the reading's own scatter of such a mean, a few mm): the drop's
    difference is a launch difference, not an offset the reading makes."""
    from chutecli.analysis.diagnosis import launch_modes
    from chutecli.spec.loader import load_case

    method = default_method("grid_envelope")
    meta = json.loads((OBSERVE_RUN / "meta.json").read_text())
    case = load_case(ROOT / "cases" / "observe" / "smoke_trajectory_longfeed.yaml")
    base_fp, radius = recorded_free_points("smoke_trajectory_longfeed")
    base = OBSERVERS["grid_envelope"].observe_dem(method, base_fp, radius, np.random.default_rng(1), DRAWS)
    b = meta["smoke_trajectory_longfeed"]["launch"]
    for run in ("smoke_trajectory_droplong", "smoke_trajectory_longfeed_slip092"):
        fp, r = recorded_free_points(run)
        other = OBSERVERS["grid_envelope"].observe_dem(method, fp, r, np.random.default_rng(2), DRAWS)
        x, value = other.profile("z_centre")
        diff = value - base.at("z_centre", x)[0]
        far = np.isfinite(diff) & (x > 0.5)
        launch = meta[run]["launch"]
        modes = launch_modes(case, x[far])
        predicted = (modes["launch_speed"] * (launch["speed_mps"] / b["speed_mps"] - 1)
                     + modes["launch_angle"] * (launch["angle_deg"] - b["angle_deg"]))
        observed = diff[far].mean()
        assert far.sum() >= 10
        assert abs(observed - predicted.mean()) < 0.25 * abs(observed) + 0.005, (run, observed, predicted.mean())
