"""Reading a user's input files: text, CSV lines and YAML, each within stated limits.

Every input file (case, recordings, measured values, sweep designs) is read here, so a
missing, unreadable, oversized or malicious file gives the same one-line
:class:`~chutecli.errors.CaseError` whichever reader asked for it.  YAML is read with a
safe loader that also refuses duplicate keys (a silently dropped duplicate is a wrong
answer with no error), aliases (``*name``: a few lines of them expand to gigabytes) and
nesting deeper than :data:`MAX_YAML_DEPTH` (PyYAML builds nested nodes recursively, so
a 500-deep file would otherwise end in a RecursionError).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from chutecli.errors import CaseError

#: Largest input file read [bytes]: a case file is a few kB, the longest recordings a
#: few hundred kB; 16 MiB leaves room for raw particle tracks.
MAX_FILE_BYTES = 16 * 2**20
#: Deepest nesting of mappings and lists in a YAML file; a case file needs 4
#: (calibration.slump.tube_length_m, recordings[0].file).
MAX_YAML_DEPTH = 32


class _StrictSafeLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    mapping: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in mapping
        except TypeError:  # a list or mapping used as a key
            raise yaml.constructor.ConstructorError(None, None, "a key must be a name, not a list or mapping",
                                                    key_node.start_mark) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        mapping[key] = loader.construct_object(value_node, deep=deep)
    return mapping


_StrictSafeLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_text(path: str | Path, *, max_bytes: int = MAX_FILE_BYTES) -> str:
    """A user's input file as text; a missing, unreadable or oversized file is a one-line :class:`CaseError`."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise CaseError(path, "", f"file too large ({size} bytes; at most {max_bytes} are read)")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CaseError(path, "", "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseError(path, "", f"cannot be read ({exc.__class__.__name__}: {exc})") from None


def data_lines(text: str) -> list[tuple[int, str]]:
    """The (1-based line number, line) pairs of a CSV text that are neither blank nor ``#`` comments."""
    return [(i, line) for i, line in enumerate(text.splitlines(), start=1) if line.strip() and not line.lstrip().startswith("#")]


def _check_shape(text: str) -> None:
    """Refuse aliases and deep nesting before anything is built (the event parser is not recursive)."""
    depth = 0
    for event in yaml.parse(text, Loader=_StrictSafeLoader):
        if isinstance(event, yaml.AliasEvent):
            raise yaml.MarkedYAMLError(problem="aliases (*name) are not allowed in input files",
                                       problem_mark=event.start_mark)
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_YAML_DEPTH:
                raise yaml.MarkedYAMLError(problem=f"nested deeper than {MAX_YAML_DEPTH} levels",
                                           problem_mark=event.start_mark)
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def read_yaml(path: str | Path) -> Any:
    """Parse a YAML file safely; syntax problems and the limits above become a one-line :class:`CaseError`."""
    path = Path(path)
    text = read_text(path)
    try:
        _check_shape(text)
        return yaml.load(text, Loader=_StrictSafeLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise CaseError(path, "", f"not valid YAML{where}: {' '.join(str(problem).split())}") from None
    except RecursionError:  # pragma: no cover - _check_shape bounds the depth first
        raise CaseError(path, "", f"not valid YAML: nested deeper than {MAX_YAML_DEPTH} levels") from None
