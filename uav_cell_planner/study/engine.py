"""Where the study's tasks run: a local process pool, or Dask (a LocalCluster or an existing scheduler).

Both engines have one method, :meth:`Engine.map_unordered`: run ``fn`` on every
task and yield the results as they finish. A task is one layout x every T x
every method (:func:`.sweep.sweep_task`), so a task is some milliseconds to
seconds of numpy work and the engine's overhead per task matters little.

Why Dask (``dask.distributed``) rather than Ray: it installs from PyPI as pure
Python wheels (no bundled binaries, a few MB), runs the sweep's plain functions
unchanged, its ``LocalCluster`` binds to 127.0.0.1 with worker processes, and
``dask-jobqueue`` (SLURM, PBS, SGE, ...) clusters give a scheduler address that
``--scheduler`` takes as is. dask is imported only here, only when a
:class:`DaskEngine` is made: a plain local run needs neither dask nor a scheduler.
"""
from __future__ import annotations

import logging
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Iterable, Iterator, Protocol, Sequence

from ..core import ScenarioError

#: Seconds to wait for an existing Dask scheduler to answer.
CONNECT_TIMEOUT_S = 10.0


class Engine(Protocol):
    """Runs tasks somewhere and yields their results as they finish."""

    #: Worker processes (or threads of the cluster) that run tasks at once.
    workers: int

    def map_unordered(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[Any]:
        """``fn(task)`` for every task, in completion order."""
        ...

    def describe(self) -> str:
        """One line for logs and the summary."""
        ...

    def close(self) -> None:
        """Release the workers (a caller's existing scheduler is left running)."""
        ...


class PoolEngine:
    """The plain local run: ``workers`` processes of a :class:`ProcessPoolExecutor`, or this process for 1.

    :param workers: worker processes (None: ``os.cpu_count()``).
    :raises ScenarioError: ``workers < 1``.
    """

    def __init__(self, workers: int | None = None) -> None:
        if workers is None:
            workers = os.cpu_count() or 1
        if workers < 1:
            raise ScenarioError(f"workers must be >= 1, got {workers}")
        self.workers = int(workers)

    def map_unordered(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[Any]:
        """Serial for one worker or one task, else a pool sized to the tasks, closed when exhausted."""
        tasks = list(tasks)
        if self.workers == 1 or len(tasks) <= 1:
            for task in tasks:
                yield fn(task)
            return
        with ProcessPoolExecutor(max_workers=min(self.workers, len(tasks))) as pool:
            futures = [pool.submit(fn, task) for task in tasks]
            try:
                for future in as_completed(futures):
                    yield future.result()
            finally:
                for future in futures:
                    future.cancel()

    def describe(self) -> str:
        return f"local pool of {self.workers} process(es)" if self.workers > 1 else "this process (no pool)"

    def close(self) -> None:
        """Nothing to release: each map owns its pool."""


class DaskEngine:
    """Tasks on Dask: a new ``LocalCluster`` on 127.0.0.1 (worker processes, one thread each), or ``scheduler``.

    :param scheduler: address of an existing scheduler (``tcp://host:8786``, or a dask-jobqueue cluster's
        ``cluster.scheduler_address``); its workers must be able to import ``uav_cell_planner``.
    :param workers: worker processes of the LocalCluster (None: ``os.cpu_count()``); not with ``scheduler``.
    :raises ScenarioError: dask not installed, ``workers < 1``, both given, or the scheduler unreachable.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None) -> None:
        if scheduler is not None and workers is not None:
            raise ScenarioError(
                f"give either a scheduler address ({scheduler!r}) or a LocalCluster worker count ({workers}), not both"
            )
        if workers is not None and workers < 1:
            raise ScenarioError(f"workers must be >= 1, got {workers}")
        try:
            from distributed import Client, LocalCluster  # lazy: dask/distributed is the optional study extra
        except ImportError:
            raise ScenarioError(
                "the Dask engine needs dask.distributed: pip install 'uav_cell_planner[study]' (requirements-study.txt)"
            ) from None
        self.scheduler = scheduler
        self._cluster = None
        if scheduler is None:
            count = workers if workers is not None else (os.cpu_count() or 1)
            self._cluster = LocalCluster(
                n_workers=count, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=None, silence_logs=logging.CRITICAL,  # shutdown races log ERRORs; task errors still raise
            )
            self._client = Client(self._cluster)
        else:
            try:
                self._client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as err:
                raise ScenarioError(f"cannot reach the Dask scheduler at {scheduler!r}: {err}") from None
        self.workers = max(1, sum(self._client.nthreads().values()))

    def map_unordered(self, fn: Callable[[Any], Any], tasks: Sequence[Any]) -> Iterator[Any]:
        """Submit every task (``pure=False``: never deduplicated), yield results as they complete.

        Results are collected on the client's event loop (``with_results``), not fetched one
        round trip at a time.
        """
        from distributed import as_completed as dask_completed  # lazy: the optional study extra

        tasks = list(tasks)
        if not tasks:
            return
        futures = self._client.map(fn, tasks, pure=False)
        try:
            for _, result in dask_completed(futures, with_results=True):
                yield result
        finally:
            self._client.cancel(futures)
            del futures

    def describe(self) -> str:
        if self.scheduler is not None:
            return f"Dask scheduler {self.scheduler} ({self.workers} worker thread(s))"
        return f"Dask LocalCluster on 127.0.0.1, {self.workers} worker process(es)"

    def close(self) -> None:
        """Close the client, and the LocalCluster if this engine made it."""
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def __enter__(self) -> "DaskEngine":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: Engine names of :func:`make_engine`.
ENGINES = ("pool", "dask")


def make_engine(kind: str, workers: int | None = None, scheduler: str | None = None) -> Engine:
    """The engine the CLI asks for.

    :param kind: ``pool`` (local processes, the default of the CLI) or ``dask`` (a LocalCluster of
        ``workers``, or the existing ``scheduler``); a ``scheduler`` implies ``dask``.
    :raises ScenarioError: unknown kind, bad worker count, ``workers`` with ``scheduler``, scheduler unreachable.
    """
    if kind not in ENGINES:
        raise ScenarioError(f"engine must be one of {', '.join(ENGINES)}, got {kind!r}")
    if kind == "dask" or scheduler is not None:
        return DaskEngine(scheduler=scheduler, workers=workers)
    return PoolEngine(workers)


def drain(engine: Engine, fn: Callable[[Any], Any], tasks: Iterable[Any]) -> list[Any]:
    """Every result of ``engine.map_unordered(fn, tasks)``, in completion order (benchmarks, tests)."""
    return list(engine.map_unordered(fn, list(tasks)))
