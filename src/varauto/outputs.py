"""Output files: the one way every layer writes one, and the one error a failed write raises.

A file is replaced atomically: the data goes to a temporary file in the same folder, is
flushed to disk, and the temporary file is renamed over the target, so a reader sees the
old file or the new one, never half of one, and a write that fails (a full disk, Ctrl-C)
leaves the old file and no temporary file. A failed write raises :class:`OutputError`,
which names the file and the operating system's reason in one line.

This module knows nothing of the model: it sits below every layer (docs/architecture.md).
"""

from __future__ import annotations

import os
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class OutputError(OSError):
    """A file that could not be written: :attr:`path` and the OS's :attr:`reason`."""

    def __init__(self, path: str | Path, reason: str, code: int | None = None) -> None:
        super().__init__(code or 0, reason, str(path))
        self.path, self.reason = Path(path), reason

    def __str__(self) -> str:
        return f"{self.path}: cannot write: {self.reason}"


def os_reason(err: OSError) -> str:
    """The OS's reason for ``err`` in one line (``No space left on device``), also for a
    library's error that wraps an errno in a long message (h5py's)."""
    if err.errno:
        return os.strerror(err.errno)
    return " ".join(str(err.strerror or err).split()) or type(err).__name__


@contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Raise the :class:`OutputError` naming ``path`` for an ``OSError`` inside: for files
    written another way than :func:`write_output` (a table appended row by row, another
    library's files)."""
    try:
        yield
    except OutputError:
        raise
    except OSError as err:
        raise OutputError(path, os_reason(err), err.errno) from None


def file_mode() -> int:
    """The mode a new file gets from ``open()``: ``0o666`` less the process's umask."""
    with _UMASK_LOCK:  # reading the umask means setting it: keep other threads out
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


_UMASK_LOCK = threading.Lock()


def write_output(path: str | Path, data: bytes) -> Path:
    """Replace ``path`` by ``data`` atomically; returns ``path``.

    The file gets the mode of a plain ``open()`` (the user's umask), not ``mkstemp``'s 0600.

    Raises:
        OutputError: naming ``path`` and the OS's reason; the old file is untouched and no
            temporary file is left, whatever interrupted the write.
    """
    path = Path(path)
    with writing(path):
        _replace(path, data)
    return path


def _replace(path: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, flush it to disk, rename it."""
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise
