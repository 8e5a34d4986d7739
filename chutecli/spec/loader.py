"""Read and validate a case file: the one way into the tool for user input.

:func:`load_case` raises :class:`~chutecli.errors.CaseError` naming the file, the key
path and what was expected; it never uses ``assert`` and never shows a traceback's
worth of pydantic detail.  YAML is read with a safe loader that also rejects duplicate
keys, since a silently dropped duplicate is a wrong answer with no error.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from chutecli.errors import CaseError
from chutecli.spec.model import Case


class _StrictSafeLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    mapping: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in mapping:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        mapping[key] = loader.construct_object(value_node, deep=deep)
    return mapping


_StrictSafeLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_text(path: str | Path) -> str:
    """A user's input file as text; a missing or unreadable file is a one-line :class:`CaseError`."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CaseError(path, "", "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(path, "", f"cannot be read ({exc.__class__.__name__}: {exc})") from None


def data_lines(text: str) -> list[tuple[int, str]]:
    """The (1-based line number, line) pairs of a CSV text that are neither blank nor ``#`` comments."""
    return [(i, line) for i, line in enumerate(text.splitlines(), start=1) if line.strip() and not line.lstrip().startswith("#")]


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file safely; syntax problems become a one-line :class:`CaseError`."""
    path = Path(path)
    text = read_text(path)
    try:
        return yaml.load(text, Loader=_StrictSafeLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise CaseError(path, "", f"not valid YAML{where}: {problem}") from None


def key_path(loc: tuple) -> str:
    """Render a pydantic location as a dotted key path with list indices."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


_BOUNDS = {
    "greater_than": ("gt", "greater than"),
    "greater_than_equal": ("ge", "greater than or equal to"),
    "less_than": ("lt", "less than"),
    "less_than_equal": ("le", "less than or equal to"),
}
_EXPECTED = {
    "float_parsing": "a number",
    "float_type": "a number",
    "int_parsing": "a whole number",
    "int_type": "a whole number",
    "bool_parsing": "true or false",
    "bool_type": "true or false",
    "string_type": "text",
    "dict_type": "a mapping of keys",
    "model_type": "a mapping of keys",
    "model_attributes_type": "a mapping of keys",
    "list_type": "a list",
    "tuple_type": "a list",
    "finite_number": "a finite number",
}


def _describe(error: dict) -> str:
    """One line saying what was expected and what was given."""
    kind = error["type"]
    given = error.get("input")
    ctx = error.get("ctx") or {}
    shown = repr(given) if isinstance(given, (int, float, str, bool)) or given is None else type(given).__name__
    if kind == "missing":
        return "missing required key"
    if kind == "extra_forbidden":
        return "unknown key (check the spelling and the unit suffix)"
    if kind in _BOUNDS:
        key, words = _BOUNDS[kind]
        bound = ctx.get(key)
        bound = f"{bound:g}" if isinstance(bound, (int, float)) else bound
        return f"expected a value {words} {bound}, got {shown}"
    if kind in _EXPECTED:
        return f"expected {_EXPECTED[kind]}, got {shown}"
    if kind in ("too_short", "too_long"):
        return f"expected {ctx.get('min_length', ctx.get('max_length'))} items, got {ctx.get('actual_length')}"
    if kind == "literal_error":
        return f"expected one of {ctx.get('expected')}, got {shown}"
    msg = error["msg"]
    if msg.startswith("Value error, "):
        return msg[len("Value error, "):]
    return f"{msg[0].lower() + msg[1:]}, got {shown}"


def _model_loc(error: dict) -> tuple:
    # Pydantic appends the Literal's value or a union member name to the location;
    # users know only their own keys, so drop what is not a key or index.
    loc = tuple(error["loc"])
    if error["type"] == "literal_error" and loc and isinstance(loc[-1], str) and loc[-1].startswith("'"):
        loc = loc[:-1]
    return loc


def case_from_mapping(data: Any, source: str | Path = "<case>") -> Case:
    """Validate an already-parsed mapping into a :class:`Case`."""
    if not isinstance(data, dict):
        raise CaseError(source, "", f"expected a mapping of sections at the top level, got {type(data).__name__}")
    try:
        case = Case.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        raise CaseError(source, key_path(_model_loc(first)), _describe(first)) from None
    _check_references(case, source)
    case._source = str(source)
    return case


def _check_references(case: Case, source: str | Path) -> None:
    sections = {
        "feed_conveyor": case.feed_conveyor,
        "hood": case.hood,
        "spoon": case.spoon,
        "receiving_conveyor": case.receiving_conveyor,
    }
    for name, section in sections.items():
        if section is not None and section.liner not in case.liners:
            known = ", ".join(sorted(case.liners)) or "none defined"
            raise CaseError(source, f"{name}.liner", f"unknown liner {section.liner!r} (liners: {known})")
    if case.hood is None and case.chute_flow.hood_entry is not None:
        raise CaseError(source, "chute_flow.hood_entry", "given but the case has no hood")
    if case.spoon is None and case.chute_flow.spoon_entry is not None:
        raise CaseError(source, "chute_flow.spoon_entry", "given but the case has no spoon")
    for arc_name, entry in (("hood", case.chute_flow.hood_entry), ("spoon", case.chute_flow.spoon_entry)):
        arc = getattr(case, arc_name)
        if entry is None or arc is None:
            continue
        lo, hi = sorted((arc.theta_start_deg, arc.theta_end_deg))
        if not lo <= entry.theta_deg <= hi:
            raise CaseError(
                source,
                f"chute_flow.{arc_name}_entry.theta_deg",
                f"expected an angle on the {arc_name}'s arc ({lo:g}..{hi:g} deg), got {entry.theta_deg:g}",
            )


def load_case(path: str | Path, *, check_physics: bool = True) -> Case:
    """Read, validate and cross-check a case file.

    Parameters
    ----------
    path : the YAML case file
    check_physics : also check what needs the models: that the discharged stream reaches
        the hood (or spoon) it is meant to meet, and that every recording file exists
        and is well formed

    Raises
    ------
    CaseError
        With the file, the key path and what was expected.
    """
    path = Path(path)
    case = case_from_mapping(read_yaml(path), path)
    if check_physics:
        # Imported here: the loader stays importable without the physics stack.
        from chutecli.spec.recordings import load_recordings
        from chutecli.predict.transfer import check_reachable

        load_recordings(case)
        check_reachable(case)
    return case
