"""dem.coarse_graining: the scaling rules in the deck, the loader's bounds, and a real k = 2 run.

The validation against full size (tables within 3 %/2 %, envelope within 10 mm) is a
study of tens of minutes: ``python benchmarks/dem_coarse_graining.py`` (docs/coarse-graining.md).
"""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from chutecli.cli.main import cli
from chutecli.dem.coarse_graining import analysis_lengths
from chutecli.dem.deck import render_deck
from chutecli.dem.dumps import dump_files, iter_frames
from chutecli.errors import CaseError
from chutecli.spec.loader import case_from_mapping
from tests.conftest import CASES


def _with_k(data, k):
    data = dict(data, dem=dict(data.get("dem") or {}))
    data["dem"]["coarse_graining"] = k
    return data


def _deck(data, k):
    return render_deck(case_from_mapping(_with_k(data, k), "x.yaml"))


def test_parcels_scale_what_the_rules_scale_and_keep_the_rest(paper_case_dict):
    data = dict(paper_case_dict, dem={"cohesion_energy_density_jm3": 1000.0})
    _, _, full = _deck(data, 1.0)
    _, _, coarse = _deck(data, 2.0)
    # diameter x k, density kept; the time step follows the parcel's Rayleigh time (∝ radius)
    assert [2 * t["radius_m"] for t in coarse["templates"]] == pytest.approx([2 * 2 * t["radius_m"] for t in full["templates"]])
    assert [t["density_kgm3"] for t in coarse["templates"]] == [t["density_kgm3"] for t in full["templates"]]
    assert coarse["timestep_s"] == pytest.approx(2 * full["timestep_s"], rel=1e-12)
    # mass rate conserved; friction, restitution, rolling coefficient kept; cohesion energy density x k
    assert coarse["mass_flow_kgs"] == full["mass_flow_kgs"]
    for key in ("friction", "restitution", "rolling_friction"):
        np.testing.assert_array_equal(coarse[key], full[key])
    np.testing.assert_allclose(coarse["cohesion_matrix"], 2 * full["cohesion_matrix"])
    # the neighbour list and bins follow the parcel
    assert coarse["skin_m"] == pytest.approx(2 * full["skin_m"])
    assert coarse["bin_size_m"] == pytest.approx(2 * full["bin_size_m"])


def test_the_deck_says_coarse_graining_is_applied_by_chute(paper_case_dict):
    text = _deck(paper_case_dict, 1.5)[0]
    assert "# Coarse-grained (dem.coarse_graining = 1.5)" in text
    assert "x dem.coarse_graining = 1.5" in text  # on each particle template
    assert "Coarse-grained" not in _deck(paper_case_dict, 1.0)[0]


@pytest.mark.parametrize("bad", [0.5, 0.99, 0, -2, 11, "two"])
def test_factor_below_one_or_absurd_is_refused_with_its_key_path(paper_case_dict, bad):
    with pytest.raises(CaseError) as err:
        case_from_mapping(_with_k(paper_case_dict, bad), "x.yaml")
    assert "dem.coarse_graining" in str(err.value)


def test_analysis_lengths_are_the_papers_at_full_size_and_physical_when_coarse():
    d = 0.00465
    full = analysis_lengths(d, d)
    assert (full.layer_m, full.near_m, full.edge_offset_m) == pytest.approx((d, 2 * d, 0.0))
    coarse = analysis_lengths(d, 3 * d)
    # the parcel's surface within half a physical diameter of the liner, as at k = 1
    assert coarse.layer_m - 1.5 * d == pytest.approx(full.layer_m - 0.5 * d)
    assert coarse.edge_offset_m == pytest.approx(d)
    with pytest.raises(ValueError):
        analysis_lengths(d, 0.5 * d)


@pytest.mark.dem
@pytest.mark.skipif(shutil.which("liggghts") is None, reason="LIGGGHTS is not installed (make setup installs it)")
def test_a_coarse_grained_smoke_run_inserts_the_feed_rate_in_parcels(tmp_path):
    """The smoke case at k = 2: 5 mm particles as 10 mm parcels, 0.6 s (a few seconds on one core).

    Tolerance: inserted mass within one insertion batch of feed rate x time: insert/stream
    fills the extruded volume ahead, the mass that crosses the extrude length at the
    insertion speed (0.03 m at 2 m/s: 15 ms of feed, 2.5 % of a 0.6 s run)."""
    data = yaml.safe_load((CASES / "smoke_hood.yaml").read_text())
    data["dem"].update(particle_diameter_m=0.005, coarse_graining=2.0, duration_s=0.6)
    for rec in data.get("recordings", []):
        rec["file"] = str(CASES / rec["file"])
    case_file = tmp_path / "smoke_cg2.yaml"
    case_file.write_text(yaml.safe_dump(data, sort_keys=False))
    out = tmp_path / "run"
    res = CliRunner().invoke(cli, ["dem", "run", str(case_file), "--out", str(out), "--no-analyse"])
    assert res.exit_code == 0, res.output
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["coarse_graining"] == 2.0
    assert manifest["physical_particle_diameters_m"] == [0.005]
    assert manifest["particle_diameters_m"] == [pytest.approx(0.010)]
    frame = list(iter_frames(dump_files(out / "dumps")[-1]))[-1]
    assert frame.n_atoms > 100
    np.testing.assert_allclose(frame["radius"], 0.005)
    np.testing.assert_allclose(frame["mass"], 919.2 * math.pi / 6 * 0.010**3, rtol=1e-6)
    fed = manifest["mass_flow_kgs"] * 0.6
    batch = manifest["mass_flow_kgs"] * 0.03 / 2.0
    assert abs(manifest["inserted_kg"] - fed) <= batch
