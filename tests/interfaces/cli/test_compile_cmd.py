"""``varauto compile`` and the first-run notice: numba's cache, seen from outside."""

from __future__ import annotations

from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.interfaces.cli.compile_cmd import MODULES, cold_modules, say_if_cold
from varauto.learning import kernels
from varauto.learning.jit_cache import is_cached


def test_an_empty_cache_folder_holds_no_kernel_and_the_first_run_says_it_compiles(
        tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not is_cached(kernels.__file__)
    assert cold_modules() == list(MODULES)
    say_if_cold()
    assert "compiling varauto's kernels (first run only" in capsys.readouterr().err


def test_a_kernel_in_the_cache_folder_is_seen(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    index = tmp_path / "learning_0123" / "kernels._enforce_order-106.py311.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")  # numba's index file of one kernel of kernels.py
    assert is_cached(kernels.__file__)
    assert "varauto.learning.kernels" not in cold_modules()
    say_if_cold(("varauto.learning.kernels",))
    assert capsys.readouterr().err == ""


def test_compile_says_when_everything_is_cached_already(monkeypatch):
    import varauto.interfaces.cli.compile_cmd as cmd

    monkeypatch.setattr(cmd, "cold_modules", lambda names=MODULES: [])
    result = CliRunner().invoke(app, ["compile"])
    assert result.exit_code == 0 and "every kernel is compiled already" in result.output


def test_compile_fails_when_the_cache_cannot_be_written(monkeypatch):
    import varauto.interfaces.cli.compile_cmd as cmd

    ran: list[str] = []
    monkeypatch.setattr(cmd, "cold_modules", lambda names=MODULES: ["varauto.learning.kernels"])
    monkeypatch.setattr(cmd, "compile_kernels", lambda say: ran.append("ran"))
    result = CliRunner().invoke(app, ["compile"])
    assert ran == ["ran"] and result.exit_code == 1
    assert "still not cached: varauto.learning.kernels" in result.output
