"""The root command: ``--help`` imports no command module; each listed help is the real one."""

from __future__ import annotations

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import COMMANDS, app, load_command

# gymnasium stays: ``import varauto`` registers its environment (varauto/__init__.py).
HEAVY = ("matplotlib", "scipy", "fastapi", "uvicorn", "pydantic", "varauto.control")


def test_help_lists_every_command_without_importing_the_heavy_modules():
    code = (
        "import sys\n"
        "from varauto.interfaces.cli.app import main\n"
        "sys.argv = ['varauto', '--help']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        f"print('IMPORTED', [m for m in {HEAVY!r} if m in sys.modules])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "IMPORTED []" in out.stdout
    for name in COMMANDS:
        assert f" {name} " in out.stdout


@pytest.mark.parametrize("name", list(COMMANDS))
def test_the_listed_help_line_is_the_commands_own(name):
    command = load_command(name)
    assert command.name == name
    assert (command.help or "").strip().splitlines()[0] == COMMANDS[name][2]


def test_a_command_runs_through_the_lazy_root():
    result = CliRunner().invoke(app, ["maps", "list"])
    assert result.exit_code == 0, result.output
    assert "building" in result.output


def test_the_startup_benchmark_reports_both_times_and_the_target(tmp_path):
    out = tmp_path / "startup.json"
    result = CliRunner().invoke(app, ["bench", "startup", "--repeats", "1", "--json", str(out)])
    assert result.exit_code == 0, result.output
    import json

    report = json.loads(out.read_text())
    assert report["help_s"] > 0 and report["baseline_s"] > 0
    assert report["met"] == (report["ratio"] <= 4.0)
    assert "met" in result.output or "missed" in result.output
