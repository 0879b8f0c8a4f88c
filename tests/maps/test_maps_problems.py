"""Bad map files: each problem is named with its file and field, all of them at once."""

from __future__ import annotations

import pytest
from maps_testfiles import ROOM, room_doc

from varauto.maps import MapError, MapProblem, load_map


def problems_of(path) -> list[MapProblem]:
    with pytest.raises(MapError) as err:
        load_map(path)
    return err.value.problems


def via(**points):
    return {"via_points": points}


IMAGE = {"image": "lab.png", "resolution": 0.25}
ZONE = {"name": "z", "rect": {"cell": [[4, 4], [5, 5]]}}

CASES = {  # case id: (document changes, field at fault, words of the reason)
    "unknown top-level key": ({"colour": "red"}, "colour", "unknown key"),
    "unknown nested key": (
        via(a={"cell": [3, 3], "colour": "red"}, b={"cell": [6, 12]}),
        "via_points.a.colour",
        "unknown key",
    ),
    "typo gets a suggestion": ({"robot": {"radious": 0.3}}, "robot.radious", "'radius'"),
    "wrong type": ({"resolution": "fine"}, "resolution", "must be a number, got 'fine'"),
    "wrong type for a flag": (
        {"forbidden": [{**ZONE, "active": "maybe"}]},
        "forbidden[0].active",
        "must be true or false, got 'maybe'",
    ),
    "section not a mapping": ({"robot": [0.25]}, "robot", "must be a mapping"),
    "ragged rows": ({"grid": "\n".join(ROOM[:-1] + ["#####"])}, "grid", "row 9 has 5 cells"),
    "bad grid character": (
        {"grid": "\n".join(ROOM[:4] + ["#...x..........#"] + ROOM[5:])},
        "grid",
        "row 4, column 4: 'x'",
    ),
    "grid and image": (IMAGE, "grid", "not both"),
    "image-only key with a grid": ({"negate": 0}, "negate", "only applies to image maps"),
    "non-positive resolution": ({"resolution": 0}, "resolution", "must be > 0"),
    "origin length": ({"origin": [0.0, 0.0]}, "origin", "3 items"),
    "via point name not text": (
        {"via_points": {1: {"cell": [3, 3]}, "b": {"cell": [6, 12]}}},
        "via_points.1",
        "names must be text",
    ),
    "one via point": (via(a={"cell": [3, 3]}) | {"goal": None}, "via_points", "at least two"),
    "similar names": (
        via(a={"cell": [3, 3]}, b={"cell": [6, 12]}, B={"cell": [4, 8]}),
        "via_points.B",
        "too similar to 'b'",
    ),
    "point outside the grid": (
        via(a={"cell": [3, 3]}, b={"xy": [10.0, 1.0]}),
        "via_points.b",
        "outside the grid",
    ),
    "both xy and cell": (
        via(a={"cell": [3, 3], "xy": [1, 1]}, b={"cell": [6, 12]}),
        "via_points.a",
        "exactly one of xy",
    ),
    "neither xy nor cell": (via(a={}, b={"cell": [6, 12]}), "via_points.a", "exactly one of xy"),
    "start names no via point": ({"start": "door"}, "start", "names no via point: 'door'"),
    "goal names no via point": ({"goal": "door"}, "goal", "names no via point: 'door'"),
    "via point in a wall": (
        via(a={"cell": [0, 5]}, b={"cell": [6, 12]}),
        "via_points.a",
        "inside an obstacle",
    ),
    "via point in the margin": (
        via(a={"cell": [1, 5]}, b={"cell": [6, 12]}),
        "via_points.a",
        "the cell keeps only 0.00 m",
    ),
    "via point in an active zone": (
        {"forbidden": [ZONE | {"rect": {"cell": [[2, 2], [4, 4]]}}]},
        "via_points.a",
        "inside active forbidden zone 'z'",
    ),
    "zone without area": (
        {"forbidden": [{"name": "z", "rect": {"xy": [[1.0, 1.0], [1.0, 2.0]]}}]},
        "forbidden[0].rect",
        "no area",
    ),
    "zone outside the grid": (
        {"forbidden": [ZONE | {"rect": {"cell": [[4, 4], [5, 20]]}}]},
        "forbidden[0]",
        "outside the grid",
    ),
    "zone with one corner": (
        {"forbidden": [{"name": "z", "rect": {"xy": [[1.0, 1.0]]}}]},
        "forbidden[0].rect.xy",
        "2 items",
    ),
    "zone names twice": ({"forbidden": [ZONE, ZONE]}, "forbidden[1].name", "more than once"),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_each_bad_field_is_named(map_file, case):
    changes, field, words = CASES[case]
    path = map_file(room_doc(**changes))
    problems = problems_of(path)
    assert any(p.field == field and words in p.reason for p in problems), problems
    assert all(p.file == str(path) for p in problems)


IMAGE_CASES = {
    "missing image": ({"image": "nowhere.pgm"}, "image", "not found"),
    "unreadable image": ({"image": "notes.png"}, "image", "cannot read image"),
    "threshold above 1": ({"occupied_thresh": 1.5}, "occupied_thresh", "must be <= 1"),
    "free not below occupied": (
        {"free_thresh": 0.7, "occupied_thresh": 0.6},
        "free_thresh",
        "below occupied_thresh",
    ),
    "negate not 0 or 1": ({"negate": 2}, "negate", "0 or 1"),
    "negate as a boolean": ({"negate": True}, "negate", "must be a whole number, got True"),
    "mode raw": ({"mode": "raw"}, "mode", "raw is refused"),
    "unknown mode": ({"mode": "fancy"}, "mode", "trinary or scale"),
}


@pytest.mark.parametrize("case", IMAGE_CASES, ids=list(IMAGE_CASES))
def test_image_map_problems(map_file, tmp_path, case):
    (tmp_path / "notes.png").write_text("not an image")
    changes, field, words = IMAGE_CASES[case]
    doc = room_doc(**IMAGE) | changes
    del doc["grid"]
    problems = problems_of(map_file(doc))
    assert any(p.field == field and words in p.reason for p in problems), problems


@pytest.mark.parametrize(
    ("text", "field", "words"),
    [
        ("resolution: [0.25\ngrid: x\n", "line 2", "not valid YAML"),
        ("- resolution\n- grid\n", "(top level)", "must be a mapping"),
        ("", "(top level)", "the file is empty"),
        ("resolution: 0.25\nresolution: 0.5\n", "line 2", "duplicate key 'resolution'"),
        ("name: x\n", "(top level)", "needs a grid"),
        ("resolution: 0.25\ngrid: null\n", "(top level)", "needs a grid"),
    ],
    ids=["syntax", "not a mapping", "empty", "duplicate key", "neither grid nor image",
         "null grid"],
)
def test_document_level_problems(map_file, text, field, words):
    problems = problems_of(map_file(text))
    assert any(p.field == field and words in p.reason for p in problems), problems


def test_every_problem_is_reported_at_once(map_file):
    doc = room_doc(colour="red", resolution=-1, start="door")
    doc["grid"] = "\n".join(ROOM[:4] + ["#...x..........#"] + ROOM[5:])
    doc["via_points"]["B"] = {"cell": [4, 8]}
    fields = {p.field for p in problems_of(map_file(doc))}
    assert {"colour", "resolution", "grid", "start", "via_points.B"} <= fields


def test_semantic_problems_are_reported_together(map_file):
    doc = room_doc(start="door", forbidden=[ZONE, ZONE])
    doc["via_points"] = {"a": {"cell": [0, 0]}, "b": {"cell": [1, 12]}, "c": {"cell": [40, 1]}}
    fields = [p.field for p in problems_of(map_file(doc))]
    assert fields.count("via_points.a") == 1 and "via_points.b" in fields
    assert {"via_points.c", "start", "forbidden[1].name"} <= set(fields)


def test_error_text_is_one_line_per_problem(map_file):
    path = map_file(room_doc(colour="red", resolution=0))
    with pytest.raises(MapError) as err:
        load_map(path)
    lines = str(err.value).splitlines()
    assert len(lines) == len(err.value.problems) == 2
    assert lines[0].startswith(f"{path}: ") and all(line.count(": ") >= 2 for line in lines)
    assert isinstance(err.value, ValueError)


def test_unreachable_via_point_is_a_warning_not_an_error(map_file):
    rows = [r[:8] + "#" + r[9:] for r in ROOM]  # a wall splits the room in two
    doc = room_doc(grid="\n".join(rows))
    doc["via_points"] |= {"c": {"cell": [6, 3]}}
    from varauto.maps import check_map

    grid = load_map(map_file(doc))
    warnings = check_map(grid)
    assert any("via_points.b" in w and "no other via point can reach it" in w for w in warnings)
    assert any("goal" in w and "cannot be reached from start" in w for w in warnings)
    assert not any("via_points.a" in w for w in warnings)


@pytest.mark.parametrize("kind, ctx, value, said", [
    ("greater_than", {"gt": 0}, -1, "must be > 0, got -1"),
    ("less_than_equal", {"le": 1000}, 5000, "must be <= 1000, got 5000"),
    ("int_parsing", {}, "abc", "must be a whole number, got 'abc'"),
    ("float_type", {}, [1, 2], "must be a number, got a list of 2"),
    ("too_short", {"min_length": 1}, [], "must not be empty, got a list of 0"),
    ("literal_error", {"expected": "'a' or 'b'"}, "c", "must be one of 'a' or 'b', got 'c'"),
    ("dict_type", {}, "x" * 100, "must be a mapping (key: value), got '" + "x" * 56 + "..."),
])
def test_validation_errors_read_as_plain_words_not_pydantics(kind, ctx, value, said):
    from varauto.maps.errors import validation_reason

    reason = validation_reason({"type": kind, "ctx": ctx, "input": value, "msg": "Input should"})
    assert reason == said and "Input should" not in reason and "Value error" not in reason
