"""A sticky material blocks the smoke transfer: chute says so and maps where it stays (issue 15, build-up risk).

One real LIGGGHTS run of ``cases/smoke_hood.yaml`` with SJKR cohesion
(``dem.cohesion_energy_density_jm3: 3e5``), about 36 s of engine time on one process.  The
free-flowing smoke run (``tests/dem/test_smoke_run.py``) has no liner area with a residence over
0.1 s and delivers its feed; this one holds the stream in the hood.

Recorded on 2026-12-16 (``chute dem run`` of that case, load ~15 on 2 cores): nothing delivered,
1.52 kg of 1.69 kg in the domain at 1.2 s, the flow through the spoon 0.006 kg/s over the last
quarter against a feed of 1.389 kg/s; re-analysed from 1.0 s, 16.5 % of the hood's area with a
residence over 0.05 s (14.6 % over 0.1 s) and 15 % with a slow layer, against 0 % for all three
without cohesion.
"""

from __future__ import annotations

import json
import re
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
ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "cases" / "smoke_hood.yaml"


def test_a_cohesive_material_held_in_the_hood_is_reported_and_mapped(tmp_path):
    data = yaml.safe_load(SMOKE.read_text())
    data["dem"]["cohesion_energy_density_jm3"] = 3e5
    for rec in data.get("recordings", []):
        rec["file"] = str((SMOKE.parent / rec["file"]).resolve())
    case = tmp_path / "sticky.yaml"
    case.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "sticky"
    res = CliRunner().invoke(cli, ["dem", "run", str(case), "--out", str(out), "--np", "1"])
    # The run itself succeeded; its reduction refuses a steady window that does not exist.
    assert res.exit_code == 3, res.output
    assert "held upstream" in res.output, res.output
    assert (out / "log.liggghts").is_file() and (out / "dumps").is_dir()
    start = re.search(r"--steady-from ([0-9.]+)", res.output)
    assert start, res.output

    res = CliRunner().invoke(cli, ["dem", "analyse", str(out), "--steady-from", start.group(1)])
    assert res.exit_code == 0, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mass_balance"]["delivered_kg"] < 0.05 * summary["mass_balance"]["inserted_kg"]
    hood = summary["liners"]["contacts"]["meshes"]["hood"]
    # Tolerance: the free-flowing run has exactly 0 % of the hood over 0.1 s; a held stream covers
    # a sixth of it (recorded 14.6 %).  5 % of the area is well clear of both.
    assert hood["area_share_residence_over"]["0.1"] > 0.05, hood
    assert hood["area_share_slow_layer"] > 0.05, hood
