"""Run a batch of independent tasks (one upper-level generation) serially or in parallel.

Every executor has ``map(fn, items) -> list`` returning ``fn(item)`` for each item in
submission order, whichever worker finishes first, so a run is deterministic however it
is parallelised.  Tasks are picklable callables plus picklable arguments: each worker
builds its own MuJoCo/IPOPT objects, nothing is shared across processes.

A task never crashes the batch.  An exception raised by ``fn`` becomes a
:class:`TaskFailure` in its slot; a worker process that dies is replaced and its task
retried (``retries`` times), after which that task, too, becomes a :class:`TaskFailure`.

- :class:`SerialExecutor`: in this process, one task after another (debugging, tests).
- :class:`ProcessExecutor`: a local pool of 'forkserver' (or 'spawn') processes.
- :class:`DaskExecutor`: a ``dask.distributed`` scheduler, e.g. on a cluster.

Use :func:`make_executor` to build one from a command-line style string.  All are
context managers; leaving the ``with`` block shuts the workers (or the client) down.
"""

from __future__ import annotations

import multiprocessing
import os
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from ..errors import ConfigError

T = TypeVar("T")
R = TypeVar("R")

__all__ = [
    "DaskExecutor",
    "Executor",
    "ProcessExecutor",
    "SerialExecutor",
    "TaskFailure",
    "make_executor",
]


@dataclass(frozen=True)
class TaskFailure:
    """The result slot of a task that raised or whose worker died (after its retries)."""

    error: str  # one line: "ValueError: bad input" or "worker process died ..."
    traceback: str = ""

    @classmethod
    def from_exception(cls, exc: BaseException) -> TaskFailure:
        text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        return cls(error=f"{type(exc).__name__}: {exc}", traceback=text)


class Executor(Protocol):
    """What the upper level needs: ordered results, failures as values, a context manager."""

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R | TaskFailure]: ...

    def __enter__(self) -> Executor: ...

    def __exit__(self, *exc: object) -> None: ...


def _guarded(fn: Callable[[T], R], item: T) -> R | TaskFailure:
    """Run one task; an exception comes back as a value (it may not even be picklable)."""
    try:
        return fn(item)
    except Exception as exc:
        return TaskFailure.from_exception(exc)


def _check_retries(retries: int) -> int:
    if not isinstance(retries, int) or retries < 0:
        raise ConfigError(f"retries must be a non-negative integer, got {retries!r}")
    return retries


class SerialExecutor:
    """Run the tasks one after another in this process."""

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R | TaskFailure]:
        return [_guarded(fn, item) for item in items]

    def close(self) -> None:
        """Nothing to release; present so every executor can be closed the same way."""

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return "SerialExecutor()"


class ProcessExecutor:
    """A pool of fresh local processes ('forkserver' where available, else 'spawn').

    Forking a process that holds MuJoCo/IPOPT state or threads is unsafe, so workers are
    started clean.  If a worker dies (segfault, OOM killer) the pool is rebuilt and the
    tasks that were running on it are retried up to ``retries`` times, each retry alone
    in the pool so that only the task that kills its worker is charged again; tasks that
    had not started yet are not charged.  The pool starts lazily and is reused across batches.
    """

    def __init__(self, n_workers: int | None = None, *, start_method: str | None = None, retries: int = 1):
        n = (os.cpu_count() or 1) if n_workers is None else n_workers
        if not isinstance(n, int) or n < 1:
            raise ConfigError(f"n_workers must be a positive integer, got {n_workers!r}")
        methods = multiprocessing.get_all_start_methods()
        if start_method is None:
            start_method = "forkserver" if "forkserver" in methods else "spawn"
        if start_method not in ("forkserver", "spawn") or start_method not in methods:
            raise ConfigError(f"start_method must be 'forkserver' or 'spawn' (available here: {methods}), "
                              f"got {start_method!r}")
        self.n_workers = n
        self.start_method = start_method
        self.retries = _check_retries(retries)
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            context = multiprocessing.get_context(self.start_method)
            self._pool = ProcessPoolExecutor(max_workers=self.n_workers, mp_context=context)
        return self._pool

    def _drop_pool(self, kill: bool = False) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if kill:  # do not wait for running tasks (a lower-level solve can take many minutes)
            terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14
            if terminate is not None:
                terminate()
            else:
                for process in list(getattr(pool, "_processes", {}).values()):
                    process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R | TaskFailure]:
        items = list(items)
        results: list[Any] = [None] * len(items)
        deaths = [0] * len(items)
        pending = deque(range(len(items)))
        running: dict[Future, int] = {}

        def worker_died(i: int) -> None:
            deaths[i] += 1
            if deaths[i] > self.retries:
                results[i] = TaskFailure(f"worker process died while running the task ({deaths[i]} times)")
            else:
                pending.appendleft(i)

        while pending or running:
            pool = self._get_pool()
            broken = False
            # Keep at most one task per worker in flight, so a dying pool charges only
            # the tasks that were really running on it; a task already charged runs
            # alone, so an innocent bystander of a crash is not charged twice.
            while pending and len(running) < self.n_workers:
                i = pending[0]
                if running and (deaths[i] > 0 or any(deaths[j] > 0 for j in running.values())):
                    break
                pending.popleft()
                try:
                    running[pool.submit(_guarded, fn, items[i])] = i
                except BrokenProcessPool:
                    pending.appendleft(i)
                    broken = True
                    break
            if not broken:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
            if broken or any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                broken = True
                done, _ = wait(running)  # a broken pool fails every other future at once
            for future in done:
                i = running.pop(future)
                exc = future.exception()
                if exc is None:
                    results[i] = future.result()
                elif isinstance(exc, BrokenProcessPool):
                    worker_died(i)
                else:  # e.g. the task or its result could not be pickled
                    results[i] = TaskFailure.from_exception(exc)
            if broken:
                self._drop_pool()
        return results

    def close(self, kill: bool = False) -> None:
        """Shut the worker processes down, after their running tasks unless ``kill``.

        A later ``map`` starts a new pool.  Leaving a ``with`` block on an exception
        (e.g. Ctrl-C) kills the workers instead of waiting for them.
        """
        self._drop_pool(kill)

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        self.close(kill=exc_type is not None)

    def __repr__(self) -> str:
        return f"ProcessExecutor(n_workers={self.n_workers}, start_method={self.start_method!r})"


class DaskExecutor:
    """Tasks on a running ``dask.distributed`` scheduler, e.g. ``tcp://10.0.0.5:8786``.

    A worker that dies mid-task is replaced by its nanny and the scheduler reruns the
    task elsewhere (up to ``distributed.scheduler.allowed-failures`` deaths, default 3);
    a task that raises is rerun ``retries`` times.  A task that still fails becomes a
    :class:`TaskFailure`.  An unreachable scheduler is a :class:`ConfigError` after
    ``connect_timeout`` seconds.
    """

    def __init__(self, address: str, *, connect_timeout: float = 10.0, retries: int = 1):
        try:
            from distributed import Client
        except ImportError as exc:
            raise ConfigError("the Dask executor needs dask.distributed: pip install 'mjgait[cluster]'") from exc
        if not isinstance(address, str) or "://" not in address:
            raise ConfigError(f"Dask scheduler address must look like tcp://host:port, got {address!r}")
        if not connect_timeout > 0:
            raise ConfigError(f"connect_timeout must be positive, got {connect_timeout!r}")
        self.address = address
        self.retries = _check_retries(retries)
        try:
            self._client = Client(address, timeout=connect_timeout, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler at {address} within {connect_timeout:g} s: {exc}") from exc

    @property
    def n_workers(self) -> int:
        """Workers currently connected to the scheduler."""
        return len(self._client.scheduler_info().get("workers", {}))

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R | TaskFailure]:
        items = list(items)
        if not items:
            return []
        futures = self._client.map(fn, items, pure=False, retries=self.retries)
        results: list[Any] = []
        try:
            for future in futures:  # submission order, whatever finished first
                try:
                    results.append(future.result())
                except Exception as exc:  # the task's own error, KilledWorker, CancelledError
                    results.append(TaskFailure.from_exception(exc))
        except BaseException:  # e.g. Ctrl-C: do not leave the batch running on the cluster
            self._client.cancel(futures)
            raise
        return results

    def close(self) -> None:
        """Disconnect from the scheduler (the cluster itself keeps running)."""
        self._client.close()

    def __enter__(self) -> DaskExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"DaskExecutor({self.address!r})"


def make_executor(spec: str | None) -> SerialExecutor | ProcessExecutor | DaskExecutor:
    """Build an executor from a string: None/'local' (all cores), 'local:N', 'serial', 'tcp://host:port'."""
    if spec is None or spec == "local":
        return ProcessExecutor()
    if not isinstance(spec, str):
        raise ConfigError(f"executor spec must be a string, got {spec!r}")
    if spec == "serial":
        return SerialExecutor()
    if spec.startswith("local:"):
        count = spec.split(":", 1)[1]
        if not count.isdigit() or int(count) < 1:
            raise ConfigError(f"executor 'local:N' needs a positive worker count, got {spec!r}")
        return ProcessExecutor(int(count))
    if spec.startswith(("tcp://", "tls://")):
        return DaskExecutor(spec)
    raise ConfigError(f"unknown executor {spec!r}: use 'local', 'local:N', 'serial' or a tcp://host:port Dask address")
