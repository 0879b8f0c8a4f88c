"""One error style on the command line, real choice types in --help, no raw markup."""

from __future__ import annotations

import subprocess
import sys

import pytest

from varauto.interfaces.cli.app import app
from varauto.interfaces.cli.common import CommandMode, RobotKind
from varauto.interfaces.cli.errors import error_line, run_app
from varauto.learning.settings import MODES


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        run_app(app, args)
    out, err = capsys.readouterr()
    return done.value.code, out, err


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (["train", "office", "--robot", "tank"],
         "error: --robot: 'tank' is not one of 'wheeled', 'legged' (see varauto train --help)"),
        (["train", "office", "--mode", "xx"], "error: --mode: 'xx' is not one of"),
        (["train", "office", "--episodes", "-1"], "error: --episodes: "),
        (["train"], "error: MAP: missing: it is required (see varauto train --help)"),
        (["reproduce", "all"], "error: --out: missing: it is required"),
        (["plan", "office", "--from", "x", "--frm", "y"], "error: --frm: no such option"),
        (["maps", "nope"], "error: No such command 'nope'"),
        (["trian"], "error: No such command 'trian' (did you mean 'train'?) (see varauto --help)"),
        (["maps", "chek"], "error: No such command 'chek'. Did you mean 'check'?"),
        (["serve", "--speed", "0"], "error: --speed: 0: must be > 0 and <= 100"),
    ],
)
def test_usage_errors_are_one_error_line_and_exit_2(args, line, capsys) -> None:
    code, out, err = _run(args, capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith(line), err


def test_the_error_line_names_where_field_and_reason() -> None:
    assert error_line("map.yaml", "must be > 0", "resolution") == (
        "error: map.yaml: resolution: must be > 0"
    )
    assert error_line("--port", "must be in 1..65535") == "error: --port: must be in 1..65535"


def test_the_choice_types_are_the_models_choices() -> None:
    from varauto.control.robots import robot_named

    assert tuple(CommandMode) == MODES
    for kind in RobotKind:
        assert robot_named(kind).__class__.__name__.lower().startswith(kind.value)


def _commands() -> list[list[str]]:
    from varauto.interfaces.cli.app import COMMANDS, load_command

    paths = []
    for name in COMMANDS:
        subs = getattr(load_command(name), "commands", None)
        paths += [[name, sub] for sub in subs] if subs else [[name]]
    return paths


@pytest.mark.parametrize("command", _commands(), ids=" ".join)
def test_help_shows_choices_and_no_raw_markup(command, capsys) -> None:
    code, out, _ = _run([*command, "--help"], capsys)
    assert code == 0 and "`" not in out and "<bool>" not in out
    for python in ("<str>", "<int", "<float", "<path>", "<list[", "<file>"):
        assert python not in out, f"a Python type in {' '.join(command)} --help: {python}"
    if "--robot" in out:
        assert "wheeled|legged" in out
    if "--mode" in out:
        assert "guidance|training|full" in out


def test_help_paragraphs_wrap_at_the_terminal_not_at_the_docstrings_lines(capsys) -> None:
    import os

    os.environ["COLUMNS"] = "200"
    try:
        code, out, _ = _run(["train", "--help"], capsys)
    finally:
        del os.environ["COLUMNS"]
    assert code == 0
    assert "learning a episodes, saving and resuming for b more equals learning a + b" in out


@pytest.mark.slow
def test_the_installed_command_uses_the_same_style() -> None:
    done = subprocess.run([sys.executable, "-m", "varauto", "train", "office", "--rbot", "x"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip() == (
        "error: --rbot: no such option (did you mean --robot?) (see varauto train --help)"
    )
