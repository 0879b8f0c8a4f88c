"""On-disk cache of controller fields, so a second start needs no factorisation.

Files live in ``$VARAUTO_CACHE_DIR`` (default ``~/.cache/varauto``) as one uncompressed
``.npy`` array ``(via points, rows, cols)`` named by a hash of the map's ``content_key``,
the via points (names and cells, in order) and a format version. It is read memory-mapped
(read-only), so a start touches only the pages it uses: float64 mantissas barely
compress, and ``savez_compressed`` cost 3.8 s of the ``building`` cold start
(docs/benchmarks.md). Writes are atomic (:func:`varauto.outputs.replace_file`: a temporary
file in the same directory, then ``os.replace``; no temporary file survives an
interrupted write, Ctrl-C included), each file private to the user (0600); a file that
cannot be read or does not match is ignored and rewritten. Fields stay float64: float32
would underflow the far field (values below ~1e-38) to zero.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from varauto.maps.grid import GridMap
from varauto.outputs import replace_file

FORMAT = "varauto-fields-v2"
"""Bumped whenever the meaning of a stored field changes (v2: ``.npy``, far field stored
compressed below 1e-250, docs/control.md "Far field")."""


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
    """The stored ``(k, rows, cols)`` fields, or ``None`` if absent, unreadable or stale."""
    path = _path(key, directory)
    if not path.is_file():
        return None
    try:
        fields = np.load(path, mmap_mode="r", allow_pickle=False)
    except Exception:  # a corrupt file of any kind is simply recomputed
        return None
    if fields.dtype != np.float64 or fields.shape != (len(names), *shape):
        return None
    return np.asarray(fields)  # a read-only view of the mapping, not an np.memmap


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
        replace_file(path, lambda handle: np.save(handle, array, allow_pickle=False),
                     mode=0o600, durable=False)  # lost in a crash: it is recomputed
    except OSError:
        return None
    return path
