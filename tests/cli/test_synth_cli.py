"""``chute synth``: bad input refused in one line, the folder it writes, and one real DEM run."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.cli.synth_commands import DEM_MARKER, dem_seed
from chutecli.spec.loader import load_case
from tests.analysis.test_synth import recorded_run_dir
from tests.conftest import CASES

SMOKE = CASES / "smoke_hood.yaml"  # the recorded run (tests/data/smoke_run) is a run of this case
TRANSFER = CASES / "diagnose" / "smoke_transfer.yaml"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    return recorded_run_dir(tmp_path_factory.mktemp("recorded") / "run")


def _synth(*args):
    return CliRunner().invoke(cli, ["synth", *map(str, args)])


def test_help_reads_well():
    res = _synth("--help")
    assert res.exit_code == 0 and "Usage: " in res.output
    assert len(res.output.split("\n\n")[1].split()) >= 5
    assert "truth.json" in res.output and "never reads it" in res.output
    assert "synth" in CliRunner().invoke(cli, ["--help"]).output


@pytest.mark.parametrize("effect, expected", [
    ("air_drag", "expected NAME=VALUE with NAME one of air_drag, wall_friction"),
    ("=1.0", "expected NAME=VALUE"),
    ("air_drag=", "expected NAME=VALUE"),
    ("drag=1.0", "unknown effect 'drag': expected one of air_drag, wall_friction, rolling_resistance, belt_slip, "
                 "cohesion, stream_depth"),
    ("air_drag=strong", "expected a finite number for air_drag (drag_strength), got 'strong'"),
    ("air_drag=nan", "expected a finite number for air_drag"),
    ("air_drag=9", "expected air_drag's drag_strength within its search range 0..8 [-] for this case, got 9"),
    ("belt_slip=1.2", "expected belt_slip's slip_factor within its search range 0.5..1"),
])
def test_bad_effect_one_line_exit_2_nothing_written(tmp_path, effect, expected):
    out = tmp_path / "synth"
    res = _synth(TRANSFER, "--out", out, "--effect", effect)
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: --effect: ") and expected in lines[0], res.output
    assert not out.exists()


def test_dem_from_another_case_and_existing_output_are_refused(recorded, tmp_path):
    out = tmp_path / "synth"
    res = _synth(TRANSFER, "--out", out, "--dem-from", recorded, "--steady-from", 0.5)
    assert res.exit_code == 2 and "Error: --dem-from: " in res.output and "is a run of case 'DEM smoke" in res.output
    assert not out.exists()
    out.mkdir()
    (out / "old.txt").write_text("earlier result")
    res = _synth(SMOKE, "--out", out, "--dem-from", recorded, "--steady-from", 0.5)
    assert res.exit_code == 2 and "--overwrite" in res.output
    assert sorted(p.name for p in out.iterdir()) == ["old.txt"]


def test_dem_from_the_recorded_run_writes_a_case_chute_check_accepts(recorded, tmp_path):
    out = tmp_path / "synth"
    res = _synth(SMOKE, "--out", out, "--dem-from", recorded, "--steady-from", 0.5, "--seed", 4,
                 "--effect", "air_drag=1.0")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["case.yaml", "recordings", "truth.json"]
    check = CliRunner().invoke(cli, ["check", str(out / "case.yaml")])
    assert check.exit_code == 0 and "3 recording(s)" in check.output, check.output

    # the case is the one given, but for its recordings; nothing in it or them names the effect
    original, written = load_case(SMOKE), load_case(out / "case.yaml")
    assert written.model_dump(exclude={"recordings"}) == original.model_dump(exclude={"recordings"})
    assert [(r.zone, r.file) for r in written.recordings] == [
        ("trajectory", "recordings/trajectory.csv"), ("hood", "recordings/hood.csv"), ("spoon", "recordings/spoon.csv")]
    for text in [(out / "case.yaml").read_text()] + [p.read_text() for p in (out / "recordings").iterdir()]:
        assert "drag" not in text.lower() and "air_drag" not in text
    hood = (out / "recordings" / "hood.csv").read_text()
    assert hood.startswith("# SYNTHETIC recording made by chute synth")
    assert [ln for ln in hood.splitlines() if not ln.startswith("#")][0] == "theta_deg,v_avg_mps,v_min_mps,v_max_mps,n"

    truth = json.loads((out / "truth.json").read_text())
    assert truth["sealed"].startswith("SEALED") and "never read" in truth["sealed"]
    assert truth["effect"] == "air_drag" and truth["value"] == 1.0 and truth["parameter"] == "drag_strength"
    assert truth["seed"] == 4 and truth["dem"]["reused"] is True and "REUSED" in truth["dem"]["note"]
    assert "not verified" in truth["dem"]["effect_source"]
    assert truth["dem"]["steady_window_given"] is True
    assert truth["sampling"]["n_per_bin"] == 14 and truth["sampling"]["speed_noise_mps"] == pytest.approx(0.1414, abs=1e-4)
    assert set(truth["recordings"]) == {"hood", "spoon", "trajectory"}

    # the same again is refused; with --overwrite and the same seed it writes the same files
    assert _synth(SMOKE, "--out", out, "--dem-from", recorded, "--steady-from", 0.5, "--seed", 4).exit_code == 2
    before = (out / "recordings" / "spoon.csv").read_text()
    res = _synth(SMOKE, "--out", out, "--dem-from", recorded, "--steady-from", 0.5, "--seed", 4, "--overwrite")
    assert res.exit_code == 0, res.output
    assert (out / "recordings" / "spoon.csv").read_text() == before
    assert json.loads((out / "truth.json").read_text())["effect"] == "none"


def test_dem_from_a_synth_run_takes_its_effect_from_the_marker(recorded, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(recorded, run)
    (run / DEM_MARKER).write_text(json.dumps({"effect": "belt_slip", "value": 0.9, "dem_seed": dem_seed(2),
                                              "dem_overrides": {"dem.belt_slip_factor": 0.9}, "seed": 2}))
    res = _synth(SMOKE, "--out", tmp_path / "a", "--dem-from", run, "--steady-from", 0.5, "--effect", "air_drag=1")
    assert res.exit_code == 2 and "was made with belt_slip=0.9" in res.output
    assert not (tmp_path / "a").exists()
    res = _synth(SMOKE, "--out", tmp_path / "b", "--dem-from", run, "--steady-from", 0.5, "--seed", 9)
    assert res.exit_code == 0, res.output
    truth = json.loads((tmp_path / "b" / "truth.json").read_text())
    assert (truth["effect"], truth["value"], truth["seed"]) == ("belt_slip", 0.9, 9)
    assert truth["dem"]["insertion_seed"] == dem_seed(2)


def test_seeds_give_distinct_dem_insertions():
    """The deck would turn any seed below 10007 into the same primes, so the case model
    refuses them (naming dem.seed); --seed spaces them apart so that each gives its own."""
    from chutecli.dem.deck import render_deck
    from chutecli.spec.overrides import with_overrides

    case = load_case(TRANSFER)

    def seeds(dem_seed_value: int) -> tuple[int, ...]:
        text = render_deck(with_overrides(case, {"dem.seed": dem_seed_value}))[0]
        found = re.findall(r"particletemplate/sphere (\d+)|particledistribution/discrete (\d+)|insert/stream seed (\d+)", text)
        return tuple(int("".join(m)) for m in found)

    from chutecli.errors import CaseError

    with pytest.raises(CaseError, match=r"dem\.seed"):
        with_overrides(case, {"dem.seed": 1})
    chosen = [seeds(dem_seed(k)) for k in (1, 2, 3)]
    assert all(len(c) == 4 for c in chosen)
    assert len(set().union(*map(set, chosen))) == 12  # no prime shared between two seeds


@pytest.mark.dem
@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)")
def test_real_run_with_air_drag_concealed(tmp_path):
    """The whole chain on the engine (~20 s on a free core): the effect is in the deck, not
    in the case handed on; the recordings agree with the run's own tables within the
    sampling's spread; a --dem-from resample of the run takes the effect from its marker."""
    out = tmp_path / "drag"
    res = _synth(TRANSFER, "--out", out, "--effect", "air_drag=1.0", "--seed", 7)
    assert res.exit_code == 0, res.output
    deck = (out / "dem" / "in.transfer").read_text()
    assert "fix drag all addforce" in deck
    insert_seed = int(re.search(r"insert/stream seed (\d+)", deck).group(1))
    assert dem_seed(7) < insert_seed < dem_seed(8)  # the deck's primes just above the seed
    truth = json.loads((out / "truth.json").read_text())
    assert truth["dem_overrides"] == {"dem.air_drag": True, "material.terminal_velocity_mps": 6.675,
                                      "dem.seed": dem_seed(7)}
    assert truth["dem"]["reused"] is False and truth["dem"]["wall_time_s"] > 0
    given = load_case(out / "case.yaml")
    assert given.dem.air_drag is False and given.dem.seed == load_case(TRANSFER).dem.seed
    assert yaml.safe_load((out / "dem" / "case.yaml").read_text())["dem"]["air_drag"] is True
    assert CliRunner().invoke(cli, ["check", str(out / "case.yaml")]).exit_code == 0

    dem = pd.read_csv(out / "dem" / "dem_velocity.csv")
    noise = truth["sampling"]["speed_noise_mps"]
    for zone in ("hood", "spoon"):
        rec = pd.read_csv(out / "recordings" / f"{zone}.csv", comment="#")
        both = rec.merge(dem[dem.zone == zone], on="theta_deg", suffixes=("", "_dem"))
        assert len(both) == len(rec) >= 10
        # a bin's mean of n readings scatters by sqrt(v_std^2 + noise^2) / sqrt(n); 4.5 sigma
        # keeps the chance of a false failure over ~25 bins below 1e-4
        spread = np.sqrt(both.v_std_mps**2 + noise**2) / np.sqrt(both.n)
        assert np.all(np.abs(both.v_avg_mps - both.v_avg_mps_dem) <= 4.5 * spread + 0.002), both
    env = pd.read_csv(out / "recordings" / "trajectory.csv", comment="#")
    dem_env = pd.read_csv(out / "dem" / "dem_trajectory.csv")
    assert len(env) >= 4
    lo = np.interp(env.x_m, dem_env.x_m, dem_env.z_lower_m)
    hi = np.interp(env.x_m, dem_env.x_m, dem_env.z_upper_m)
    # read to 10 mm: each limit within half a grid step (plus one 10 mm particle) of the DEM's envelope
    assert np.all(env.z_lower_m >= lo - 0.015) and np.all(env.z_upper_m <= hi + 0.015)

    again = tmp_path / "resampled"
    res = _synth(TRANSFER, "--out", again, "--dem-from", out / "dem", "--seed", 8)
    assert res.exit_code == 0, res.output
    t2 = json.loads((again / "truth.json").read_text())
    assert (t2["effect"], t2["value"], t2["dem"]["reused"]) == ("air_drag", 1.0, True)
    assert (again / "recordings" / "hood.csv").read_text() != (out / "recordings" / "hood.csv").read_text()
