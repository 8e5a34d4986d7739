"""The error model's recorded terms (chutecli/analysis/structural_terms.json) are what the
recorded structural study says (cases/diagnose/results/structural/, written by
benchmarks/structural_uncertainty.py from real smoke DEM runs): the package copy and the record
agree, and the set-up term is recomputed from the runs' recorded launches."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from benchmarks.structural_uncertainty import DEFAULT_RECORD, TERMS, setup_shares, terms_from
from chutecli.analysis import uncertainty as unc


def test_package_terms_are_the_recorded_study():
    st = json.loads((DEFAULT_RECORD / "structural.json").read_text())
    mf = json.loads((DEFAULT_RECORD / "model_form.json").read_text())
    packaged = json.loads(TERMS.read_text())
    rebuilt = json.loads(json.dumps(terms_from(st, mf, packaged["source"]), allow_nan=True))
    assert json.dumps(rebuilt, sort_keys=True) == json.dumps(packaged, sort_keys=True)


def test_set_up_term_is_recomputed_from_the_recorded_launches():
    # launch.csv: each variant's launch against its case's base run (10 real smoke runs); the
    # independent factors add in quadrature, the seed scatter removed; exact to rounding
    launch = pd.read_csv(DEFAULT_RECORD / "launch.csv")
    got = setup_shares(launch)
    recorded = json.loads((DEFAULT_RECORD / "structural.json").read_text())["setup"]
    for key in ("launch_speed_share", "launch_angle_deg"):
        assert got[key] == pytest.approx(recorded[key], rel=1e-9)
        factors = got[f"{key}_factors"]
        seed = got[f"{key}_seed_scatter"]
        assert got[key] == pytest.approx(math.sqrt(sum(max(d * d - 2 * seed * seed, 0) for d in factors.values())))
    sigmas = unc.setup_sigmas()
    assert sigmas["launch_speed"] == pytest.approx(recorded["launch_speed_share"])
    assert sigmas["launch_angle"] == pytest.approx(recorded["launch_angle_deg"])


def test_terms_in_place_replace_the_recorded_ones_only_inside_the_block():
    recorded = unc.structural_terms()
    changed = {**recorded, "structural": {**recorded["structural"], "setup": {"launch_speed_share": 0.5,
                                                                              "launch_angle_deg": 0.0}}}
    with unc.terms_in_place(changed):
        assert unc.setup_sigmas() == {"launch_speed": 0.5, "launch_angle": 0.0}
    assert unc.structural_terms() is recorded
