"""Changed copies of a case: one dotted key path per changed value.

The diagnosis, the synthetic-recording proof, the calibrations and the sweeps all run
a case "as given, except ...".  They name the exception the way a user writes it in a
case file - ``liners.polystone.wall_friction`` - and get back a new, fully validated
:class:`~chutecli.spec.model.Case`; a bad key or value is a :class:`CaseError` naming
that key, exactly as the loader would report it.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any, Mapping

import yaml

from chutecli.errors import CaseError
from chutecli.io import write_text
from chutecli.spec.loader import case_from_mapping
from chutecli.spec.model import Case


def _set(tree: dict, path: str, value: Any, source: str) -> None:
    parts = path.split(".")
    node: Any = tree
    for i, part in enumerate(parts[:-1]):
        here = ".".join(parts[: i + 1])
        if isinstance(node, list):
            raise CaseError(source, here, "lists cannot be changed by key path")
        if node.get(part) is None:
            node[part] = {}
        elif not isinstance(node[part], dict):
            raise CaseError(source, here, f"expected a section, got a value ({node[part]!r})")
        node = node[part]
    node[parts[-1]] = value


def with_overrides(case: Case, overrides: Mapping[str, Any], *, name_suffix: str | None = None) -> Case:
    """Return a validated copy of ``case`` with each dotted key path set to its value.

    Parameters
    ----------
    case : the case as loaded
    overrides : ``{"liners.polystone.wall_friction": 0.35, "dem.air_drag": True}``
    name_suffix : appended to the case's name (so outputs say what was changed)

    Raises
    ------
    CaseError
        An unknown key or a value outside its range, naming the key path.
    """
    source = case.source or "<case>"
    data = copy.deepcopy(case.model_dump(mode="python", exclude_unset=False))
    for path, value in overrides.items():
        if not path or path.startswith(".") or path.endswith("."):
            raise CaseError(source, path, "expected a dotted key path such as liners.polystone.wall_friction")
        _set(data, path, value, source)
    if name_suffix:
        data["name"] = f"{data['name']} {name_suffix}"
    # Relative recording paths stay relative to the original case's folder.
    return case_from_mapping(data, source)


def parse_value(text: str) -> Any:
    """One value as written on a command line, read as YAML (``0.35``, ``true``, ``[1, 2]``)."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def parse_assignment(text: str) -> tuple[str, list[Any]]:
    """``key.path=v1,v2,...`` into the key path and its list of values."""
    if "=" not in text:
        raise ValueError(f"expected KEY=VALUE[,VALUE...], got {text!r}")
    key, _, values = text.partition("=")
    key = key.strip()
    items = [parse_value(v.strip()) for v in values.split(",") if v.strip()]
    if not key or not items:
        raise ValueError(f"expected KEY=VALUE[,VALUE...], got {text!r}")
    return key, items


def write_case(case: Case, path: str | Path, *, header: str = "", recordings_from: str | Path | None = None) -> Path:
    """Write ``case`` as a YAML case file that :func:`load_case` reads back to an equal case.

    ``recordings_from`` is the folder the case's recording paths are relative to; they
    are rewritten relative to the new file's folder.
    """
    path = Path(path)
    data = case.model_dump(mode="json", exclude_defaults=True)
    data["name"] = case.name
    if recordings_from is not None and data.get("recordings"):
        for rec in data["recordings"]:
            absolute = (Path(recordings_from) / rec["file"]).resolve()
            rec["file"] = os.path.relpath(absolute, path.parent.resolve())
    text = yaml.safe_dump(data, sort_keys=False, allow_unicode=True)
    lines = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    return write_text(path, lines + text)
