"""Executors with the ``concurrent.futures`` interface (``submit`` returning a Future,
``shutdown``): local worker processes by default, a Dask distributed cluster given a scheduler
address, or this process for a single worker.

Every task is seeded by its arguments alone, so the numbers do not depend on which executor or
worker ran it.

Each local worker process gets its share of the CPUs for numba's threads (:func:`thread_share`):
FastSLAM's kernels go parallel at large particle sets, and N workers on numba's default of one
thread per CPU would run N times as many threads as there are cores.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator
from typing import Any

import numba

from slam_env.errors import ExperimentError


class InProcessExecutor(concurrent.futures.Executor):
    """Runs each task at ``submit``, in this process (no pickling, easiest to debug)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any):
        future: concurrent.futures.Future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # handed to the caller through the future
            future.set_exception(error)
        return future


def default_workers() -> int:
    """The number of CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def thread_share(workers: int) -> int:
    """numba threads per worker when ``workers`` processes share this process's CPUs: an equal
    share, at least one."""
    return max(1, default_workers() // max(1, workers))


def _start_worker(threads: int) -> None:
    """A worker process's initializer: numba's parallel kernels use ``threads`` threads (the
    setting belongs to the calling thread, the one that runs the pool's tasks)."""
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def process_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """``workers`` spawned processes (spawn: safe with threads, numba and every platform), each
    with its :func:`thread_share` of numba threads."""
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=(thread_share(workers),),
    )


def dask_client(address: str) -> Any:
    """A ``distributed.Client`` connected to the scheduler at ``address``."""
    try:
        import distributed  # deferred: an optional extra (slam-env[dask]) and slow to import
    except ImportError:
        raise ExperimentError(
            "--scheduler needs Dask's distributed scheduler: pip install 'slam-env[dask]'"
        ) from None
    try:
        return distributed.Client(address, timeout="10s")
    except OSError as error:
        raise ExperimentError(f"--scheduler {address}: cannot connect: {error}") from None


def dask_worker_count(client: Any) -> int:
    """Worker threads of the cluster behind ``client`` (each runs one task at a time)."""
    workers = client.scheduler_info(n_workers=-1)["workers"].values()
    return max(1, sum(int(worker.get("nthreads", 1)) for worker in workers))


@contextlib.contextmanager
def executor_for(
    scheduler: str | None = None, workers: int | None = None
) -> Iterator[tuple[concurrent.futures.Executor, int]]:
    """The executor for a command line's ``--scheduler``/``--workers`` and its number of
    parallel slots: a Dask cluster if ``scheduler`` is given, else ``workers`` local processes
    (default: one per CPU), or this process if ``workers`` is 1."""
    if scheduler:
        client = dask_client(scheduler)
        try:
            yield client.get_executor(pure=False), dask_worker_count(client)
        finally:
            client.close()
        return
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ExperimentError(f"--workers: expected an integer >= 1, got {workers}")
    if workers == 1:
        yield InProcessExecutor(), 1
        return
    pool = process_pool(workers)
    try:
        yield pool, workers
    finally:
        pool.shutdown(cancel_futures=True)
