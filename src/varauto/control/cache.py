"""On-disk cache of controller fields, so a second start needs no factorisation.

Files live in ``$VARAUTO_CACHE_DIR`` (default ``~/.cache/varauto``) as one uncompressed
``.npy`` array ``(via points, rows, cols)`` named by a hash of the map's ``content_key``,
the via points (names and cells, in order) and a format version. It is read memory-mapped
(read-only): float64 mantissas barely compress, and ``savez_compressed`` cost 3.8 s of the
``building`` cold start (docs/benchmarks.md). After the array comes a checksum of every
byte before it (``sha256:`` and the 32-byte SHA-256 digest, hardware-accelerated on most
CPUs), verified on every load: a corrupted byte once changed a plan from 3.75 m to 4.19 m
without a word. Writes are atomic (:func:`varauto.outputs.replace_file`: a temporary file
in the same directory, then ``os.replace``; no temporary file survives an interrupted
write, Ctrl-C included), each file private to the user (0600); a file that cannot be read,
does not match or fails its checksum is a miss, solved again and rewritten, never used.
Fields stay float64: float32 would underflow the far field (values below ~1e-38) to zero.
"""

from __future__ import annotations

import hashlib
import io
import mmap
import os
from pathlib import Path
from typing import BinaryIO

import numpy as np

from varauto.maps.grid import GridMap
from varauto.outputs import replace_file

FORMAT = "varauto-fields-v3"
"""Bumped whenever the meaning of a stored field changes (v2: ``.npy``, far field stored
compressed below 1e-250, docs/control.md "Far field"; v3: the checksum after the array)."""
CHECKSUM = b"sha256:"
"""What the file's trailer starts with; the SHA-256 digest of every byte before it follows."""
TRAILER = len(CHECKSUM) + hashlib.sha256().digest_size


def cache_dir() -> Path:
    """The cache directory: ``$VARAUTO_CACHE_DIR``, else the user's cache folder from
    platformdirs (on Linux ``$XDG_CACHE_HOME/varauto``, default ``~/.cache/varauto``)."""
    env = os.environ.get("VARAUTO_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    import platformdirs

    return platformdirs.user_cache_path("varauto")


def fields_key(grid: GridMap, names: list[str], cells: list[tuple[int, int]]) -> str:
    """A hash of everything the fields depend on."""
    h = hashlib.sha256(FORMAT.encode())
    h.update(grid.content_key.encode())
    h.update(repr([(n, (int(r), int(c))) for n, (r, c) in zip(names, cells, strict=True)]).encode())
    return h.hexdigest()[:32]


def _path(key: str, directory: Path | None) -> Path:
    return (cache_dir() if directory is None else Path(directory)) / f"fields-{key}.npy"


def load_fields(
    key: str, names: list[str], shape: tuple[int, int], directory: Path | None = None
) -> np.ndarray | None:
    """The stored ``(k, rows, cols)`` fields, or ``None`` if absent, unreadable, stale or
    failing their checksum."""
    path = _path(key, directory)
    if not path.is_file():
        return None
    try:
        with open(path, "rb") as file:
            mapped = mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ)
        fields = _verified(mapped)
    except Exception:  # a corrupt file of any kind is simply recomputed
        return None
    if fields is None or fields.dtype != np.float64 or fields.shape != (len(names), *shape):
        return None
    return fields


def _verified(mapped: mmap.mmap) -> np.ndarray | None:
    """The array of a mapped cache file (read-only, on the mapping), or ``None`` unless its
    trailer is the checksum of every byte before it and the array fills those bytes."""
    body = len(mapped) - TRAILER
    if body <= 0 or mapped[body:body + len(CHECKSUM)] != CHECKSUM:
        return None
    if hashlib.sha256(memoryview(mapped)[:body]).digest() != mapped[body + len(CHECKSUM):]:
        return None
    header = io.BytesIO(mapped[: min(body, 65_546)])  # magic, length and a 1.0 header
    if np.lib.format.read_magic(header) != (1, 0):
        return None
    shape, fortran, dtype = np.lib.format.read_array_header_1_0(header)
    count = int(np.prod(shape))
    if fortran or dtype.hasobject or header.tell() + count * dtype.itemsize != body:
        return None
    return np.frombuffer(mapped, dtype, count, header.tell()).reshape(shape)


def save_fields(
    key: str, names: list[str], fields: np.ndarray, directory: Path | None = None
) -> Path | None:
    """Store fields atomically; returns the file, or ``None`` if the directory is unusable.

    ``directory`` defaults to :func:`cache_dir`.
    """
    path = _path(key, directory)
    array = np.ascontiguousarray(fields, dtype=np.float64)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        replace_file(path, lambda handle: _write(handle, array),
                     mode=0o600, durable=False)  # lost in a crash: it is recomputed
    except OSError:
        return None
    return path


def _write(file: BinaryIO, fields: np.ndarray) -> None:
    """The ``.npy`` of C-contiguous ``fields`` followed by its checksum (:data:`CHECKSUM`)."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, np.lib.format.header_data_from_array_1_0(fields))
    data = fields.reshape(-1).view(np.uint8).data  # the array's bytes, not a copy
    digest = hashlib.sha256(header.getvalue())
    digest.update(data)
    file.write(header.getvalue())
    file.write(data)
    file.write(CHECKSUM + digest.digest())
