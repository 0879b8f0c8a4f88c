"""Where the independent runs of an experiment or a sweep execute: here, a process pool, or Ray.

Every backend has one operation, ``map(fn, shared, items, on_result)``: it returns
``[fn(shared, item) for item in items]`` in item order, whatever order the runs finish in,
and hands each result to ``on_result(index, result)`` in the calling process as soon as it
arrives (for progress bars, and for sweeps that save every finished run). A backend is
opened once (``with open_backend(settings) as backend``) and serves many ``map`` calls: a
local Ray cluster is started once and stopped at the end. ``shared`` (maps, graphs,
settings) is shipped to each worker once, not with every task: the process pool writes it to
a file each worker reads once, Ray puts it in its object store once. A run is a pure function of
``(shared, item)`` (each carries its own seed), so the results are byte-identical on every
backend and with any number of workers.

A worker that dies (killed, out of memory) has its unfinished runs run again: a run is never
lost, and, because results are kept by item index, never counted twice.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import tempfile
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal, Protocol, TypeVar

S = TypeVar("S")
T = TypeVar("T")
R = TypeVar("R")

OnResult = Callable[[int, Any], None]
"""Called with ``(item index, result)`` in the calling process as each run finishes."""

KINDS = ("serial", "local", "ray")


class Backend(Protocol):
    """Runs ``fn(shared, item)`` for every item and returns the results in item order."""

    def map(self, fn: Callable[[S, T], R], shared: S, items: Sequence[T],
            on_result: OnResult | None = None) -> list[R]: ...


@dataclass(frozen=True)
class BackendSettings:
    """How to run: the CLI's ``--backend``, ``--workers`` and ``--address``."""

    kind: Literal["serial", "local", "ray"] = "local"
    """``serial`` in this process, ``local`` a process pool, ``ray`` a Ray cluster."""
    workers: int | None = None
    """Worker processes (``local``) or CPUs given to a local Ray; default: every core."""
    address: str | None = None
    """Address of an existing Ray cluster (``ray`` only); none: start a local one and stop it."""
    retries: int = 3
    """How often the runs of a worker that died are run again before giving up, >= 0."""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"--backend {self.kind!r}: choose one of {', '.join(KINDS)}")
        if self.workers is not None and (isinstance(self.workers, bool)
                                         or not isinstance(self.workers, int) or self.workers < 1):
            raise ValueError(f"--workers {self.workers!r}: must be an integer >= 1")
        if self.address is not None and self.kind != "ray":
            raise ValueError("--address: only with --backend ray")
        if self.retries < 0:
            raise ValueError(f"retries {self.retries!r}: must be >= 0")

    @property
    def n_workers(self) -> int:
        """The number of workers asked for, every core by default."""
        return self.workers or os.cpu_count() or 1


@contextmanager
def open_backend(settings: BackendSettings | None = None) -> Iterator[Backend]:
    """The backend ``settings`` describe, open for the block (Ray is imported only if asked)."""
    settings = settings if settings is not None else BackendSettings(kind="serial")
    if settings.kind == "serial" or (settings.kind == "local" and settings.n_workers == 1):
        yield SerialBackend()
    elif settings.kind == "local":
        with LocalBackend(settings.n_workers, settings.retries) as local:
            yield local
    else:
        with _ray_session(settings) as ray:
            yield RayBackend(ray, settings.retries)


class SerialBackend:
    """Every run in this process, one after another."""

    def map(self, fn: Callable[[S, T], R], shared: S, items: Sequence[T],
            on_result: OnResult | None = None) -> list[R]:
        results = []
        for i, item in enumerate(items):
            results.append(fn(shared, item))
            if on_result is not None:
                on_result(i, results[-1])
        return results


# ------------------------------------------------------------------ process pool
_WORKER_SHARED: dict[str, Any] = {}
"""In a worker: the ``shared`` value of the map call being served, by its file's path."""


def _call(fn: Callable[[Any, Any], Any], token: str, item: Any) -> Any:
    if token not in _WORKER_SHARED:  # one value per map call: the last one is kept
        _WORKER_SHARED.clear()
        with open(token, "rb") as handle:
            _WORKER_SHARED[token] = pickle.load(handle)
    return fn(_WORKER_SHARED[token], item)


class LocalBackend:
    """A pool of worker processes on this machine.

    Workers come from a fork server (``forkserver``): they start at once, with nothing of
    the caller's state. ``shared`` is pickled once per ``map`` to a file that each worker
    reads once. Opened by :func:`open_backend` (or used as a context manager) the pool
    lives until it is closed, so the many ``map`` calls of ``reproduce all`` pay the
    workers' start-up (imports, the compiled kernels' load from numba's cache: about a
    second each) once; used bare, each ``map`` has its own pool.
    """

    def __init__(self, workers: int, retries: int = 3):
        self.workers, self.retries = workers, retries
        self._pool: ProcessPoolExecutor | None = None
        self._keep = False
        self._dir: tempfile.TemporaryDirectory[str] | None = None

    def __enter__(self) -> LocalBackend:
        self._keep = True
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers and remove the shared values' files."""
        self._keep = False
        self._drop_pool()
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None

    def map(self, fn: Callable[[S, T], R], shared: S, items: Sequence[T],
            on_result: OnResult | None = None) -> list[R]:
        results: dict[int, R] = {}
        if self._dir is None:
            self._dir = tempfile.TemporaryDirectory(prefix="varauto-shared-")
        fd, token = tempfile.mkstemp(dir=self._dir.name, suffix=".pickle")
        try:
            with os.fdopen(fd, "wb") as handle:
                pickle.dump(shared, handle, protocol=pickle.HIGHEST_PROTOCOL)
            for _attempt in range(self.retries + 1):
                todo = [i for i in range(len(items)) if i not in results]
                if not todo:
                    break
                try:
                    self._run(fn, token, items, todo, results, on_result)
                except BrokenProcessPool:
                    self._drop_pool()  # a worker died: what is missing runs in a fresh pool
        finally:
            os.unlink(token)
            if not self._keep:
                self.close()
        return _in_order(results, len(items), self.retries)

    def _pool_for(self, fn: Callable[..., Any], todo: int) -> ProcessPoolExecutor:
        if self._pool is None:
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload([fn.__module__])
            size = self.workers if self._keep else min(self.workers, todo)
            self._pool = ProcessPoolExecutor(size, mp_context=context)
        return self._pool

    def _drop_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def _run(self, fn: Callable[[S, T], R], token: str, items: Sequence[T], todo: list[int],
             results: dict[int, R], on_result: OnResult | None) -> None:
        pool = self._pool_for(fn, len(todo))
        pending: dict[Future[R], int] = {pool.submit(_call, fn, token, items[i]): i
                                         for i in todo}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                i = pending.pop(future)
                results[i] = future.result()  # raises BrokenProcessPool if a worker died
                if on_result is not None:
                    on_result(i, results[i])


def _in_order(results: dict[int, R], n: int, retries: int) -> list[R]:
    missing = [i for i in range(n) if i not in results]
    if missing:
        raise RuntimeError(f"{len(missing)} run(s) lost: their worker died {retries + 1} "
                           f"times (the first is item {missing[0]})")
    return [results[i] for i in range(n)]


# ----------------------------------------------------------------------------- Ray
@contextmanager
def _ray_session(settings: BackendSettings) -> Iterator[Any]:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray: Ray is not installed "
                         "(pip install 'varauto[ray]'; make install does it)") from None
    if ray.is_initialized():  # the caller's own cluster: use it, leave it running
        yield ray
        return
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                              "configure_logging": False}
    if settings.address:
        kwargs["address"] = settings.address
    else:
        kwargs["num_cpus"] = settings.n_workers
    try:
        ray.init(**kwargs)
    except (ConnectionError, RuntimeError) as err:
        raise ValueError(f"--address {settings.address}: cannot join the Ray cluster "
                         f"({err})") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def _ray_call(fn: Callable[[Any, Any], Any], shared: Any, item: Any) -> Any:
    return fn(shared, item)


class RayBackend:
    """Tasks on a Ray cluster; ``shared`` is put in the object store once per ``map``."""

    def __init__(self, ray: Any, retries: int = 3):
        self.ray, self.retries = ray, retries
        self._remote = ray.remote(max_retries=retries, retry_exceptions=False)(_ray_call)

    def map(self, fn: Callable[[S, T], R], shared: S, items: Sequence[T],
            on_result: OnResult | None = None) -> list[R]:
        shared_ref = self.ray.put(shared)
        refs = [self._remote.remote(fn, shared_ref, item) for item in items]
        index = {ref: i for i, ref in enumerate(refs)}
        results: dict[int, R] = {}
        waiting = list(refs)
        while waiting:
            done, waiting = self.ray.wait(waiting, num_returns=1)
            for ref in done:
                results[index[ref]] = self.ray.get(ref)
                if on_result is not None:
                    on_result(index[ref], results[index[ref]])
        return _in_order(results, len(items), self.retries)
