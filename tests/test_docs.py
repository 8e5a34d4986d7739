"""The documentation site: it builds, every page is in it, every internal link and anchor resolves."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from chutecli.case_reference import case_keys, case_reference_markdown
from chutecli.spec.model import Case, Hood

ROOT = Path(__file__).resolve().parents[1]


def test_site_builds_strictly_with_every_page(tmp_path):
    """`mkdocs build --strict` fails on any warning; mkdocs.yml turns every broken internal link,
    missing anchor and page left out of the navigation into one.  No network is used."""
    site = tmp_path / "site"
    run = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    pages = [p.stem for p in (ROOT / "docs").glob("*.md")]
    for page in pages:
        built = site / ("index.html" if page == "index" else f"{page}/index.html")
        assert built.is_file(), f"docs/{page}.md is not in the site"
    cli = (site / "cli" / "index.html").read_text()
    assert 'id="chute-dem-run"' in cli and "--out" in cli  # generated from click, subcommands included
    assert "hood.radius_m" in (site / "case-file-reference" / "index.html").read_text()


def test_case_reference_lists_every_key_with_its_bounds():
    """Every field of every section appears once, with the bounds pydantic enforces."""
    sections = case_keys()
    paths = [key.path for _, _, keys in sections for key in keys]
    assert len(paths) == len(set(paths))
    top = {key.path for _, model, keys in sections if model is Case for key in keys}
    assert top == set(Case.model_fields)
    hood = {key.path: key for _, model, keys in sections if model is Hood for key in keys}
    assert set(hood) == {f"hood.{name}" for name in Hood.model_fields}
    # the bounds shown are the ones pydantic's own JSON schema states, for every numeric key
    schema = Hood.model_json_schema()["properties"]
    # (pydantic writes strict fields' bounds as gt/ge/lt/le, plain ones as JSON-schema words)
    symbols = {"exclusiveMinimum": ">", "minimum": "≥", "exclusiveMaximum": "<", "maximum": "≤",
               "gt": ">", "ge": "≥", "lt": "<", "le": "≤"}
    for name, prop in schema.items():
        prop = next((p for p in prop.get("anyOf", [prop]) if p.get("type") == "number"), prop)
        if prop.get("type") == "number":
            expected = ", ".join(f"{symbols[k]} {prop[k]:g}" for k in symbols if k in prop)
            shown = hood[f"hood.{name}"].bounds
            assert expected and sorted(shown.split(", ")) == sorted(expected.split(", ")), (name, shown, expected)
    assert hood["hood.radius_m"].unit == "m" and hood["hood.radius_m"].default == "required"
    text = case_reference_markdown()
    assert "`spoon.converging.exit_width_m`" in text and "`recordings[].zone`" in text


def test_readme_links_point_at_files_that_exist():
    readme = (ROOT / "README.md").read_text()
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
    local = [t for t in targets if not re.match(r"[a-z]+:", t)]
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, missing


def _chute_commands(text: str) -> list[str]:
    """Every `chute ...` line of the ```sh blocks, comments and continuation lines joined."""
    commands = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        for line in joined.splitlines():
            line = line.split("  #")[0].split(" # ")[0].strip()
            if line.startswith("chute "):
                commands.append(line)
    return commands


def _resolve(argv: list[str]):
    """The click command an argv names, and the arguments left for it."""
    import click

    from chutecli.cli.main import cli

    command, rest = cli, argv
    while isinstance(command, click.Group) and rest and not rest[0].startswith("-"):
        command, rest = command.commands[rest[0]], rest[1:]
    while isinstance(command, click.Group) and rest and rest[0].startswith("-"):
        rest = rest[1:]  # group options such as -q
        if rest and rest[0] in command.commands:
            command, rest = command.commands[rest[0]], rest[1:]
    return command, rest


@pytest.mark.parametrize("page", ["README.md", *sorted(p.name for p in (ROOT / "docs").glob("*.md"))])
def test_documented_commands_use_real_commands_and_options(page):
    """Every `chute` command in a copy-paste block names a real command and current (not hidden,
    deprecated) options, and in the README (whose commands run as written) every file it names exists."""
    import shlex

    path = ROOT / page if page == "README.md" else ROOT / "docs" / page
    for line in _chute_commands(path.read_text()):
        command, rest = _resolve(shlex.split(line)[1:])
        # hidden options are deprecated spellings: the documentation must use the current ones
        names = {opt for p in command.params if not getattr(p, "hidden", False)
                 for opt in getattr(p, "opts", []) + getattr(p, "secondary_opts", [])}
        for word in rest:
            if word.startswith("-"):
                assert word.split("=")[0] in names, f"{page}: {line!r}: {command.name} has no option {word}"
            elif page == "README.md" and word.startswith("cases/"):
                assert (ROOT / word).exists(), f"{page}: {line!r}: {word} does not exist"
