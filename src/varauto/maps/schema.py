"""The map file's structure, checked with pydantic at the untrusted boundary (MAP_FORMAT.md).

Only the shape of the document is checked here: known keys, types, ranges. Whatever needs
the grid (a via point in a wall, a zone outside the map) is checked afterwards by the
loader and :func:`varauto.maps.check.check_map`. Pydantic's errors become
:class:`~varauto.maps.errors.MapProblem` records naming the dotted field at fault.
"""

from __future__ import annotations

import difflib
import types
import typing
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from varauto.maps.errors import MapProblem, validation_reason

MAX_COORD = 1e6
"""Largest magnitude of a coordinate in metres (1000 km: beyond, the geometry overflows)."""
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Pair = Annotated[list[Coord], Field(min_length=2, max_length=2)]
CellPair = Annotated[list[int], Field(min_length=2, max_length=2)]
Corners = Annotated[list[Pair], Field(min_length=2, max_length=2)]
CellCorners = Annotated[list[CellPair], Field(min_length=2, max_length=2)]

MIN_RESOLUTION, MAX_RESOLUTION = 1e-4, 1e3
"""Metres per cell a map may have: 0.1 mm to 1 km (a smaller one overflows the geometry)."""
IMAGE_KEYS = ("negate", "occupied_thresh", "free_thresh", "mode")
"""Keys that only mean something for the ROS image form."""
MAX_INT_DIGITS = 20
"""Longest integer a map file may write (a 64-bit integer has 19 digits). Python cannot even
read one of more than 4300 digits from text, nor print it; the loader reads a longer one
as a :class:`HugeInteger`, which no field accepts."""


@dataclass(frozen=True)
class HugeInteger:
    """An integer of more than :data:`MAX_INT_DIGITS` digits, as written in the file; it
    is never converted, so no field takes it and its problem names the field."""

    digits: int
    """How many characters the integer has (sign and ``_`` left out)."""

    def __str__(self) -> str:
        return f"a {self.digits}-digit integer"


class _Strict(BaseModel):
    """No unknown keys, no silent type coercion, no inf or nan."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class PointSpec(_Strict):
    """A via point: ``xy: [x, y]`` in metres or ``cell: [row, col]``."""

    xy: Pair | None = None
    cell: CellPair | None = None

    @model_validator(mode="after")
    def _one_form(self) -> PointSpec:
        if (self.xy is None) == (self.cell is None):
            raise ValueError("give exactly one of xy: [x, y] (metres) or cell: [row, col]")
        return self


class RectSpec(_Strict):
    """A rectangle by two opposite corners, in metres or in cells."""

    xy: Corners | None = None
    cell: CellCorners | None = None

    @model_validator(mode="after")
    def _one_form(self) -> RectSpec:
        if (self.xy is None) == (self.cell is None):
            raise ValueError(
                "give exactly one of xy: [[x0, y0], [x1, y1]] or cell: [[r0, c0], [r1, c1]]"
            )
        return self


class ZoneSpec(_Strict):
    """A forbidden zone: a rectangle, or a nav2 keepout mask (``mask: FILE.yaml``, a
    map_server header relative to the map file); ``cell:`` directly under the zone is a
    shorthand for ``rect.cell``."""

    name: str
    rect: RectSpec | None = None
    cell: CellCorners | None = None
    mask: str | None = None
    active: bool = True

    @model_validator(mode="after")
    def _one_form(self) -> ZoneSpec:
        given = [key for key in ("rect", "cell", "mask") if getattr(self, key) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of rect: {xy: ...} / {cell: ...}, cell: ... or mask: FILE.yaml"
                + (f" (got {' and '.join(given)})" if given else "")
            )
        return self


class RobotSpec(_Strict):
    radius: float | None = Field(None, ge=0.0, le=MAX_RESOLUTION)
    """Metres: the footprint of every command on this map (``None``: the robot kind's)."""


class _Header(_Strict):
    """The ROS map_server header fields (MAP_FORMAT.md), shared by a map and a keepout mask."""

    resolution: float = Field(gt=0.0, le=MAX_RESOLUTION)
    origin: Annotated[list[Coord], Field(min_length=3, max_length=3)] = [0.0, 0.0, 0.0]
    negate: int | None = None
    occupied_thresh: float | None = Field(None, ge=0.0, le=1.0)
    free_thresh: float | None = Field(None, ge=0.0, le=1.0)
    mode: str | None = None

    @field_validator("resolution")
    @classmethod
    def _resolution(cls, value: float) -> float:
        return _resolution_at_least(value)

    @field_validator("negate")
    @classmethod
    def _negate_01(cls, value: int | None) -> int | None:
        return _negate_01(value)

    @field_validator("mode")
    @classmethod
    def _mode(cls, value: str | None) -> str | None:
        return _mode_known(value)


class MapSpec(_Header):
    """The whole map document."""

    name: str | None = None
    grid: str | None = None
    image: str | None = None
    via_points: dict[str, PointSpec] = {}
    start: str | None = None
    goal: str | None = None
    robot: RobotSpec = RobotSpec()
    forbidden: list[ZoneSpec] = []


class MaskSpec(_Header):
    """A keepout mask's file: a ROS map_server header, read as nav2's keepout filter reads
    it (its image relative to this file; its own resolution and origin)."""

    image: str


def _resolution_at_least(value: float) -> float:
    if value < MIN_RESOLUTION:
        raise ValueError(f"must be at least {MIN_RESOLUTION} m per cell, got {value}")
    return value


def _negate_01(value: int | None) -> int | None:
    if value not in (None, 0, 1):
        raise ValueError(f"must be 0 or 1, got {value}")
    return value


def _mode_known(value: str | None) -> str | None:
    if value == "raw":
        raise ValueError("mode raw is refused: varauto needs free/occupied cells; use trinary")
    if value not in (None, "trinary", "scale"):
        raise ValueError(f"must be trinary or scale, got {value!r}")
    return value


def parse_spec(doc: dict[str, Any], file: str) -> tuple[MapSpec | None, list[MapProblem]]:
    """Validate a YAML document; return the spec, or ``None`` and every structural problem."""
    try:
        return MapSpec.model_validate(doc), []
    except ValidationError as exc:
        return None, [_problem(file, err) for err in exc.errors()]


def parse_mask(doc: dict[str, Any], file: str) -> tuple[MaskSpec | None, list[MapProblem]]:
    """:func:`parse_spec` for a keepout mask's header (:class:`MaskSpec`)."""
    try:
        return MaskSpec.model_validate(doc), []
    except ValidationError as exc:
        return None, [_problem(file, err, MaskSpec) for err in exc.errors()]


# ----------------------------------------------------------------- error translation
def field_name(loc: tuple[Any, ...]) -> str:
    """``('forbidden', 0, 'rect')`` -> ``forbidden[0].rect``."""
    out = ""
    is_key = loc[-1:] == ("[key]",)
    parts = loc[:-1] if is_key else loc
    for i, part in enumerate(parts):
        if isinstance(part, int) and not (is_key and i == len(parts) - 1):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _problem(file: str, err: Any, root: type[BaseModel] = MapSpec) -> MapProblem:
    loc = tuple(err["loc"])
    kind, given = err["type"], err.get("input")
    if isinstance(given, HugeInteger):
        reason = f"{given} is out of range (at most {MAX_INT_DIGITS} digits)"
    elif kind == "extra_forbidden":
        reason = _unknown_key(loc, root)
    elif kind == "missing":
        reason = "is required"
    elif loc and loc[-1] == "[key]":
        reason = f"names must be text, got {given!r}"
    elif kind in ("model_type", "dict_type", "model_attributes_type"):
        reason = f"must be a mapping (key: value), got {_kind(given)}"
    elif kind in ("too_short", "too_long"):
        reason = f"must have {_length(loc)} items, got {given!r}"
    else:
        reason = validation_reason(err)
    return MapProblem(file, field_name(loc), reason)


def _length(loc: tuple[Any, ...]) -> str:
    """The fixed length of the list at ``loc``: 3 for origin, 2 for every pair."""
    return "3" if loc == ("origin",) else "2"


def _kind(value: Any) -> str:
    names = {list: "a list", str: "text", int: "a number", float: "a number", bool: "a boolean"}
    return "nothing" if value is None else names.get(type(value), type(value).__name__)


def _unknown_key(loc: tuple[Any, ...], root: type[BaseModel] = MapSpec) -> str:
    allowed = _allowed_keys(loc[:-1], root)
    reason = "unknown key"
    close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
    if close:
        reason += f" (did you mean {close[0]!r}?)"
    if allowed:
        reason += f"; allowed here: {', '.join(allowed)}"
    return reason


def _allowed_keys(parent: tuple[Any, ...], root: type[BaseModel] = MapSpec) -> list[str]:
    """The keys the model at ``parent`` accepts (walks ``root``'s annotations)."""
    node: Any = root
    for part in parent:
        node = _unwrap(node)
        if isinstance(node, type) and issubclass(node, BaseModel):
            node = node.model_fields[part].annotation
        elif typing.get_origin(node) is dict:
            node = typing.get_args(node)[1]
        elif typing.get_origin(node) is list:
            node = typing.get_args(node)[0]
    node = _unwrap(node)
    if isinstance(node, type) and issubclass(node, BaseModel):
        return list(node.model_fields)
    return []


def _unwrap(tp: Any) -> Any:
    """Strip ``Annotated[...]`` and ``X | None`` down to ``X``."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            tp = next(a for a in typing.get_args(tp) if a is not type(None))
        else:
            return tp
