"""numba's on-disk cache, kept honest across source files.

numba checks a cached kernel against the source file that defines it, and nothing else: a
kernel in one file that calls kernels of another keeps its stale machine code after the
other file changes (the bit-equality tests catch it, a user running an experiment would
not). :func:`drop_if_stale` deletes a module's cache when a file it depends on changed
since the cache was written; the module calls it at import, before any kernel runs.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal, TypedDict

from varauto.outputs import replace_file


class JitOptions(TypedDict, total=False):
    """The keyword arguments of ``numba.njit`` that the kernels pass, typed for ``**``."""

    cache: bool
    nogil: bool
    inline: Literal["never", "always"]


def _key(paths: Sequence[str]) -> str:
    parts = []
    for path in paths:
        st = os.stat(path)
        parts.append(f"{Path(path).name}:{st.st_mtime_ns}:{st.st_size}")
    return "\n".join(parts) + "\n"


def drop_if_stale(module_file: str, depends_on: Sequence[str]) -> bool:
    """Delete ``module_file``'s numba cache if a file of ``depends_on`` changed since.

    The cache is numba's default one, ``__pycache__/<module>.*.nbi|nbc`` beside the module;
    a stamp file there records the dependencies' modification times and sizes. Nothing is
    done when ``$NUMBA_CACHE_DIR`` moves the cache elsewhere or the folder is read-only.

    Returns:
        Whether a stale cache was dropped (or no stamp existed yet).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    here = Path(module_file)
    cache = here.parent / "__pycache__"
    stamp = cache / f"{here.stem}.depends"
    key = _key(depends_on)
    try:
        if stamp.read_text(encoding="utf-8") == key:
            return False
    except OSError:
        pass
    try:
        for path in (*cache.glob(f"{here.stem}.*.nbi"), *cache.glob(f"{here.stem}.*.nbc")):
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        # atomic: workers importing at once never read half a stamp
        replace_file(stamp, lambda handle: handle.write(key.encode("utf-8")), durable=False)
    except OSError:  # a read-only install: numba then caches elsewhere, or not at all
        pass
    return True


def is_cached(module_file: str) -> bool:
    """Whether numba's on-disk cache holds compiled kernels of ``module_file`` (an index
    file beside it, or under ``$NUMBA_CACHE_DIR``): if not, the first call compiles them,
    which takes seconds (``varauto compile`` does it ahead, and ``make install`` runs that)."""
    stem = Path(module_file).stem
    moved = os.environ.get("NUMBA_CACHE_DIR")
    if moved:
        return any(Path(moved).rglob(f"{stem}.*.nbi"))
    return any((Path(module_file).parent / "__pycache__").glob(f"{stem}.*.nbi"))
