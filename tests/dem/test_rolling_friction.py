"""``material.rolling_friction``: one μ_r on every contact, in every deck, and its mapping
to the paper's restraint (chutecli/dem/rolling.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from chutecli.calibrate.bench import bench_context, render_bench_deck
from chutecli.dem.deck import deck_context, render_deck
from chutecli.dem.rolling import restraint_to_rolling_friction, rolling_friction_to_restraint
from chutecli.errors import CaseError
from chutecli.geometry.transfer import transfer_meshes
from chutecli.predict.trajectory import free_stream_reach_m
from chutecli.spec.loader import load_case
from chutecli.spec.overrides import with_overrides
from tests.conftest import CASES

SLUMP = CASES / "calibration" / "uow_pellets_slump.yaml"
HOPPER = CASES / "calibration" / "uow_pellets_hopper.yaml"
HOOD = CASES / "uow_hood_2mps_5tph.yaml"


def test_mapping_ends_and_a_closed_form_point():
    assert restraint_to_rolling_friction(0.0, 0.222) == 0.0
    assert restraint_to_rolling_friction(1.0, 0.222) == pytest.approx(0.222)
    # r = 0.63: 1 - 0.37^2 = 0.8631 of the contacts touch a restrained particle
    assert restraint_to_rolling_friction(0.63, 0.222) == pytest.approx(0.222 * 0.8631, rel=1e-12)
    with pytest.raises(ValueError):
        rolling_friction_to_restraint(0.3, 0.222)  # above the sliding friction: no restraint gives it
    with pytest.raises(ValueError):
        restraint_to_rolling_friction(1.2, 0.222)


@given(st.floats(0, 1), st.floats(0.01, 1.5))
def test_mapping_inverts(r, mu):
    assert rolling_friction_to_restraint(restraint_to_rolling_friction(r, mu), mu) == pytest.approx(r, abs=1e-6)


@pytest.mark.parametrize("restraint", [0.0, 0.3, 0.63, 0.88, 1.0])
def test_mapping_is_the_contact_average_of_the_two_population_deck(restraint):
    """The deck's particle-pair μ_r table, averaged over random contacts (a pair of types
    drawn with the populations' shares), is the mapping: the mapping describes the deck."""
    case = with_overrides(load_case(SLUMP), {"material.restraint": restraint})
    ctx = bench_context(case, "slump")
    mur = np.asarray(ctx["rolling_friction"])
    share = np.zeros(2)
    share[ctx["restrained_type"] - 1] = restraint
    share[ctx["free_type"] - 1] += 1 - restraint
    mean = float(share @ mur[:2, :2] @ share)
    assert mean == pytest.approx(restraint_to_rolling_friction(restraint, case.material.particle_friction), abs=1e-12)


@pytest.mark.parametrize("test, path", [("slump", SLUMP), ("hopper", HOPPER)])
def test_bench_decks_take_one_coefficient_on_every_contact(test, path):
    case = with_overrides(load_case(path), {"material.rolling_friction": 0.17, "material.restraint": 0.63})
    ctx = bench_context(case, test)
    assert {t["type"] for t in ctx["templates"]} == {1}  # one population: restraint is not used
    assert np.all(np.asarray(ctx["rolling_friction"]) == 0.17)
    text = render_bench_deck(case, test)[0]
    assert "material.rolling_friction = 0.17 on every contact" in text
    assert "coefficientRollingFriction" in text and "share 0.63" not in text


def test_transfer_deck_takes_it_and_coarse_graining_keeps_it():
    case = with_overrides(load_case(HOOD), {"material.rolling_friction": 0.1, "dem.coarse_graining": 1.5})
    ctx = deck_context(case, transfer_meshes(case, free_stream_reach_m=free_stream_reach_m(case)))
    assert np.all(np.asarray(ctx["rolling_friction"]) == 0.1)  # a coefficient: unchanged by k [docs/coarse-graining.md]
    assert "material.rolling_friction = 0.1 on every contact" in render_deck(case)[0]


def test_without_it_the_restraint_deck_is_unchanged():
    case = load_case(SLUMP)
    assert case.material.rolling_friction is None
    assert "rolling friction from material.restraint = 0.8" in render_bench_deck(case, "slump")[0]


def test_out_of_range_names_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SLUMP.read_text().replace("  restraint: 0.8", "  rolling_friction: 1.4\n  restraint: 0.8"))
    with pytest.raises(CaseError) as info:
        load_case(bad)
    assert info.value.key == "material.rolling_friction"
