"""A map file's first stage: YAML text -> document (MAP_FORMAT.md).

The text is read with a size limit (:mod:`varauto.maps.files`) and parsed by a safe
loader that records duplicate keys, reads YAML 1.2 numbers as numbers, keeps integers too
long for Python as :class:`~varauto.maps.schema.HugeInteger`, and refuses documents nested
too deeply or too large. Every problem is added to the file's
:class:`~varauto.maps.errors.ProblemList` and raised as one :class:`~varauto.maps.errors.
MapError`.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from varauto.maps.errors import MapError, ProblemList
from varauto.maps.files import MIB, FileTooLarge, read_text
from varauto.maps.schema import MAX_INT_DIGITS, HugeInteger


class _Loader(yaml.SafeLoader):
    """SafeLoader that records duplicate keys instead of silently keeping the last one."""

    duplicates: list[tuple[str, int]]


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, str | int | float | bool):
            continue  # construct_mapping reports unhashable keys itself
        if key in seen:
            loader.duplicates.append((str(key), key_node.start_mark.line + 1))
        seen.add(key)
    return loader.construct_mapping(node, deep=True)


def _construct_int(loader: _Loader, node: yaml.ScalarNode) -> int | HugeInteger:
    """An integer, or a :class:`HugeInteger` past :data:`MAX_INT_DIGITS` digits (Python
    refuses to read one of more than 4300 and the schema names the field it is in)."""
    digits = len(str(node.value).replace("_", "").lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        return HugeInteger(digits)
    return loader.construct_yaml_int(node)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
# YAML 1.1 (PyYAML) reads an exponent without a sign or a dot (``1.0e1``, ``5e-2``, ``1e3``)
# as a string; YAML 1.2 and every other reader take it as a number, and so does a map file.
# Quoted text stays text.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)
MAX_DEPTH = 32
"""Deepest nesting a map file may have (a real one needs 5: forbidden[0].rect.xy[0][0])."""
MAX_NODES = 200_000
"""Most values (keys' values, list items) a map file may hold, aliases counted each time."""
MAX_BYTES = 16 * MIB
"""Largest map or keepout-mask YAML file (an inline grid of 4000 x 4000 cells; PyYAML reads
about 2.5 MB a second). A larger map is an image."""


def read_yaml(path: Path, problems: ProblemList) -> dict[str, Any]:
    """The document of a map or mask file (a mapping); after a problem, a ``MapError``."""
    try:
        text = read_text(path, MAX_BYTES, "a map file")
    except (OSError, UnicodeDecodeError, FileTooLarge) as exc:
        problems.add("(file)", f"cannot read the file: {exc}")
        raise MapError(problems.items) from None
    loader = _Loader(text)
    loader.duplicates = []
    try:
        doc = loader.get_single_data()
    except yaml.YAMLError as exc:
        problems.add(*_yaml_syntax(exc))
        raise MapError(problems.items) from None
    except RecursionError:
        problems.add("(yaml)", f"nested too deeply (a map file nests at most {MAX_DEPTH} levels)")
        raise MapError(problems.items) from None
    finally:
        loader.dispose()
    if _depth(doc) > MAX_DEPTH:
        problems.add("(yaml)", f"nested too deeply or too large (a map file nests at most "
                               f"{MAX_DEPTH} levels and holds at most {MAX_NODES:,} values)")
        raise MapError(problems.items)
    for key, line in loader.duplicates:
        problems.add(f"line {line}", f"duplicate key {key!r} (a later one would silently win)")
    if not isinstance(doc, dict):
        got = "the file is empty" if doc is None else f"got {type(doc).__name__}"
        problems.add("(top level)", f"must be a mapping of keys (resolution, grid, ...); {got}")
        raise MapError(problems.items)
    return doc


def _depth(value: Any, level: int = 0, budget: list[int] | None = None) -> int:
    """How deeply ``value`` nests lists and mappings; past :data:`MAX_DEPTH`, or past
    :data:`MAX_NODES` values in all (YAML aliases can repeat one node exponentially
    often: a "billion laughs" file), it stops and reports more than ``MAX_DEPTH``."""
    budget = [MAX_NODES] if budget is None else budget
    budget[0] -= 1
    if budget[0] < 0:
        return MAX_DEPTH + 1
    if level > MAX_DEPTH or not isinstance(value, dict | list):
        return level
    items = value.values() if isinstance(value, dict) else value
    return max((_depth(v, level + 1, budget) for v in items), default=level + 1)


def _yaml_syntax(exc: yaml.YAMLError) -> tuple[str, str]:
    mark = getattr(exc, "problem_mark", None)
    what = getattr(exc, "problem", None) or str(exc)
    if mark is None:
        return "(yaml)", f"not valid YAML: {what}"
    return f"line {mark.line + 1}", f"not valid YAML: {what} (column {mark.column + 1})"
