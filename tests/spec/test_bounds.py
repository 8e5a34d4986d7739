"""Every bounded number of the case at each end of its bounds (``slow``: also 0.1 % inside and
outside them) is either refused by the loader in one line or runs through the models: the reach
check, Roberts' flow, every trajectory method and (``slow``) the DEM deck.  This is the
"whatever check accepts, every command can run" rule at the places it is most likely to
break."""

from __future__ import annotations

import copy
import typing

import annotated_types as at
import pytest
import yaml

from chutecli.dem.deck import render_deck
from chutecli.errors import CaseError
from chutecli.predict.trajectory import study_trajectories
from chutecli.predict.transfer import check_reachable, predict_flow
from chutecli.spec import model as m
from chutecli.spec.loader import case_from_mapping
from tests.conftest import HOOD_5TPH

SECTIONS = {"material": m.Material, "feed_conveyor": m.FeedConveyor, "hood": m.Hood, "spoon": m.Spoon,
            "receiving_conveyor": m.ReceivingConveyor, "chute_flow": m.ChuteFlow, "environment": m.Environment,
            "trajectory": m.Trajectory, "dem": m.DEM}


def _bounds(field) -> tuple[float | None, float | None]:
    lo = hi = None
    metadata = list(field.metadata)
    for arg in typing.get_args(field.annotation):
        metadata += list(getattr(arg, "__metadata__", ()))
    for meta in metadata:
        for c in getattr(meta, "metadata", [meta]):
            if isinstance(c, (at.Ge, at.Gt)):
                lo = getattr(c, "ge", getattr(c, "gt", None))
            if isinstance(c, (at.Le, at.Lt)):
                hi = getattr(c, "le", getattr(c, "lt", None))
    return lo, hi


def _variants(sections, nudged: bool):
    for section in sections:
        for key, field in SECTIONS[section].model_fields.items():
            lo, hi = _bounds(field)
            for end in (lo, hi):
                if end is None:
                    continue
                near = ({end * 1.001, end * 0.999} if end else {1e-9, -1e-9}) if nudged else set()
                for value in {end} | near:
                    yield f"{section}.{key}={value:g}", section, key, value


def _run(section, key, value, render):
    data = yaml.safe_load(HOOD_5TPH.read_text())
    data.pop("recordings")
    data.setdefault(section, {})[key] = value
    try:
        case = case_from_mapping(copy.deepcopy(data), "edge.yaml")
        check_reachable(case)
    except CaseError as err:
        assert "\n" not in str(err)
        return
    try:
        flow = predict_flow(case)
        flow.table()
        flow.summary()
        study_trajectories(case).table()
        if render:
            render_deck(case)
    except CaseError as err:  # a stated refusal of the model, with its key
        assert "\n" not in str(err)


FAST = list(_variants([s for s in SECTIONS if s != "dem"], nudged=False))
NUDGED = list(_variants([s for s in SECTIONS if s != "dem"], nudged=True))
DEM = list(_variants(["dem", "material"], nudged=True))


@pytest.mark.parametrize("label,section,key,value", FAST, ids=[v[0] for v in FAST])
def test_bounds_run_or_refuse(label, section, key, value):
    _run(section, key, value, render=False)


@pytest.mark.slow
@pytest.mark.parametrize("label,section,key,value", NUDGED, ids=[v[0] for v in NUDGED])
def test_bounds_nudged_run_or_refuse(label, section, key, value):
    _run(section, key, value, render=False)


@pytest.mark.slow
@pytest.mark.parametrize("label,section,key,value", DEM, ids=[v[0] for v in DEM])
def test_bounds_render_a_deck_or_refuse(label, section, key, value):
    _run(section, key, value, render=True)
