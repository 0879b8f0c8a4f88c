"""Hostile and careless inputs to the CLI: each exits 2 with one line naming the file and the
field, never a traceback; output paths are refused before any work; outputs keep the umask
(agent files are 0600)."""

from __future__ import annotations

import json
import os
import stat
import struct
import zlib
from pathlib import Path

import pytest
from PIL import ImageFile
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app

runner = CliRunner()
ROOM = """\
resolution: {resolution}
robot: {{radius: {radius}}}
grid: |
  ##########
  #........#
  #........#
  #........#
  #........#
  ##########
via_points:
  a: {{cell: [2, 2]}}
  b: {{cell: [3, 7]}}
start: a
goal: b
"""
IMAGE = """\
image: {image}
resolution: 0.25
robot: {{radius: 0.1}}
via_points:
  a: {{cell: [1, 1]}}
  b: {{cell: [1, 2]}}
start: a
goal: b
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Hostile map and agent files, and a good agent file of the built-in ``loop`` map."""
    d = tmp_path_factory.mktemp("hostile")
    out: dict[str, Path] = {}

    def put(name: str, text: str | bytes) -> None:
        out[name] = d / name
        (out[name].write_bytes if isinstance(text, bytes) else out[name].write_text)(text)

    put("deep-list.yaml", "resolution: 0.25\ngrid: " + "[" * 1200 + "]" * 1200 + "\n")
    put("deep-map.yaml", "resolution: 0.25\nx: " + "{a: " * 1200 + "1" + "}" * 1200 + "\n")
    put("deep-but-parsed.yaml", "resolution: 0.25\nx: " + "[" * 100 + "]" * 100 + "\n")
    put("tiny.yaml", ROOM.format(resolution="1.0e-320", radius=0.1))
    put("huge.yaml", ROOM.format(resolution="1e300", radius=0.1))
    put("yaml12.yaml", ROOM.format(resolution="2.5e-1", radius="1.0e-1"))
    put("nosign.yaml", ROOM.format(resolution="0.25", radius="1.0e1"))
    room = ROOM.format(resolution="0.25", radius="0.1")
    put("zone-huge.yaml", room + "forbidden:\n  - name: z\n    rect: {xy: [[-1e308, 0], [1, 1]]}\n")
    put("origin-huge.yaml", room.replace("resolution: 0.25",
                                         "resolution: 0.25\norigin: [1e308, 0, 0]"))
    put("radius-huge.yaml", ROOM.format(resolution="0.25", radius="1e308"))
    laughs = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    laughs += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    put("laughs.yaml", room + "\n".join(laughs) + "\n")
    put("bomb.pgm", b"P5\n60000 60000\n255\n" + b"\0" * 64)
    put("bomb.yaml", IMAGE.format(image="bomb.pgm"))
    put("p2.pgm", "P2\n4 3\n255\n0 0 0 0\n0 254 x 0\n0 0 0 0\n")
    put("p2.yaml", IMAGE.format(image="p2.pgm"))
    agent = d / "agent.json"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VARAUTO_CACHE_DIR", str(d / "cache"))
        result = runner.invoke(app, ["train", "loop", "--episodes", "5", "--save", str(agent)])
    assert result.exit_code == 0, result.output
    good = json.loads(agent.read_text())
    out["agent"] = agent
    edits = {
        "start": lambda a: a.update(start=999),
        "episodes": lambda a: a.update(episodes=1e30),
        "counts": lambda a: a["counts"][0].__setitem__(1, 10**30),
        "rng_state": lambda a: a["rng_state"]["state"].update(state=2**200),
        "bias": lambda a: a["bias"][0].__setitem__(1, 1e308),
    }
    for field, edit in edits.items():
        doc = json.loads(json.dumps(good))
        edit(doc)
        put(f"agent-{field}.json", json.dumps(doc))
    put("agent-deep.json", "[" * 100_000 + "]" * 100_000)
    return out


@pytest.fixture(autouse=True)
def _cache(files: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(files["agent"].parent / "cache"))


def one_line(args: list[str], *needles: str) -> str:
    result = runner.invoke(app, args)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("name, field, why", [
    ("deep-list.yaml", "(yaml)", "nested too deeply"),
    ("deep-map.yaml", "(yaml)", "nested too deeply"),
    ("deep-but-parsed.yaml", "(yaml)", "nested too deeply"),
    ("tiny.yaml", "resolution", "at least 0.0001"),
    ("huge.yaml", "resolution", "must be <= 1000"),
    ("zone-huge.yaml", "forbidden[0].rect.xy[0][0]", "must be >= -1000000"),
    ("origin-huge.yaml", "origin[0]", "must be <= 1000000"),
    ("radius-huge.yaml", "robot.radius", "must be <= 1000"),
    ("laughs.yaml", "(yaml)", "too large"),
    ("bomb.yaml", "image", "too large"),
    ("p2.yaml", "image", "not a number"),
])
@pytest.mark.parametrize("command", [["maps", "check"], ["train", "--episodes", "1"]])
def test_a_hostile_map_file_is_one_line_and_exit_2(files, command, name, field, why) -> None:
    path = str(files[name])
    args = [*command[:1], *command[1:2], path, *command[2:]] if command[0] == "maps" else [
        "train", path, *command[1:]]
    one_line(args, path, f": {field}", why)


BIG = "1" + "0" * 5000
"""A 5001-digit integer: Python refuses to read one of more than 4300 digits from text."""


@pytest.mark.parametrize("change, field, digits", [
    (("resolution: 0.25", f"resolution: {BIG}"), "resolution", 5001),
    (("[3, 7]", f"[{BIG}, 7]"), "via_points.b.cell[0]", 5001),
    (("[3, 7]", f"[3, -{'9' * 4000}]"), "via_points.b.cell[1]", 4000),
    (("[3, 7]", f"[0x{'f' * 5000}, 7]"), "via_points.b.cell[0]", 5002),
    (("goal: b", f"goal: b\norigin: [0, {BIG}, 0]"), "origin[1]", 5001),
    (("goal: b", f"goal: b\nforbidden:\n  - {{name: z, cell: [[1, 1], [2, {BIG}]]}}"),
     "forbidden[0].cell[1][1]", 5001),
])
def test_an_integer_of_thousands_of_digits_is_one_short_line(tmp_path: Path, change, field: str,
                                                             digits: int) -> None:
    path = tmp_path / "digits.yaml"
    path.write_text(ROOM.format(resolution="0.25", radius="0.1").replace(*change))
    line = one_line(["maps", "check", str(path)], str(path), f": {field}: ", f"{digits}-digit")
    assert len(line) < 300, line


def test_yaml_1_2_numbers_are_numbers(files) -> None:
    result = runner.invoke(app, ["maps", "check", str(files["yaml12.yaml"])])
    assert result.exit_code == 0, result.output
    assert "0.25 m per cell" in result.output and "radius 0.1 m" in result.output
    result = runner.invoke(app, ["maps", "check", str(files["nosign.yaml"])])  # 1.0e1 is 10
    assert result.exit_code == 2 and "robot of radius 10 m" in result.output


@pytest.mark.parametrize("field", ["start", "episodes", "counts", "rng_state", "bias", "deep"])
def test_a_hostile_agent_file_is_one_line_and_exit_2(files, field: str) -> None:
    path = str(files[f"agent-{field}.json"])
    for command in (["train", "loop", "--episodes", "1", "--resume", path],
                    ["run", "loop", "--agent", path]):
        line = one_line(command, path)
        assert field in line or "nested too deeply" in line


@pytest.mark.parametrize("value", [10**18, 2**70, 1_000_001])
@pytest.mark.parametrize("where", ["agent", "sweep-base", "sweep-settings"])
def test_an_absurd_max_decisions_is_one_line_wherever_it_is_read(files, tmp_path: Path,
                                                                 where: str, value: int) -> None:
    if where == "agent":
        doc = json.loads(files["agent"].read_text())
        doc["settings"]["max_decisions"] = value
        path = tmp_path / "agent.json"
        path.write_text(json.dumps(doc))
        args = ["train", "loop", "--episodes", "1", "--resume", str(path)]
    else:
        path = tmp_path / "sweep.yaml"
        line = (f"base: {{max_decisions: {value}}}" if where == "sweep-base"
                else f"settings: {{max_decisions: [{value}]}}")
        path.write_text(f"maps: [loop]\nepisodes: 1\nseeds: 1\n{line}\n")
        args = ["sweep", str(path), "--out", str(tmp_path / "out"), "--backend", "serial"]
    one_line(args, str(path), "max_decisions", "1,000,000")


@pytest.fixture(scope="module")
def huge(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A sparse file of 1 TiB: no disk used, but a reader without a limit reads it all."""
    path = tmp_path_factory.mktemp("huge") / "huge"
    with path.open("wb") as handle:
        handle.truncate(2**40)
    return path


LIMITS = {"map": "16 MiB", "mask": "16 MiB", "agent": "256 MiB", "resume": "256 MiB",
          "export": "256 MiB", "script": "16 MiB", "sweep": "1 MiB"}
"""Every reader of a file the user names, and its limit (docs: maps.md, learning.md, sweeps.md)."""
ENDLESS = ("agent", "resume", "script", "sweep")
"""The readers that open a device too (a map, a mask or an export needs a regular file)."""


@pytest.mark.parametrize("kind, source", [(k, "huge") for k in LIMITS]
                         + [(k, "endless") for k in ENDLESS])
def test_a_huge_or_endless_file_is_one_line_naming_its_limit(files, huge: Path, tmp_path: Path,
                                                             kind: str, source: str) -> None:
    path = huge if source == "huge" else Path("/dev/zero")
    room = tmp_path / "room.yaml"
    room.write_text(ROOM.format(resolution="0.25", radius="0.1")
                    + f"forbidden:\n  - name: z\n    mask: {path}\n")
    args = {
        "map": ["maps", "check", str(path)],
        "mask": ["maps", "check", str(room)],
        "agent": ["run", "loop", "--agent", str(path)],
        "resume": ["train", "loop", "--episodes", "1", "--resume", str(path)],
        "export": ["export", "minari", str(path), "--out", str(tmp_path)],
        "script": ["train", "loop", "--episodes", "1", "--user", f"script:{path}"],
        "sweep": ["sweep", str(path), "--out", str(tmp_path / "out")],
    }[kind]
    one_line(args, str(path), f"over {LIMITS[kind]}, the most")


def uniform_png(side: int, grey: int = 254) -> bytes:
    """A real side x side grey PNG of one colour, made in milliseconds: a run of rows is
    deflated once, ending in a full flush (which resets the compressor, so the same rows
    give the same bytes again), and repeated (13000 pixels: a 194 KB file)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    count = next(k for k in (100, 10, 1) if side % k == 0)
    rows = (b"\0" + bytes([grey]) * side) * count  # filter byte 0, then the pixels
    deflate = zlib.compressobj(9, zlib.DEFLATED, -15)
    run = deflate.compress(rows) + deflate.flush(zlib.Z_FULL_FLUSH)
    check = 1
    for _ in range(side // count):
        check = zlib.adler32(rows, check)
    body = b"\x78\xda" + run * (side // count) + b"\x03\x00" + struct.pack(">I", check)
    header = struct.pack(">IIBBBBB", side, side, 8, 0, 0, 0, 0)  # 8-bit grey
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", body)
            + chunk(b"IEND", b""))


@pytest.mark.parametrize("command", [["maps", "check"], ["train", "--episodes", "1"]])
@pytest.mark.parametrize("kind", ["png", "pgm", "mask"])
def test_an_image_too_big_for_the_machine_is_refused_from_its_header(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: str, command: list[str]) -> None:
    """13000 x 13000 pixels in 194 KB (it took 6 GB to load): refused before decoding."""
    monkeypatch.setenv("VARAUTO_MEMORY_BUDGET_GB", "8")  # the same answer on any machine

    def no_decoding(self: ImageFile.ImageFile) -> None:
        raise AssertionError("the image was decoded")

    monkeypatch.setattr(ImageFile.ImageFile, "load", no_decoding)
    (tmp_path / "big.png").write_bytes(uniform_png(13000))
    (tmp_path / "big.pgm").write_bytes(b"P5\n13000 13000\n255\n")  # the header is enough
    path = tmp_path / "map.yaml"
    if kind == "mask":
        (tmp_path / "keepout.yaml").write_text("image: big.png\nresolution: 0.25\n")
        path.write_text(ROOM.format(resolution="0.25", radius="0.1")
                        + "forbidden:\n  - name: z\n    mask: keepout.yaml\n")
    else:
        path.write_text(IMAGE.format(image=f"big.{kind}"))
    field = "forbidden[0].mask" if kind == "mask" else "image"
    one_line([*command[:2], str(path), *command[2:]] if command[0] == "maps" else
             [command[0], str(path), *command[1:]],
             str(path), f": {field}:", "13000 x 13000 pixels", "--allow-big-map")


def test_allow_big_map_reads_an_image_over_the_budget(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VARAUTO_MEMORY_BUDGET_GB", "0.000001")
    (tmp_path / "room.png").write_bytes(uniform_png(40))
    path = tmp_path / "room.yaml"
    path.write_text(IMAGE.format(image="room.png").replace("[1, 1]", "[5, 5]")
                    .replace("[1, 2]", "[30, 30]"))
    one_line(["maps", "check", str(path)], str(path), ": image:", "40 x 40 pixels")
    result = runner.invoke(app, ["maps", "check", str(path), "--allow-big-map"])
    assert result.exit_code == 0, result.output
    assert "40 x 40 cells" in result.output and "too big to solve here" in result.output


def test_a_deeply_nested_user_script_is_one_line(tmp_path: Path) -> None:
    script = tmp_path / "user.jsonl"
    script.write_text("[" * 100_000 + "]" * 100_000 + "\n")
    one_line(["train", "loop", "--episodes", "1", "--user", f"script:{script}"],
             f"{script}:1", "nested too deeply")


def test_a_number_of_thousands_of_digits_in_a_script_or_sweep_is_one_line(tmp_path: Path):
    script = tmp_path / "user.jsonl"
    script.write_text('{"at": "west", "action": "hall-w", "t": ' + "9" * 5001 + "}\n")
    one_line(["train", "loop", "--episodes", "1", "--user", f"script:{script}"],
             f"{script}:1", "more than 4300 digits")
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text("maps: [loop]\nseeds: " + "9" * 5001 + "\n")
    one_line(["sweep", str(sweep), "--out", str(tmp_path / "out")], str(sweep),
             "more than 4300 digits")


def test_a_seed_beyond_what_an_agent_file_holds_is_refused_up_front() -> None:
    result = runner.invoke(app, ["train", "loop", "--episodes", "1", "--seed", str(2**64)])
    assert result.exit_code == 2 and "--seed" in result.output


def test_episodes_have_a_documented_upper_bound() -> None:
    result = runner.invoke(app, ["train", "loop", "--episodes", str(2**70)])
    assert result.exit_code == 2 and "--episodes" in result.output
    assert "1,000,000" in runner.invoke(app, ["train", "--help"]).output.replace("\n", "")


@pytest.mark.parametrize("where", ["/proc/out.json", "/sys/out.json"])
def test_outputs_in_places_nobody_can_write_exit_2_before_any_work(files, where: str) -> None:
    agent = str(files["agent"])
    for args in (["train", "loop", "--episodes", "1", "--json", where],
                 ["train", "loop", "--episodes", "1", "--save", where],
                 ["run", "loop", "--agent", agent, "--json", where],
                 ["run", "loop", "--agent", agent, "--png", where],
                 ["maps", "render", "loop", "--out", where],
                 ["plan", "loop", "--from", "west", "--to", "hall-w", "--json", where]):
        assert "cannot write in folder" in one_line(args, where), args


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_output_files_keep_the_users_umask_agent_files_are_0600(files, tmp_path: Path,
                                                               mask: int) -> None:
    old = os.umask(mask)
    try:
        outs = {name: tmp_path / name for name in ("t.json", "a.json", "r.png")}
        assert runner.invoke(app, ["train", "loop", "--episodes", "1", "--json",
                                   str(outs["t.json"]), "--save", str(outs["a.json"])]
                             ).exit_code == 0
        assert runner.invoke(app, ["maps", "render", "loop", "--out",
                                   str(outs["r.png"])]).exit_code == 0
    finally:
        os.umask(old)
    for path in outs.values():
        mode = 0o600 if path.name == "a.json" else 0o666 & ~mask
        assert stat.S_IMODE(path.stat().st_mode) == mode, path.name


def test_every_json_written_is_strictly_valid(files, tmp_path: Path) -> None:
    out = tmp_path / "t.json"
    assert runner.invoke(app, ["train", "loop", "--episodes", "20", "--json", str(out),
                               "--save", str(tmp_path / "a.json")]).exit_code == 0
    for path in (out, tmp_path / "a.json"):
        json.loads(path.read_text(), parse_constant=lambda c, p=path: pytest.fail(f"{c} in {p}"))
