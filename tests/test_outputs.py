"""``varauto.outputs``: how a path is written follows what is there; failures name it."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from varauto.outputs import OutputError, output_problem, write_output


def test_a_dangling_link_gets_its_file_and_stays_a_link(tmp_path: Path) -> None:
    link, pointed = tmp_path / "out.json", tmp_path / "real" / "out.json"
    pointed.parent.mkdir()
    link.symlink_to(Path("real", "out.json"))  # relative: to the link's folder
    assert output_problem(link) is None
    write_output(link, b"{}\n")
    assert link.is_symlink() and pointed.read_bytes() == b"{}\n"
    assert sorted(p.name for p in pointed.parent.iterdir()) == ["out.json"]


def test_links_that_loop_are_refused_naming_the_path(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    reason = os.strerror(errno.ELOOP)
    assert output_problem(a) == reason
    with pytest.raises(OutputError, match=f"^{a}: cannot write: {reason}$"):
        write_output(a, b"x")
