"""Map problems: what is wrong with a map file, where, and why.

A map is validated as a whole and every problem is reported at once (MAP_FORMAT.md): the
loader and :func:`varauto.maps.check.check_map` collect :class:`MapProblem` records and raise
one :class:`MapError` that carries them all.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class MapProblem:
    """One thing wrong with a map."""

    file: str
    """The map file (a path, or ``builtin:NAME``)."""
    field: str
    """The field at fault, as a dotted path (``via_points.door.xy``, ``forbidden[0].rect``)."""
    reason: str
    """What is wrong, in words a map author can act on."""

    def __str__(self) -> str:
        return f"{self.file}: {self.field}: {self.reason}"


class MapError(ValueError):
    """A map that cannot be used; :attr:`problems` lists everything wrong with it.

    ``str(error)`` is one line per problem, ``FILE: FIELD: reason``.
    """

    def __init__(self, problems: Iterable[MapProblem]) -> None:
        self.problems: list[MapProblem] = list(problems)
        if not self.problems:
            raise ValueError("MapError needs at least one problem")
        super().__init__("\n".join(str(p) for p in self.problems))


class ProblemList:
    """Collects the problems of one file; :meth:`raise_if_any` raises them together."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.items: list[MapProblem] = []

    def add(self, field: str, reason: str) -> None:
        """Record that ``field`` is wrong because of ``reason``."""
        self.items.append(MapProblem(self.file, field, reason))

    def extend(self, problems: Iterable[MapProblem]) -> None:
        self.items.extend(problems)

    def __bool__(self) -> bool:
        return bool(self.items)

    def raise_if_any(self) -> None:
        """Raise one :class:`MapError` with everything collected so far, if anything."""
        if self.items:
            raise MapError(self.items)


# ----------------------------------------------------- validation errors, in words
_SAYS = {
    "missing": "is required",
    "int_parsing": "must be a whole number", "int_type": "must be a whole number",
    "int_from_float": "must be a whole number",
    "float_parsing": "must be a number", "float_type": "must be a number",
    "finite_number": "must be a finite number",
    "bool_parsing": "must be true or false", "bool_type": "must be true or false",
    "string_type": "must be text", "list_type": "must be a list",
    "dict_type": "must be a mapping (key: value)", "model_type": "must be a mapping (key: value)",
    "model_attributes_type": "must be a mapping (key: value)",
    "extra_forbidden": "unknown key",
}
_BOUNDS = {"greater_than": (">", "gt"), "greater_than_equal": (">=", "ge"),
           "less_than": ("<", "lt"), "less_than_equal": ("<=", "le")}


def validation_reason(err: Mapping[str, Any]) -> str:
    """One pydantic error (an item of ``ValidationError.errors()``) as a person reads it:
    "must be a whole number, got 'abc'", "must be > 0, got -1", never pydantic's own
    wording ("Input should be ...", "Value error, ...")."""
    kind, ctx = str(err.get("type", "")), err.get("ctx") or {}
    if kind == "value_error":
        return str(err.get("msg", "")).removeprefix("Value error, ")
    if kind in ("missing", "extra_forbidden"):
        return _SAYS[kind]
    if kind in _SAYS:
        said = _SAYS[kind]
    elif kind in _BOUNDS:
        sign, key = _BOUNDS[kind]
        said = f"must be {sign} {ctx.get(key)}"
    elif kind in ("literal_error", "enum"):
        said = f"must be one of {ctx.get('expected')}"
    elif kind in ("too_short", "string_too_short"):
        n = ctx.get("min_length")
        said = "must not be empty" if n == 1 else f"must have at least {n} items"
    elif kind in ("too_long", "string_too_long"):
        said = f"must have at most {ctx.get('max_length')} items"
    else:
        msg = str(err.get("msg", "is not valid"))
        said = msg[0].lower() + msg[1:]
    return f"{said}, got {_shown(err.get('input'))}"


def _shown(value: object) -> str:
    """A value as a message quotes it: its kind for a mapping or list, a short repr else."""
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
