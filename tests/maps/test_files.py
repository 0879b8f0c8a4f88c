"""The one bounded reader of user files: a file of ``limit`` bytes is read, one more is not."""

from __future__ import annotations

from pathlib import Path

import pytest

from varauto.maps.files import FileTooLarge, read_text


@pytest.mark.parametrize("size, refused", [(0, False), (10, False), (11, True), (10**6, True)])
def test_a_file_is_read_up_to_its_limit_and_refused_past_it(tmp_path: Path, size: int,
                                                            refused: bool) -> None:
    path = tmp_path / "f.txt"
    path.write_bytes(b"x" * size)
    if refused:
        with pytest.raises(FileTooLarge, match="over 10 bytes, the most a test file may hold"):
            read_text(path, 10, "a test file")
    else:
        assert read_text(path, 10, "a test file") == "x" * size


def test_an_endless_file_is_refused_after_limit_plus_one_bytes() -> None:
    with pytest.raises(FileTooLarge, match="over 1 MiB, the most"):
        read_text("/dev/zero", 2**20, "a test file")
