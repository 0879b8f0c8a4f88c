"""Reading the files a user names (maps, agents, scripts, sweeps) with a size limit.

A reader without one takes a huge file, or an endless one such as ``/dev/zero``, whole into
memory. :func:`read_text` reads at most ``limit + 1`` bytes and refuses a file that has
more, so such a file costs at most its limit and gives one line naming the limit. Each
format keeps its limit beside its reader; this module, in the lowest layer, is the one
reader they share.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

MIB = 2**20


class FileTooLarge(ValueError):
    """A file over its size limit; the message gives the limit, for example ``over 16 MiB,
    the most a map file may hold``."""

    @staticmethod
    def reason(limit: int, what: str) -> str:
        """The message: ``over LIMIT, the most WHAT may hold`` (a writer says it too)."""
        return f"over {_size(limit)}, the most {what} may hold"


def read_text(path: str | Path, limit: int, what: str) -> str:
    """The UTF-8 text of ``path``, which may hold at most ``limit`` bytes.

    Args:
        path: The file.
        limit: The most bytes it may hold; at most ``limit + 1`` are read.
        what: The kind of file, for the message (``"a map file"``).

    Raises:
        FileTooLarge: the file holds more than ``limit`` bytes (or never ends).
        OSError: it cannot be opened or read.
        UnicodeDecodeError: it is not UTF-8.
    """
    with open(path, "rb") as handle:
        info = os.fstat(handle.fileno())
        too_large = stat.S_ISREG(info.st_mode) and info.st_size > limit  # known without reading
        data = b"" if too_large else handle.read(limit + 1)
    if too_large or len(data) > limit:
        raise FileTooLarge(FileTooLarge.reason(limit, what))
    return data.decode("utf-8")


def _size(limit: int) -> str:
    return f"{limit / MIB:g} MiB" if limit >= MIB else f"{limit:,} bytes"
