"""Map problems: what is wrong with a map file, where, and why.

A map is validated as a whole and every problem is reported at once (MAP_FORMAT.md): the
loader and :func:`varauto.maps.check.check_map` collect :class:`MapProblem` records and raise
one :class:`MapError` that carries them all.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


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
