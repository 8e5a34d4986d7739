"""The case-file reference, generated from the pydantic model in :mod:`chutecli.spec.model`.

Walks :class:`~chutecli.spec.model.Case` field by field and writes one Markdown table per
section: key path, type, default, bounds and description.  Descriptions come from the
``#:`` comment lines above a field in the model's source and from its ``description``
(which, for a bounded number, says why the bounds are what they are), following the
attribute-comment convention the model uses, so the reference cannot drift
from the code.  The documentation site's build calls :func:`case_reference_markdown`
(``docs/hooks/reference.py``).
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from dataclasses import dataclass

import annotated_types
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from chutecli.spec.model import Case

#: The bound constraints pydantic keeps in a field's metadata, and how each reads.
_BOUND_SYMBOLS = {
    annotated_types.Gt: ("gt", "> {}"),
    annotated_types.Ge: ("ge", "≥ {}"),
    annotated_types.Lt: ("lt", "< {}"),
    annotated_types.Le: ("le", "≤ {}"),
    annotated_types.MinLen: ("min_length", "length ≥ {}"),
    annotated_types.MaxLen: ("max_length", "length ≤ {}"),
}


#: The unit each key-name suffix stands for (the model's naming contract), longest first.
UNIT_SUFFIXES = (
    ("_kgm3", "kg/m³"), ("_jm3", "J/m³"), ("_mps", "m/s"), ("_pas", "Pa·s"), ("_tph", "t/h"),
    ("_deg", "deg"), ("_pa", "Pa"), ("_m", "m"), ("_s", "s"),
)


def unit_of(key: str) -> str:
    """The unit a key's name carries, '' for a dimensionless key or a section."""
    return next((unit for suffix, unit in UNIT_SUFFIXES if key.endswith(suffix)), "")


def anchor_of(path: str) -> str:
    """The reference page's anchor of a section's key path."""
    return re.sub(r"[^a-z0-9]+", "-", path.lower()).strip("-") or "top-level"


@dataclass(frozen=True)
class KeyDoc:
    """One key of the case file, as the reference shows it."""

    path: str
    type: str
    unit: str
    default: str
    bounds: str
    description: str


def _attribute_comments(model: type[BaseModel]) -> dict[str, str]:
    """``#:`` comment lines above each field in the model's class bodies, base classes first."""
    out: dict[str, str] = {}
    for cls in reversed(model.__mro__):
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)) or cls is BaseModel:
            continue
        try:
            lines = inspect.getsource(cls).splitlines()
        except (OSError, TypeError):
            continue
        pending: list[str] = []
        for line in lines:
            stripped = line.strip()
            if stripped.startswith("#:"):
                pending.append(stripped[2:].strip())
                continue
            field = re.match(r"\s+([a-z_][a-z0-9_]*)\s*:", line)
            if field and pending:
                out[field.group(1)] = " ".join(pending)
            pending = []
    return out


def _unwrap(annotation) -> tuple[object, list, bool]:
    """(inner type, constraints, optional) of an annotation such as Optional[Annotated[float, ...]]."""
    constraints: list = []
    optional = False
    while True:
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation, *extra = typing.get_args(annotation)
            for item in extra:
                constraints.extend(getattr(item, "metadata", [item]))
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(annotation) if a is not type(None)]
            optional = optional or len(args) < len(typing.get_args(annotation))
            if len(args) != 1:
                return annotation, constraints, optional
            annotation = args[0]
        else:
            return annotation, constraints, optional


def _type_name(annotation) -> str:
    origin = typing.get_origin(annotation)
    if origin is typing.Literal:
        return "one of " + ", ".join(f"`{a}`" for a in typing.get_args(annotation))
    if origin in (list, tuple):
        args = [a for a in typing.get_args(annotation) if a is not Ellipsis]
        inner = ", ".join(_type_name(_unwrap(a)[0]) for a in args)
        return f"{'list' if origin is list else 'pair' if len(args) == 2 else 'tuple'} of {inner}"
    if origin is dict:
        return "mapping of " + _type_name(_unwrap(typing.get_args(annotation)[1])[0])
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "section"
    return {float: "number", int: "integer", str: "text", bool: "true/false"}.get(annotation, str(annotation))


def _bounds(constraints: list) -> str:
    shown = []
    for item in constraints:
        for kind, (attribute, form) in _BOUND_SYMBOLS.items():
            if isinstance(item, kind):
                shown.append(form.format(f"{getattr(item, attribute):g}"))
    return ", ".join(shown)


def _default(field) -> str:
    if field.is_required():
        return "required"
    value = field.get_default(call_default_factory=True)
    if value is None:
        return "none"
    if isinstance(value, BaseModel):
        return "its defaults"
    if isinstance(value, (list, tuple)) and not value:
        return "empty"
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return ", ".join(str(v) for v in value)
    return str(value)


def _model_of(annotation) -> type[BaseModel] | None:
    """The section model an annotation holds (directly, in a list or as a mapping's values)."""
    inner, _, _ = _unwrap(annotation)
    origin = typing.get_origin(inner)
    if origin in (list, dict):
        inner = _unwrap(typing.get_args(inner)[-1])[0]
    if isinstance(inner, type) and issubclass(inner, BaseModel):
        return inner
    return None


def _path_below(path: str, annotation) -> str:
    inner = typing.get_origin(_unwrap(annotation)[0])
    return f"{path}[]" if inner is list else f"{path}.<name>" if inner is dict else path


def _own_doc(model: type[BaseModel]) -> str:
    """The first paragraph of a model's own docstring ('' when it only inherits one)."""
    return inspect.cleandoc(model.__dict__.get("__doc__") or "").split("\n\n")[0].replace("\n", " ")


def _description(comment: str, description: str | None, section: type[BaseModel] | None = None) -> str:
    """The ``#:`` comment, then the field's description (for a bounded number: why the bounds);
    for a section without either, the first paragraph of the section's docstring."""
    text = " ".join(part if part.endswith(".") or part is description else part + ";"
                    for part in (comment, description) if part)
    return text or (_own_doc(section) if section is not None else "")


def case_keys(model: type[BaseModel] = Case, prefix: str = "") -> list[tuple[str, type[BaseModel], list[KeyDoc]]]:
    """Every section of the case file with its keys, in the model's order, nested sections after."""
    comments = _attribute_comments(model)
    keys: list[KeyDoc] = []
    nested: list[tuple[str, type[BaseModel], list[KeyDoc]]] = []
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        inner, constraints, optional = _unwrap(field.annotation)
        constraints = constraints + list(field.metadata)
        type_name = _type_name(inner)
        section = _model_of(field.annotation)
        if section is not None:
            below = _path_below(path, field.annotation)
            type_name = type_name.replace("section", f"section [`{below}`](#{anchor_of(below)})")
            nested.extend(case_keys(section, below + "."))
        if optional and not field.is_required():
            type_name += " or none"
        bounds, description = _bounds(constraints), field.description
        if typing.get_origin(inner) in (tuple, list) and section is None:
            # a pair or list of bounded numbers: the bounds (and their reason) are the elements'
            first = typing.get_args(inner)[0]
            element = _unwrap(first)[1]
            if _bounds(element):
                bounds = "each " + _bounds(element)
                extras = typing.get_args(first)[1:] if typing.get_origin(first) is typing.Annotated else ()
                description = description or next((e.description for e in extras if getattr(e, "description", None)), None)
        keys.append(KeyDoc(path, type_name, "" if section else unit_of(name), _default(field),
                           bounds, _description(comments.get(name, ""), description, section)))
    return [(prefix.rstrip(".") or "(top level)", model, keys)] + nested


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def case_reference_markdown() -> str:
    """The case-file reference page (Markdown)."""
    out = [
        "# Case-file reference\n",
        "Every key a case file may hold, generated from the model in `chutecli/spec/model.py` when",
        "the site is built. Keys carry their unit in their name (`_m`, `_mps`, `_deg`, `_tph`,",
        "`_kgm3`, `_pa`, `_s`); values are SI. Unknown keys are errors. The meaning of the sections",
        "and a commented example are in [The case file](case-file.md).\n",
    ]
    for section, model, keys in case_keys():
        out.append(f"## `{section}` {{#{anchor_of(section)}}}\n")
        doc = _own_doc(model)  # its own, not a base class's
        if doc:
            out.append(_cell(doc) + "\n")
        out.append("| key | type | unit | default | bounds | description |")
        out.append("|---|---|---|---|---|---|")
        for key in keys:
            out.append(f"| `{key.path}` | {_cell(key.type)} | {key.unit} | {_cell(key.default)} "
                       f"| {_cell(key.bounds)} | {_cell(key.description)} |")
        out.append("")
    return "\n".join(out)
