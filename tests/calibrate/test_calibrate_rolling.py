"""A real, small calibration of material.rolling_friction on LIGGGHTS: replicates with
other seeds, the adaptive bracket, the identifiability check, the 95 % interval, the
side profile as a measured quantity, and the run cache (cases/calibration/smoke_slump.yaml,
about 190 coarse spheres; 2 values x 2 seeds + 1 refinement x 2 seeds, a few seconds each).

The measured file is a stated measurement (numbers in the range these heaps take), not a
recovery test: benchmarks/calibration_recovery.py is that (docs/calibration.md#recovery).
"""

from __future__ import annotations

import json
import shutil

import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli
from tests.conftest import CASES

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]
SMOKE = CASES / "calibration" / "smoke_slump.yaml"
MEASURED = """quantity,value,uncertainty
heap_diameter_m,0.13,0.005
heap_height_m,0.026,0.0025
"""
# a cone of 12 deg seen from the side, 40 mm either side of the axis (edge points every 2 mm)
PROFILE = "x_m,z_m\n" + "".join(f"{x / 1000:g},{0.03 - abs(x) / 1000 * 0.2126:.6g}\n" for x in range(-40, 41, 2))


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cal_mu_r")
    (tmp / "m.csv").write_text(MEASURED)
    (tmp / "p.csv").write_text(PROFILE)
    args = ["calibrate", "slump", str(SMOKE), "--measured", str(tmp / "m.csv"), "--profile", str(tmp / "p.csv"),
            "--values", "0.15,0.45", "--seeds", "2", "--refine", "1", "--no-confirm", "--jobs", "2",
            "--cache", str(tmp / "cache")]
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp / "out")])
    return tmp, args, res


def test_replicates_refinement_and_interval(calibrated):
    tmp, _, res = calibrated
    assert res.exit_code in (0, 2), res.output  # 2: a result that determines nothing (said in one line)
    s = json.loads((tmp / "out" / "calibration.json").read_text())
    assert s["parameter"] == "material.rolling_friction"
    assert len(s["seeds"]) == 2 and s["seeds"][0] != s["seeds"][1]
    segments = s["identifiability"]["segments"]
    if s["refinements"]:  # the refinement added the bracket's midpoint, run at both seeds
        assert [r["value"] for r in s["refinements"]] == [0.3] and s["bracket"] == [0.15, 0.3, 0.45]
        assert sorted(s["runs"]) == sorted(["0.15", "0.15/seed1", "0.3", "0.3/seed1", "0.45", "0.45/seed1"])
        assert [(g["from"], g["to"]) for g in segments] == [(0.15, 0.3), (0.3, 0.45)]
    else:  # the identifiability check found nothing worth refining: said, and nothing more run
        assert any(f.startswith("identifiability: ") for f in s["flags"]), s["flags"]
        assert sorted(s["runs"]) == sorted(["0.15", "0.15/seed1", "0.45", "0.45/seed1"])
        assert [(g["from"], g["to"]) for g in segments] == [(0.15, 0.45)]
        assert segments[0]["smallest_resolvable_change"] >= 0.15
    # other seeds give other heaps: the spread is measured and enters the uncertainty
    height = s["quantities"]["heap_height_m"]
    assert height["run_spread_dof"] == len(s["bracket"]) and height["run_spread"] > 0  # (2 - 1) per value
    assert height["total_uncertainty"] == pytest.approx((0.0025**2 + height["run_spread"] ** 2 * 1.5) ** 0.5)
    # the profile's angle (12 deg by construction) is a measured quantity
    angle = s["quantities"]["angle_of_repose_deg"]
    assert angle["measured"] == pytest.approx(12.0, abs=0.01) and angle["uncertainty"] == 0.5
    # the identifiability check is printed
    assert "identifiability: smallest resolvable change of material.rolling_friction" in res.output
    if s["overall"]["parameter"] is not None:
        lo, hi = s["overall"]["interval"]
        assert lo <= s["overall"]["parameter"] <= hi and "95 % interval" in res.output


def test_the_cache_runs_nothing_again(calibrated):
    """The same calibration again with the cache: every run comes from it (the same
    LIGGGHTS run ids), and the result is the same."""
    tmp, args, _ = calibrated
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp / "again")])
    assert res.exit_code in (0, 2), res.output
    first = json.loads((tmp / "out" / "calibration.json").read_text())
    again = json.loads((tmp / "again" / "calibration.json").read_text())
    for name, run in first["runs"].items():
        a = json.loads((tmp / "out" / run["directory"] / "run.json").read_text())["run_id"]
        b = json.loads((tmp / "again" / again["runs"][name]["directory"] / "run.json").read_text())["run_id"]
        assert a == b, name
    assert again["overall"]["parameter"] == first["overall"]["parameter"]
