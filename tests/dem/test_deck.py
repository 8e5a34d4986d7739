"""The rendered deck: Jinja set-up, filters, physics switches and a reference file."""

from __future__ import annotations

import math

import jinja2
import numpy as np
import pytest

from chutecli.dem.deck import deck_context, environment, fmt, lmp_comment, lmp_matrix, render_deck
from chutecli.errors import CaseError
from chutecli.geometry.transfer import transfer_meshes
from chutecli.spec.loader import case_from_mapping, load_case
from tests.conftest import CASES, ROOT, set_key

SMOKE = CASES / "smoke_hood.yaml"
REFERENCE = ROOT / "tests" / "data" / "smoke_hood.in.reference"


def test_filters():
    assert fmt(2.0) == "2" and fmt(0.1 + 0.2) == "0.3" and fmt(7) == "7" and fmt(1.25e-5) == "1.25e-05"
    with pytest.raises(ValueError):
        fmt(float("nan"))
    with pytest.raises(TypeError):
        fmt(True)
    assert lmp_matrix([[1, 2], [3, 4]]) == "    1 2 &\n    3 4"
    assert lmp_comment("a\nb  $x") == "a b x"


def test_undefined_variables_are_errors():
    env = environment()
    with pytest.raises(jinja2.UndefinedError):
        env.from_string("timestep {{ nope }}").render()


def test_reference_deck():
    """The smoke case renders exactly to the reviewed reference deck.

    After a deliberate change to the templates, regenerate it with
    ``python -c "from chutecli.dem.deck import render_deck; from chutecli.spec.loader import load_case;
    print(render_deck(load_case('cases/smoke_hood.yaml'))[0], end='')" > tests/data/smoke_hood.in.reference``
    and review the diff.
    """
    text = render_deck(load_case(SMOKE))[0]
    assert text == REFERENCE.read_text()


def test_every_value_names_its_case_key():
    text = render_deck(load_case(SMOKE))[0]
    for key in ("material.youngs_modulus_pa", "material.poisson_ratio", "material.restitution", "material.restraint",
                "dem.timestep_fraction", "feed_conveyor.feed_rate_tph", "feed_conveyor.belt_speed_mps",
                "receiving_conveyor.belt_speed_mps", "dem.belt_slip_factor", "dem.air_drag"):
        assert key in text, key


def test_restraint_maps_to_two_populations(paper_case_dict):
    case = case_from_mapping(set_key(paper_case_dict, "material.restraint", 0.8), "x.yaml")
    ctx = deck_context(case, transfer_meshes(case))
    fractions = {t["type"]: t["fraction"] for t in ctx["templates"]}
    assert fractions == pytest.approx({1: 0.2, 2: 0.8})
    mu, mur = np.asarray(ctx["friction"]), np.asarray(ctx["rolling_friction"])
    r = ctx["restrained_type"] - 1
    assert (ctx["free_type"], ctx["restrained_type"]) == (1, 2)
    assert np.allclose(mur[r], mu[r]) and np.allclose(mur[:, r], mu[:, r])  # restrained: μ_r = μ
    assert mur[0, 0] == 0 and np.all(mur[0, 2:] == 0)  # free rollers
    # wall friction per liner: polystone on the hood and spoon, belt on the belts
    text = render_deck(case)[0]
    assert "0.222 0.222 0.48 0.282" in text


def test_fully_free_and_fully_restrained(paper_case_dict):
    """A single population is always atom type 1 (LIGGGHTS refuses granular runs
    whose particle types do not start at 1: "Atom types must start from 1")."""
    for value, population in ((0.0, "free"), (1.0, "restrained")):
        case = case_from_mapping(set_key(paper_case_dict, "material.restraint", value), "x.yaml")
        ctx = deck_context(case, transfer_meshes(case))
        assert {t["type"] for t in ctx["templates"]} == {1}
        assert ctx[f"{population}_type"] == 1
        mur = np.asarray(ctx["rolling_friction"])
        if population == "restrained":
            assert np.allclose(mur[0], np.asarray(ctx["friction"])[0])
        else:  # free rollers meet no rolling resistance from each other or the liners
            assert mur[0, 0] == 0 and np.all(mur[0, 2:] == 0)


def test_physics_switches_default_off_and_turn_on(paper_case_dict):
    base = render_deck(case_from_mapping(paper_case_dict, "x.yaml"))[0]
    assert "addforce" not in base and "cohesion" not in base.split("# ---- contact model")[1].split("\n")[1]
    data = set_key(paper_case_dict, "dem", {"air_drag": True, "cohesion_energy_density_jm3": 3000.0, "belt_slip_factor": 0.9})
    text = render_deck(case_from_mapping(data, "x.yaml"))[0]
    assert "fix drag all addforce v_drag_x v_drag_y v_drag_z" in text
    # k = g / v_t^2 with the case's terminal velocity 6.675 m/s
    assert f"variable drag_k equal {fmt(9.81 / 6.675**2)}" in text
    assert "pair_style    gran model hertz tangential history cohesion sjkr rolling_friction epsd2" in text
    assert "cohesionEnergyDensity" in text
    omega = 0.9 * 2.0 / 0.156
    assert f"omega {fmt(omega)}" in text


def test_unstable_timestep_is_refused(paper_case_dict):
    data = set_key(paper_case_dict, "dem", {"timestep_fraction": 0.45})
    with pytest.raises(CaseError) as info:
        render_deck(case_from_mapping(data, "x.yaml"))
    assert info.value.key == "dem.timestep_fraction" and "unstable time step" in info.value.message


def test_domain_split_across_the_belt():
    case = load_case(SMOKE)
    assert deck_context(case, transfer_meshes(case), n_procs=2)["processors"] == (1, 2, 1)
    assert deck_context(case, transfer_meshes(case), n_procs=1)["processors"] == (1, 1, 1)


def test_insertion_rate_and_velocity_follow_the_case():
    case = load_case(SMOKE)
    ctx = deck_context(case, transfer_meshes(case))
    assert ctx["mass_flow_kgs"] == pytest.approx(5000 / 3600)
    vx, vy, vz = ctx["insert_velocity"]
    assert np.hypot(vx, vz) == pytest.approx(2.0) and vy == 0
    assert np.degrees(np.arctan2(vz, vx)) == pytest.approx(5.0)


def test_belt_slip_slows_belt_pulley_and_insertion_alike(paper_case_dict):
    # the burden moves at slip x belt speed everywhere upstream of the discharge: a
    # slower pulley alone would not slow a stream that leaves at the tangent point
    data = {**paper_case_dict, "dem": {"belt_slip_factor": 0.9}}
    ctx = deck_context(case_from_mapping(data, "x.yaml"), transfer_meshes(case_from_mapping(data, "x.yaml")))
    beta = math.radians(paper_case_dict["feed_conveyor"]["inclination_deg"])
    vb = 0.9 * paper_case_dict["feed_conveyor"]["belt_speed_mps"]
    assert ctx["insert_velocity"][0] == pytest.approx(vb * math.cos(beta))
    text = render_deck(case_from_mapping(data, "x.yaml"))[0]
    assert f"surface_vel {fmt(vb * math.cos(beta))} 0.0 {fmt(vb * math.sin(beta))}" in text
    r_b = paper_case_dict["feed_conveyor"]["pulley_diameter_m"] / 2 + paper_case_dict["feed_conveyor"]["belt_thickness_m"]
    assert f"omega {fmt(vb / r_b)}" in text


def test_liner_maps_off_leaves_only_the_liner_tracking_out(paper_case_dict):
    """``dem.liner_maps: false`` drops the stress/wear fixes, the liner and contact dumps (and the run
    split for the contact window); every other line of the deck is the one rendered with them."""
    on = render_deck(case_from_mapping(paper_case_dict, "x.yaml"))[0]
    data = set_key(paper_case_dict, "dem", {"liner_maps": False})
    text, _, ctx = render_deck(case_from_mapping(data, "x.yaml"))
    assert "mesh/surface/stress" in on and "wall/gran/local" in on and "mesh/vtk" in on
    for tracking in ("mesh/surface/stress", "wear finnie", "k_finnie", "wall/gran/local", "dump wall_contacts",
                     "mesh/vtk", "liner_forces"):
        assert tracking not in text, tracking
    assert text.count(" upto") == 1 and on.count(" upto") == 2  # one run, not split for the contact window
    assert ctx["liner_meshes"] == []
    kept = [line for line in on.splitlines()
            if not any(w in line for w in ("k_finnie", "wall_contacts", "liners_", "liner_forces"))
            and not (line.endswith(" upto") and line != on.splitlines()[-1])
            and not line.startswith(("# liners ", "# k_finnie", "# every particle-wall", "# dump", "    1 ",
                                     "# mesh index", "# total force of the particles"))]
    kept = [line.replace("mesh/surface/stress", "mesh/surface").replace(" wear finnie", "") for line in kept]
    assert kept == text.splitlines()


def test_liner_maps_must_be_a_flag(paper_case_dict):
    with pytest.raises(CaseError, match="dem.liner_maps"):
        case_from_mapping(set_key(paper_case_dict, "dem", {"liner_maps": "no"}), "x.yaml")
