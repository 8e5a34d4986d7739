"""Walking and editing the parsed YAML tree of a case, for the fuzzers that mutate it
(``tests/spec/test_fuzz.py`` in ``make test``, ``benchmarks/fuzz_campaign.py`` for the
long campaign).  Test tooling, not product code: chute itself never edits a case tree."""

from __future__ import annotations

from typing import Any, Iterator, Union

Key = Union[str, int]


def walk(tree: Any, path: tuple[Key, ...] = ()) -> Iterator[tuple[tuple[Key, ...], Any]]:
    """Every ``(path, value)`` of a nested mapping/list, depth first in the tree's own order:
    the root (path ``()``), branches and leaves alike."""
    yield path, tree
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from walk(v, path + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from walk(v, path + (i,))


def parent(tree: Any, path: tuple[Key, ...]) -> Any:
    """The mapping or list holding the node at ``path`` (a non-empty path)."""
    node = tree
    for p in path[:-1]:
        node = node[p]
    return node
