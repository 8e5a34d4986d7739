"""The bench decks: rendered from the templates with StrictUndefined, against reviewed
reference files, every value naming its case key, restraint as two populations."""

from __future__ import annotations

import json
from pathlib import Path

import jinja2
import numpy as np
import pytest

from chutecli.calibrate.bench import bench_context, render_bench_deck
from chutecli.dem.deck import environment, render_deck
from chutecli.errors import CaseError
from chutecli.spec.loader import load_case
from chutecli.spec.overrides import with_overrides
from tests.conftest import CASES, ROOT

SLUMP = CASES / "calibration" / "uow_pellets_slump.yaml"
HOPPER = CASES / "calibration" / "uow_pellets_hopper.yaml"
DATA = ROOT / "tests" / "data" / "calibrate"


@pytest.mark.parametrize("test, case", [("slump", SLUMP), ("hopper", HOPPER)])
def test_reference_deck(test, case):
    """The shipped calibration cases render exactly to the reviewed reference decks.

    After a deliberate change to the templates, regenerate them with
    ``python -c "from chutecli.calibrate.bench import render_bench_deck; from chutecli.spec.loader import load_case;
    print(render_bench_deck(load_case('cases/calibration/uow_pellets_slump.yaml'), 'slump')[0], end='')"
    > tests/data/calibrate/slump.in.reference`` (and likewise the hopper) and review the diff.
    """
    text = render_bench_deck(load_case(case), test)[0]
    assert text == (DATA / f"{test}.in.reference").read_text()


def test_the_transfer_deck_is_unchanged_by_the_bench_templates():
    """base.lmp.j2 gained a ``frame`` block for the bench decks; the transfer deck renders as before."""
    text = render_deck(load_case(CASES / "smoke_hood.yaml"))[0]
    assert text == (ROOT / "tests" / "data" / "smoke_hood.in.reference").read_text()


@pytest.mark.parametrize("template", ["slump.lmp.j2", "hopper.lmp.j2"])
def test_a_missing_value_is_an_error_not_a_blank(template):
    ctx = {k: v for k, v in bench_context(load_case(SLUMP if "slump" in template else HOPPER),
                                           template.split(".")[0]).items() if not k.startswith("_")}
    del ctx["strike_z_m"]
    with pytest.raises(jinja2.UndefinedError):
        environment().get_template(template).render(**ctx)


@pytest.mark.parametrize("test, case, keys", [
    ("slump", SLUMP, ["calibration.slump.tube_inner_diameter_m", "calibration.slump.tube_length_m",
                      "calibration.slump.lift_speed_mps", "calibration.slump.surface_liner", "calibration.slump.fill_time_s",
                      "calibration.slump.duration_s", "material.bulk_density_kgm3", "material.restraint",
                      "dem.timestep_fraction", "dem.particle_diameter_m"]),
    ("hopper", HOPPER, ["calibration.hopper.outlet_diameter_m", "outlet_height_m", "calibration.hopper.gate_speed_mps",
                        "calibration.hopper.surface_liner", "material.restraint", "dem.timestep_fraction"]),
])
def test_every_value_names_its_case_key(test, case, keys):
    text = render_bench_deck(load_case(case), test)[0]
    for key in keys:
        assert key in text, key


def test_slump_deck_fills_strikes_and_lifts():
    text, meshes, ctx = render_bench_deck(load_case(SLUMP), "slump")
    lines = text.splitlines()
    order = [next(i for i, line in enumerate(lines) if line.startswith(prefix)) for prefix in
             ("fix fill all insert/pack", "run 1", "unfix fill", "delete_atoms region above_rim", "delete_atoms region spill",
              "fix lift all move/mesh mesh tube linear 0 0 0.1")]
    assert order == sorted(order)
    assert "mesh n_meshes 2 meshes surface tube" in text
    # 1.84 s to lift by the tube's length, longer than the run: the lift never stops
    assert "unfix lift" not in text
    assert ctx["end_step"] * ctx["timestep_s"] == pytest.approx(0.5 + 1.4, rel=1e-3)


def test_hopper_gate_stops_after_its_travel():
    text, _, ctx = render_bench_deck(load_case(HOPPER), "hopper")
    assert "fix open all move/mesh mesh gate linear 0.5 0 0" in text and "unfix open" in text
    travel_s = (ctx["motion_end_step"] - ctx["fill_steps"]) * ctx["timestep_s"]
    assert travel_s == pytest.approx(ctx["motion_travel_m"] / 0.5, rel=1e-3)
    assert "variable mass_hopper equal mass(all,in_hopper)" in text
    assert "v_mass_hopper" in text.split("thermo_style")[1].splitlines()[0]


def test_bench_thermo_is_read_by_its_header_names():
    """The bench deck prints kinetic energy and a mass variable where the transfer deck prints
    the sink's mass and count: Progress reads the recorded real slump screen log
    (tests/data/bench_runs/README.md) by the header's names, so ``mass_all`` lands in
    ``thermo_mass_kg`` and nothing in ``delivered_kg`` (a bench has no sink).  The last
    thermo mass is the last recorded dump's total mass to the dumps' 6 significant digits
    (the same deterministic 1-process run; rel 1e-5)."""
    from chutecli.dem.dumps import read_dump
    from chutecli.dem.engine import Progress

    runs = Path(__file__).resolve().parents[1] / "data" / "bench_runs"
    manifest = json.loads((runs / "slump" / "run.json").read_text())
    p = Progress(duration_s=manifest["duration_s"])
    moved = sum(p.feed(line) for line in (runs / "slump_screen.log").read_text().splitlines(keepends=True))
    assert moved > 50
    assert p.thermo_header[-3:] == ["ke", "mass_all", "CPU"]
    assert p.sim_time_s == pytest.approx(manifest["sim_time_s"], rel=1e-6) and p.atoms == manifest["final_atoms"]
    assert p.delivered_kg == 0.0 and p.delivered_count == 0
    (last,) = read_dump(runs / "slump" / "dumps" / "particles_12716.dump")
    assert p.thermo_mass_kg == pytest.approx(float(last["mass"].sum()), rel=1e-5)
    assert 0 < p.kinetic_energy_j < 0.01  # the heap has settled: ~1.8 mJ left over 0.156 kg
    assert p.rayleigh_fraction == pytest.approx(manifest["timestep_fraction"], rel=1e-6)


@pytest.mark.parametrize("restraint, types", [(0.0, {1}), (1.0, {1}), (0.63, {1, 2})])
def test_restraint_populations(restraint, types):
    case = with_overrides(load_case(SLUMP), {"material.restraint": restraint})
    ctx = bench_context(case, "slump")
    assert {t["type"] for t in ctx["templates"]} == types
    assert sum(t["fraction"] for t in ctx["templates"]) == pytest.approx(1.0)
    mur, mu = np.asarray(ctx["rolling_friction"]), np.asarray(ctx["friction"])
    r = ctx["restrained_type"] - 1
    if restraint > 0:
        assert np.allclose(mur[r], mu[r])  # restrained: μ_r = μ, on the belt 0.48, the acrylic 0.346
        assert mu[r, 2] == pytest.approx(0.48) and mu[r, 3] == pytest.approx(0.346)
    if restraint < 1:
        f = ctx["free_type"] - 1
        assert mur[f, f] == 0 and np.all(mur[f, 2:] == 0)


def test_unstable_timestep_is_refused():
    case = with_overrides(load_case(SLUMP), {"dem.timestep_fraction": 0.45})
    with pytest.raises(CaseError) as info:
        render_bench_deck(case, "slump")
    assert info.value.key == "dem.timestep_fraction"
