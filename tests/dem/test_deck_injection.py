"""Nothing from a case file reaches a LIGGGHTS deck as a command the case did not ask for.

Two lines of defence, each tested on its own: the loader refuses hostile names in every
text field of a case (exit 2, one line), and the deck's Jinja environment, given a case
built past the loader, either refuses the value or writes a deck whose commands are
exactly those of the clean deck.  A deck's commands are read the way LIGGGHTS reads
them: a line ending in ``&`` continues on the next (also inside a comment), ``#``
starts a comment, the first word is the command.
"""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from chutecli.calibrate.bench import render_bench_deck
from chutecli.cli.main import cli
from chutecli.dem.deck import deck_value, environment, render_deck
from chutecli.spec.loader import load_case
from tests.conftest import CASES, set_key

SMOKE = CASES / "smoke_hood.yaml"
BENCH = {"slump": CASES / "calibration" / "smoke_slump.yaml", "hopper": CASES / "calibration" / "smoke_hopper.yaml"}

HOSTILE = [
    "x\nshell touch PWNED",
    "x\r\nshell touch PWNED",
    "x &",
    "x & \nshell touch PWNED",
    "${shell}",
    "x\"; shell touch PWNED",
    "x # y\nprint $(touch PWNED)",
    "x\u2028shell touch PWNED",  # a Unicode line separator
]


def deck_commands(text: str) -> list[str]:
    """The sequence of commands in a deck, as LIGGGHTS splits it into commands."""
    commands, pending = [], ""
    for line in text.splitlines():
        line = pending + line
        if line.rstrip().endswith("&"):
            pending = line.rstrip()[:-1] + " "
            continue
        pending = ""
        words = line.split("#", 1)[0].split()
        if words:
            commands.append(words[0])
    return commands


def _with_liner_name(case, name: str):
    """The case with its hood's liner renamed to ``name`` everywhere, built past the loader's validation."""
    old = case.hood.liner
    liners = dict(case.liners)
    liners[name] = liners.pop(old)
    update = {"liners": liners}
    for section in ("feed_conveyor", "hood", "spoon", "receiving_conveyor"):
        obj = getattr(case, section)
        if obj is not None and obj.liner == old:
            update[section] = obj.model_copy(update={"liner": name})
    return case.model_copy(update=update)


@pytest.mark.parametrize("hostile", HOSTILE, ids=range(len(HOSTILE)))
def test_deck_from_a_case_past_the_loader_has_only_the_clean_commands(hostile):
    clean_case = load_case(SMOKE)
    clean = deck_commands(render_deck(clean_case)[0])
    for case in (
        _with_liner_name(clean_case, hostile),
        clean_case.model_copy(update={"name": hostile, "description": hostile}),
    ):
        try:
            text = render_deck(case)[0]
        except ValueError as exc:  # refused at render time: fine, nothing was written
            assert "refusing to write" in str(exc)
            continue
        assert deck_commands(text) == clean
        assert "PWNED" not in text or all("PWNED" not in line.split("#", 1)[0] for line in text.splitlines())


def test_case_file_name_reaches_the_deck_as_comment_only():
    case = load_case(SMOKE)
    case._source = "/tmp/x\nshell touch PWNED &.yaml"
    assert deck_commands(render_deck(case)[0]) == deck_commands(render_deck(load_case(SMOKE))[0])


@pytest.mark.parametrize("test", ["slump", "hopper"])
def test_bench_decks_from_hostile_liner_names(test):
    clean_case = load_case(BENCH[test])
    clean = deck_commands(render_bench_deck(clean_case, test)[0])
    key = "tube_liner" if test == "slump" else "hopper_liner"
    settings = getattr(clean_case.calibration, test)
    old = getattr(settings, key)
    for hostile in HOSTILE:
        liners = dict(clean_case.liners)
        liners[hostile] = liners.pop(old)
        calibration = clean_case.calibration.model_copy(
            update={test: settings.model_copy(update={key: hostile})})
        case = clean_case.model_copy(update={"liners": liners, "calibration": calibration, "name": hostile})
        try:
            text = render_bench_deck(case, test)[0]
        except ValueError as exc:
            assert "refusing to write" in str(exc)
            continue
        assert deck_commands(text) == clean


def test_finalize_refuses_plain_text_that_is_not_deck_words():
    env = environment()
    assert env.from_string("fix {{ name }} all").render(name="hood_sides") == "fix hood_sides all"
    for bad in HOSTILE + ["a,b", "a=b", "a;b", "a'b"]:
        with pytest.raises(ValueError, match="refusing to write"):
            env.from_string("fix {{ name }} all").render(name=bad)
    # The filters' own output passes: comment text is made safe, not refused.
    assert env.from_string("# {{ t | lmp_comment }}").render(t="a\nshell $x & y") == "# a shell x y"
    assert deck_value(3) == "3" and deck_value(0.1 + 0.2) == "0.3"


TEXT_FIELDS = [
    # (dotted key, a hostile value for it)
    ("name", "x\nshell touch PWNED"),
    ("description", "x\nshell touch PWNED"),
    ("liners.polystone\nshell touch PWNED", {"wall_friction": 0.3}),
    ("liners.a&b", {"wall_friction": 0.3}),
    ("liners.$x", {"wall_friction": 0.3}),
    ("feed_conveyor.liner", "belt\nshell touch PWNED"),
    ("hood.liner", "polystone\nshell touch PWNED"),
    ("spoon.liner", "polystone #"),
    ("receiving_conveyor.liner", "belt&"),
    ("calibration", {"slump": {"tube_liner": "acrylic\nshell touch PWNED"}}),
    ("calibration", {"hopper": {"surface_liner": "belt$x"}}),
    ("recordings", [{"zone": "hood", "file": "recordings/uow_hood_2mps_5tph.csv", "label": "a\nshell touch PWNED"}]),
    ("dem", {"rolling_model": "epsd2\nshell touch PWNED"}),
    ("material.terminal_velocity_method", "pettyjohn\nshell"),
]


@pytest.mark.parametrize("key,value", TEXT_FIELDS, ids=[k.split("\n")[0] for k, _ in TEXT_FIELDS])
def test_loader_refuses_hostile_text_in_every_field(paper_case_dict, write_case, tmp_path, key, value):
    if key.startswith("liners.") and key.count(".") == 1:
        data = dict(paper_case_dict, liners={**paper_case_dict["liners"], key.split(".", 1)[1]: value})
    else:
        data = set_key(paper_case_dict, key, value)
    path = write_case(data)
    result = CliRunner().invoke(cli, ["check", str(path)])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"Error: {path}: ")
    assert "PWNED" not in lines[0] or "\\n" in lines[0]  # a key or value is shown quoted, never as a new line
