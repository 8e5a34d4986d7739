"""Skirt boards keep the load on the receiving belt: one real LIGGGHTS run with and one without.

The case (``tests/data/skirts/free_fall_narrow_belt.yaml``) drops 10 mm spheres 0.6 m onto a
belt barely wider than the stream, so that without skirts about a third of the feed bounces off
its sides.  With boards 90 mm apart along the belt (``receiving_conveyor.skirts``: chute's own
geometry and deck) the belt-load reduction must find much less spill.  Two runs of ~20 s of
engine time each on one process.

Recorded on 2026-12-16 (load ~10 on 2 cores): spill share 0.31 without skirts, 0.11 with them
(0.07 off the belt, 0.04 on it outside the boards); the mass balance's lost share 0.106 and 0.040.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from chutecli.cli.main import cli

pytestmark = [
    pytest.mark.dem,
    pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)"),
]
CASE = Path(__file__).resolve().parents[1] / "data" / "skirts" / "free_fall_narrow_belt.yaml"
SKIRTS = {"spacing_m": 0.09, "height_m": 0.08, "gap_m": 0.0, "length_m": 1.0, "from_x_m": 0.0, "liner": "polystone"}


def _run(tmp_path: Path, name: str, skirts: dict | None) -> dict:
    data = yaml.safe_load(CASE.read_text())
    if skirts is not None:
        data["receiving_conveyor"]["skirts"] = skirts
    case = tmp_path / f"{name}.yaml"
    case.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / name
    res = CliRunner().invoke(cli, ["dem", "run", str(case), "--out", str(out), "--np", "1"])
    assert res.exit_code == 0, res.output
    return json.loads((out / "summary.json").read_text())


def test_skirt_boards_cut_the_spill_off_a_narrow_belt(tmp_path):
    # Tolerance: the spill shares are counts of distinct particles over the steady window
    # (~300 fed); the difference must exceed 3 standard errors of a difference of two
    # proportions, sqrt(p1 q1 / n + p2 q2 / n), with n the particles fed in the window.
    bare, skirted = _run(tmp_path, "bare", None), _run(tmp_path, "skirted", SKIRTS)
    assert (Path(tmp_path) / "skirted" / "meshes" / "skirts.stl").is_file()
    assert "skirts" in (Path(tmp_path) / "skirted" / "in.transfer").read_text()
    b, s = bare["belt_load"], skirted["belt_load"]
    assert b["skirts"] is False and b["outside_skirts_share"] is None
    assert s["skirts"] is True and s["outside_skirts_share"] is not None
    # particles fed in the window: the feed rate over it, over one sphere's mass
    t0, t1 = bare["steady_window_s"]
    n = bare["feed_rate_kgs"] * (t1 - t0) / (919.2 * math.pi / 6 * 0.01**3)
    p1, p2 = b["spill_share"], s["spill_share"]
    assert p1 > 0.1, f"the bare case must spill to test anything (spill share {p1:.3f})"
    se = math.sqrt(p1 * (1 - p1) / n + p2 * (1 - p2) / n)
    assert p1 - p2 > 3 * se, (p1, p2, se, n)
    # the mass balance (particles that left the domain outside the sink) agrees in direction
    assert skirted["mass_balance"]["lost_share"] < bare["mass_balance"]["lost_share"]
