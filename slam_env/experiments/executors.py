"""Executors with the ``concurrent.futures`` interface (``submit`` returning a Future,
``shutdown``): local worker processes by default, a Dask distributed cluster given a scheduler
address, or this process for a single worker.

Every task is seeded by its arguments alone, so the numbers do not depend on which executor or
worker ran it.

Local workers die with the process that started them (:func:`slam_env.processes.exit_with_parent`)
and leave Ctrl-C to it; when the work is interrupted or fails, the pool's queued tasks are
cancelled and its workers terminated at once rather than waited for.

Each local worker process gets its share of the CPUs for numba's threads (:func:`thread_share`):
FastSLAM's kernels go parallel at large particle sets, and N workers on numba's default of one
thread per CPU would run N times as many threads as there are cores.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterator
from typing import Any

import numba

from slam_env.errors import ExperimentError
from slam_env.processes import exit_with_parent
from slam_env.progress import use_thread_lock

TERMINATE_GRACE_S = 2.0  # the workers' time to act on SIGTERM before they are killed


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


def local_slots(scheduler: str | None = None, workers: int | None = None) -> int:
    """How many runs :func:`executor_for` puts on this machine at a time: ``workers`` (default
    :func:`default_workers`), or 1 with a Dask ``scheduler`` (only the runs kept for the viewer
    stay here)."""
    if scheduler:
        return 1
    return default_workers() if workers is None else max(1, workers)


def process_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """``workers`` spawned processes (spawn: safe with threads, numba and every platform) that
    exit when this process does, leave Ctrl-C to it and run numba on their
    :func:`thread_share` of the CPUs (:func:`start_worker`), all started now."""
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=start_worker,
        initargs=(os.getpid(), thread_share(workers)),
    )
    # The workers start with SIGINT blocked (a child inherits the mask), so that a Ctrl-C
    # while one still imports, before start_worker ignores it, prints no traceback of its
    # own; here it is only deferred to the unblocking. Each submit starts one more worker
    # until there are ``workers``, as none is idle yet.
    with _sigint_blocked():
        for _ in range(workers):
            pool.submit(os.getpid)
    return pool


def start_worker(parent: int, threads: int) -> None:
    """A local worker's start: exit when the process ``parent`` that started it dies, ignore
    Ctrl-C, which reaches the whole process group (the parent stops the pool), keep no
    semaphore that would outlive the worker when it is terminated, and run numba's parallel
    kernels on ``threads`` threads (the setting belongs to the calling thread, the one that
    runs the pool's tasks)."""
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    exit_with_parent(parent)
    use_thread_lock()


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """SIGINT blocked in this thread for the block (where the platform can block signals)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def stop_pool(pool: concurrent.futures.ProcessPoolExecutor) -> None:
    """Cancel the queued tasks and terminate the workers now, without waiting for the tasks
    they run (which may take minutes)."""
    # concurrent.futures has no public way to stop busy workers before Python 3.14
    # (terminate_workers); its _processes map is where their handles are.
    workers = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for worker in workers:
        worker.terminate()
    deadline = time.monotonic() + TERMINATE_GRACE_S
    for worker in workers:
        worker.join(timeout=max(0.0, deadline - time.monotonic()))
    # SIGTERM runs the worker's handler, which a loaded machine may not schedule in time
    for worker in workers:
        if worker.is_alive():
            worker.kill()
            worker.join()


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
    except (OSError, ValueError, TypeError) as error:
        # OSError: nothing answers; ValueError, TypeError: a malformed address
        raise ExperimentError(
            f"--scheduler {address}: cannot connect: {error} (expected an address such as "
            "tcp://HOST:8786)"
        ) from None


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
    except BaseException:  # Ctrl-C, SIGTERM (slam_env.cli) or a failed task
        stop_pool(pool)
        raise
    pool.shutdown(cancel_futures=True)
