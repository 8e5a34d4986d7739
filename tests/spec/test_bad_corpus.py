"""The bad-input corpus (tests/data/bad/, written by its make_corpus.py): one case file per
class of bad input; ``chute check`` must refuse each with exit status 2 and exactly the
one-line message listed in expected.tsv, writing nothing."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from chutecli.cli.main import cli

BAD = Path(__file__).resolve().parents[1] / "data" / "bad"


def _expected() -> list[tuple[str, str]]:
    rows = [line.split("\t", 1) for line in (BAD / "expected.tsv").read_text().splitlines() if not line.startswith("#")]
    return [(name, message.replace("{here}", str(BAD))) for name, message in rows]


EXPECTED = _expected()


def test_corpus_lists_every_file():
    assert sorted(name for name, _ in EXPECTED) == sorted(p.name for p in BAD.glob("*.yaml"))
    assert len(EXPECTED) >= 40


@pytest.mark.parametrize("name,message", EXPECTED, ids=[name for name, _ in EXPECTED])
def test_check_refuses_each_class_in_one_line(name, message):
    path = BAD / name
    result = CliRunner().invoke(cli, ["check", str(path)])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1, result.output
    shown = lines[0]
    assert shown.startswith("Error: ")
    assert shown in (f"Error: {path}: {message}", f"Error: {message}")
