"""Where the independent runs of an experiment or a sweep execute: here, a process pool, or Ray.

Every backend has one operation, ``map(fn, shared, items, on_result)``: it returns
``[fn(shared, item) for item in items]`` in item order, whatever order the runs finish in,
and hands each result to ``on_result(index, result)`` in the calling process as soon as it
arrives (for progress bars, and for sweeps that save every finished run). A backend is
opened once (``with open_backend(settings) as backend``) and serves many ``map`` calls: a
local Ray cluster is started once and stopped at the end. ``shared`` (maps, graphs,
settings) is shipped to each worker once, not with every task: the process pool hands it to
each worker's initialiser, Ray puts it in its object store once. A run is a pure function of
``(shared, item)`` (each carries its own seed), so the results are byte-identical on every
backend and with any number of workers.

A worker that dies (killed, out of memory) has its unfinished runs run again: a run is never
lost, and, because results are kept by item index, never counted twice.
"""

from __future__ import annotations

import multiprocessing
import os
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
        yield LocalBackend(settings.n_workers, settings.retries)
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
_WORKER_SHARED: Any = None


def _init_worker(shared: Any) -> None:
    global _WORKER_SHARED  # one value per worker process, set once by the pool's initialiser
    _WORKER_SHARED = shared


def _call(fn: Callable[[Any, Any], Any], item: Any) -> Any:
    return fn(_WORKER_SHARED, item)


class LocalBackend:
    """A pool of worker processes on this machine.

    Workers come from a fork server that imported the run's module once (``forkserver``):
    they start at once, with nothing of the caller's state but ``shared``.
    """

    def __init__(self, workers: int, retries: int = 3):
        self.workers, self.retries = workers, retries

    def map(self, fn: Callable[[S, T], R], shared: S, items: Sequence[T],
            on_result: OnResult | None = None) -> list[R]:
        results: dict[int, R] = {}
        for _attempt in range(self.retries + 1):
            todo = [i for i in range(len(items)) if i not in results]
            if not todo:
                break
            try:
                self._run(fn, shared, items, todo, results, on_result)
            except BrokenProcessPool:
                continue  # a worker died: what is missing runs again in a fresh pool
        return _in_order(results, len(items), self.retries)

    def _run(self, fn: Callable[[S, T], R], shared: S, items: Sequence[T], todo: list[int],
             results: dict[int, R], on_result: OnResult | None) -> None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([fn.__module__])
        with ProcessPoolExecutor(min(self.workers, len(todo)), mp_context=context,
                                 initializer=_init_worker, initargs=(shared,)) as pool:
            pending: dict[Future[R], int] = {pool.submit(_call, fn, items[i]): i for i in todo}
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
