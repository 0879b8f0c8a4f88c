"""Output files: the one way every layer writes one, and the one error a failed write raises.

What is at the path decides how it is written:

* a regular file, or nothing yet, is replaced atomically: the data goes to a temporary file
  in the same folder, is flushed to disk, and the temporary file is renamed over the
  target, so a reader sees the old file or the new one, never half of one, and a write that
  fails (a full disk, Ctrl-C) leaves the old file and no temporary file;
* a symbolic link: the file it points to is replaced so, in that file's folder; the link
  stays a link;
* a FIFO or a character device (``/dev/null``, a terminal), and ``/dev/stdout`` or
  ``/dev/fd/N`` whatever they lead to, are written into, never replaced;
* a folder, a block device or a socket is refused.

A failed write raises :class:`OutputError`, which names the file and the operating
system's reason in one line.

This module knows nothing of the model: it sits below every layer (docs/architecture.md).
"""

from __future__ import annotations

import errno
import os
import stat
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO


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


def write_output(path: str | Path, data: bytes, *, mode: int | None = None) -> Path:
    """Write ``data`` to ``path`` as the module's docstring says; returns ``path``.

    A replaced file gets ``mode``, by default the mode of a plain ``open()`` (the user's
    umask), not ``mkstemp``'s 0600.

    Raises:
        OutputError: naming ``path`` and the OS's reason; a replaced file is untouched and
            no temporary file is left, whatever interrupted the write.
    """
    path = Path(path)
    with writing(path):
        target = output_target(path)
        if target is None:
            _write_into(path, data)
        else:
            replace_file(target, lambda handle: handle.write(data), mode=mode)
    return path


def output_target(path: str | Path, *, into: bool = True) -> Path | None:
    """The regular file a write to ``path`` replaces: ``path`` itself, or the file at the
    end of its symbolic links; ``None`` when ``path`` is written into (a FIFO, a character
    device, a descriptor's link such as ``/dev/stdout``). ``into=False`` refuses those
    too, for an output of several files side by side (a map and its image).

    Raises:
        OutputError: ``path`` is a folder, a block device or a socket, or its links loop.
    """
    path = Path(path)
    with writing(path):
        mode = _mode(path)
        if mode is not None and not stat.S_ISREG(mode):
            if into and (stat.S_ISFIFO(mode) or stat.S_ISCHR(mode)):
                return None
            raise OutputError(path, f"is {kind_of(mode)}; name a file")
        end = _link_end(path)
        if end is None and not into:
            raise OutputError(path, "is an open descriptor's link (/proc); name a file")
        return end


def output_problem(path: str | Path, *, into: bool = True) -> str | None:
    """Why ``path`` cannot be written as an output file, or ``None``, checked before any
    work: a folder, a block device or a socket; a file in a missing folder or in one this
    process cannot create a file in (read-only, ``/proc``, ...); a FIFO or a device it may
    not write to. With ``into=False`` only a regular file (or a new one) will do.
    """
    path = Path(path)
    try:
        target = output_target(path, into=into)
    except OutputError as err:
        return err.reason
    if target is None:
        return None if os.access(path, os.W_OK) else "cannot write it (permission denied)"
    folder = target.parent
    if not folder.is_dir():
        return f"folder {folder} does not exist"
    probe = None
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".probe")
        os.close(fd)
    except OSError as err:
        return f"cannot write in folder {folder} ({err.strerror or err})"
    finally:
        if probe is not None:
            os.unlink(probe)
    return None


def kind_of(mode: int) -> str:
    """What a file of ``mode`` is, in words: ``a FIFO``, ``a folder``, ..."""
    for test, kind in ((stat.S_ISREG, "a file"), (stat.S_ISDIR, "a folder"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a file"


def _mode(path: Path) -> int | None:
    """The mode of what ``path`` leads to (links followed), ``None`` if nothing is there."""
    try:
        return os.stat(path).st_mode
    except FileNotFoundError:
        return None


def _link_end(path: Path) -> Path | None:
    """``path`` with its symbolic links followed; ``None`` for a link that ``/proc`` makes
    (``/dev/stdout`` is ``/proc/self/fd/1``): it leads to an open descriptor's file, which
    only writing into it reaches, not replacing the path its text names."""
    step = path
    for step in _links(path):
        if step.is_symlink() and Path(os.path.realpath(step.parent)).parts[1:2] == ("proc",):
            return None
    return step


def _links(path: Path) -> Iterator[Path]:
    """``path``, then each path its symbolic links lead to, up to the first that is none.

    Raises:
        OutputError: after :data:`_MAX_LINKS` links (they loop), as the OS would (ELOOP).
    """
    for _ in range(_MAX_LINKS):
        yield path
        if not path.is_symlink():
            return
        link = Path(os.readlink(path))
        path = link if link.is_absolute() else path.parent / link
    raise OutputError(path, os.strerror(errno.ELOOP), errno.ELOOP)


_MAX_LINKS = 40
"""Links followed before giving up, as Linux does."""


def _write_into(path: Path, data: bytes) -> None:
    """Write ``data`` into what ``path`` is (a FIFO waits for its reader); nothing is
    created or truncated. A descriptor of this process (``/dev/stdout``) is written
    through itself, after what Python holds for it, so the two never overwrite each other
    in a file that standard output was redirected to."""
    own = _descriptor(path)
    if own is not None:
        sys.stdout.flush()
        sys.stderr.flush()
        _write_all(own, data)
        return
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_NOCTTY | os.O_CLOEXEC)
    try:
        _write_all(fd, data)
    finally:
        os.close(fd)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _descriptor(path: Path) -> int | None:
    """The descriptor of this process that ``path`` names through ``/proc``
    (``/dev/stdout``, ``/dev/fd/1``, ``/proc/self/fd/1``), or ``None``."""
    own = Path(f"/proc/{os.getpid()}/fd")
    for step in _links(path):
        if step.name.isdigit() and Path(os.path.realpath(step.parent)) == own:
            return int(step.name)
    return None


def replace_file(path: str | Path, fill: Callable[[BinaryIO], object], *,
                 mode: int | None = None, durable: bool = True) -> None:
    """Replace the regular file ``path`` atomically by what ``fill(handle)`` writes: into a
    temporary file beside it, flushed to disk (``durable``), then renamed over ``path``.

    Args:
        mode: the file's mode (default: a plain ``open()``'s, the user's umask).
        durable: ``fsync`` before the rename; a cache that is rebuilt when lost skips it.

    Raises:
        OSError: as the OS raised it; the temporary file is removed whatever the exception
            (``KeyboardInterrupt`` too), and ``path`` is untouched.
    """
    path, tmp = Path(path), None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            fill(handle)
            handle.flush()
            if durable:
                os.fsync(handle.fileno())
        os.chmod(tmp, file_mode() if mode is None else mode)
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise
