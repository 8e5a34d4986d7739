"""Read and validate a case file: the one way into the tool for user input.

:func:`load_case` raises :class:`~chutecli.errors.CaseError` naming the file, the key
path and what was expected; it never uses ``assert`` and never shows a traceback's
worth of pydantic detail.  Files are read by :mod:`chutecli.spec.files` (safe YAML,
size and depth limits); every number is bounded by the model
(:mod:`chutecli.spec.model`); the cross-field checks here make sure that what the
models rely on holds (an entry with arc ahead of it, a receiving belt below the stream).

The loader is the bottom of the stack and imports no physics.  Whether the discharged
stream reaches the first surface needs the trajectory models:
:func:`chutecli.predict.transfer.check_reachable` does that, and ``chute check`` calls it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from chutecli.errors import CaseError
from chutecli.spec.files import data_lines, read_text, read_yaml
from chutecli.spec.model import IDENTIFIER_PATTERN, LOWEST_LEVEL_M, Case
from chutecli.spec.recordings import load_recordings

__all__ = ["case_from_mapping", "data_lines", "key_path", "load_case", "read_text", "read_yaml"]

#: Least arc a measured entry must leave ahead of the stream [deg]: the flow needs a
#: span to integrate over, and an entry at the exit is a stream that never flows.
MIN_ARC_AHEAD_DEG = 0.1
#: Least span of a hood or spoon arc [deg].
MIN_ARC_SPAN_DEG = 1.0

_KEY_LIKE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def key_path(loc: tuple) -> str:
    """Render a pydantic location as a dotted key path with list indices."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part == "[key]":  # pydantic's marker of a dict key that failed
            continue
        elif isinstance(part, str) and _KEY_LIKE.fullmatch(part):
            out += ("." if out else "") + part
        else:  # a user's key that is no name (it may hold a line break): shown quoted
            out += f"[{str(part)!r}]"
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
    if isinstance(given, float) and not math.isfinite(given):
        return f"expected a finite number, got {shown}"
    if kind in _BOUNDS:
        key, words = _BOUNDS[kind]
        bound = ctx.get(key)
        bound = f"{bound:g}" if isinstance(bound, (int, float)) else bound
        return f"expected a value {words} {bound}, got {shown}"
    if kind in _EXPECTED:
        return f"expected {_EXPECTED[kind]}, got {shown}"
    if kind == "string_pattern_mismatch" and ctx.get("pattern") == IDENTIFIER_PATTERN:
        return f"expected a name (a letter, then letters, digits or _, at most 64), got {shown}"
    if kind in ("too_short", "too_long") and isinstance(given, str):
        kind = "string_" + kind
    if kind in ("too_short", "too_long"):
        if "min_length" in ctx:
            return f"expected at least {ctx['min_length']} item(s), got {ctx.get('actual_length')}"
        return f"expected at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    if kind in ("string_too_short", "string_too_long"):
        limit = ctx.get("min_length", ctx.get("max_length"))
        return f"expected text of {'at least' if kind == 'string_too_short' else 'at most'} {limit} characters"
    if kind == "literal_error":
        return f"expected one of {ctx.get('expected')}, got {shown}"
    msg = " ".join(error["msg"].split())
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
    _check_entries(case, source)
    _check_levels(case, source)
    _check_dem(case, source)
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
    if case.design is not None:
        for name in ("hood", "spoon"):
            surface = getattr(case.design, name)
            if surface is not None and surface.liner not in case.liners:
                known = ", ".join(sorted(case.liners)) or "none defined"
                raise CaseError(source, f"design.{name}.liner", f"unknown liner {surface.liner!r} (liners: {known})")
        if case.receiving_conveyor is None:
            raise CaseError(source, "receiving_conveyor", "missing: design needs the belt the stream is delivered to")
    skirts = case.receiving_conveyor.skirts if case.receiving_conveyor is not None else None
    if skirts is not None:
        if skirts.liner not in case.liners:
            known = ", ".join(sorted(case.liners)) or "none defined"
            raise CaseError(source, "receiving_conveyor.skirts.liner", f"unknown liner {skirts.liner!r} (liners: {known})")
        width = case.receiving_belt_width_m
        if not skirts.spacing_m < width:
            raise CaseError(source, "receiving_conveyor.skirts.spacing_m",
                            f"expected a spacing below the receiving belt's width ({width:g} m): the boards stand "
                            f"on the belt, got {skirts.spacing_m:g}")
    if case.hood is None and case.chute_flow.hood_entry is not None:
        raise CaseError(source, "chute_flow.hood_entry", "given but the case has no hood")
    if case.spoon is None and case.chute_flow.spoon_entry is not None:
        raise CaseError(source, "chute_flow.spoon_entry", "given but the case has no spoon")


def _check_entries(case: Case, source: str | Path) -> None:
    """Each arc spans at least a degree; a measured entry lies on its arc with arc ahead of it."""
    for arc_name in ("hood", "spoon"):
        arc = getattr(case, arc_name)
        if arc is None:
            continue
        if abs(arc.theta_start_deg - arc.theta_end_deg) < MIN_ARC_SPAN_DEG:
            raise CaseError(source, arc_name, f"expected an arc of at least {MIN_ARC_SPAN_DEG:g} deg from "
                                              f"theta_start_deg to theta_end_deg")
        entry = getattr(case.chute_flow, f"{arc_name}_entry")
        if entry is None:
            continue
        # Flow order: the hood runs towards decreasing θ, the spoon towards increasing θ.
        sign = -1.0 if arc_name == "hood" else 1.0
        travelled = sign * (entry.theta_deg - arc.theta_start_deg)
        ahead = sign * (arc.theta_end_deg - entry.theta_deg)
        if travelled < 0 or ahead < MIN_ARC_AHEAD_DEG:
            lo, hi = sorted((arc.theta_start_deg, arc.theta_end_deg))
            raise CaseError(
                source,
                f"chute_flow.{arc_name}_entry.theta_deg",
                f"expected an angle on the {arc_name}'s arc ({lo:g}..{hi:g} deg) at least {MIN_ARC_AHEAD_DEG:g} deg "
                f"before its end ({arc.theta_end_deg:g} deg), got {entry.theta_deg:g}",
            )


def _check_levels(case: Case, source: str | Path) -> None:
    """The levels the stream falls to lie below the pulley, and the receiving belt below the last exit."""
    below_pulley = -case.feed_conveyor.belt_radius_m
    rc = case.receiving_conveyor
    if rc is not None:
        if rc.surface_z_m >= below_pulley:
            raise CaseError(source, "receiving_conveyor.surface_z_m",
                            f"expected a level below the head pulley (below {below_pulley:.3g} m), got {rc.surface_z_m:g}")
        last = case.spoon if case.spoon is not None else case.hood
        if last is not None:
            name = "spoon" if case.spoon is not None else "hood"
            exit_z = last.exit_point()[1]
            if rc.surface_z_m >= exit_z:
                raise CaseError(source, "receiving_conveyor.surface_z_m",
                                f"expected a level below the {name}'s exit (z = {exit_z:.3g} m), got {rc.surface_z_m:g}")
            if rc.surface_z_m < exit_z + LOWEST_LEVEL_M:
                raise CaseError(source, "receiving_conveyor.surface_z_m",
                                f"expected a drop of at most {-LOWEST_LEVEL_M:g} m below the {name}'s exit "
                                f"(z = {exit_z:.3g} m), got {rc.surface_z_m:g}")
    z_end = case.trajectory.z_end_m
    if z_end is not None and z_end >= below_pulley:
        raise CaseError(source, "trajectory.z_end_m",
                        f"expected a level below the head pulley (below {below_pulley:.3g} m), got {z_end:g}")


def _check_dem(case: Case, source: str | Path) -> None:
    """The DEM model's side walls fit inside each arc (the meshes are built from its centre)."""
    h = case.dem.side_wall_height_m
    for arc_name in ("hood", "spoon"):
        arc = getattr(case, arc_name)
        if arc is not None and h >= arc.radius_m:
            raise CaseError(source, "dem.side_wall_height_m",
                            f"expected a height below the {arc_name}'s radius ({arc.radius_m:g} m), got {h:g}")


def load_case(path: str | Path, *, check_recordings: bool = True) -> Case:
    """Read, validate and cross-check a case file.

    Parameters
    ----------
    path : the YAML case file
    check_recordings : also check that every recording file exists and is well formed

    Raises
    ------
    CaseError
        With the file, the key path and what was expected.
    """
    path = Path(path)
    case = case_from_mapping(read_yaml(path), path)
    if check_recordings:
        load_recordings(case)
    return case
