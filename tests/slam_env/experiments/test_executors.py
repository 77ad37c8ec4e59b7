"""Executors: local worker processes share the CPUs among their numba threads."""

from __future__ import annotations

import numba

from slam_env.experiments.executors import default_workers, process_pool, thread_share


def numba_threads() -> int:
    """Run in a worker: the number of threads numba's parallel kernels use there."""
    return numba.get_num_threads()


def test_a_worker_share_is_the_cpus_divided_among_the_workers_at_least_one():
    cpus = default_workers()
    assert thread_share(1) == cpus
    assert thread_share(2) == max(1, cpus // 2)
    assert thread_share(10 * cpus) == 1


def test_each_local_worker_runs_numba_on_its_share_of_the_cpus():
    pool = process_pool(2)
    try:
        counts = {pool.submit(numba_threads).result() for _ in range(4)}
    finally:
        pool.shutdown()
    assert counts == {min(thread_share(2), numba.config.NUMBA_NUM_THREADS)}
