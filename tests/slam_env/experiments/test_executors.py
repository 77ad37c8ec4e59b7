"""Local workers do not outlive the command: SIGTERM and Ctrl-C stop ``compare --workers 2``
and its workers at once, with one line and the conventional status, and a parent killed
outright takes its workers with it. Real processes, real signals (Linux). The workers share
the CPUs among their numba threads."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numba
import pytest

from slam_env.experiments.executors import default_workers, process_pool, stop_pool, thread_share
from tests.slam_env.process_helpers import REPO, alive, children, kill_all, wait_for

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

# long enough never to finish before the signal; only its start is paid
COMPARE = [
    sys.executable,
    "-m",
    "slam_env.cli",
    "compare",
    "--scenario",
    "gutmann",
    "--estimators",
    "fastslam2",
    "--seeds",
    "8",
    "--workers",
    "2",
]


def _started_compare() -> tuple[subprocess.Popen, list[int]]:
    """``compare --workers 2`` in a session of its own, once its two workers run."""
    process = subprocess.Popen(
        COMPARE,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        # a command started in the background by a shell without job control inherits SIGINT
        # ignored (POSIX), and so would this one: Ctrl-C is the default here, as in a terminal
        preexec_fn=_default_sigint,
    )

    def workers() -> list[int]:
        return [pid for pid in children(process.pid) if b"spawn_main" in _command(pid)]

    if not wait_for(lambda: len(workers()) == 2, timeout=60):
        process.kill()
        pytest.fail(f"the workers did not start: {process.communicate()}")
    time.sleep(0.5)  # let them reach their first task
    return process, children(process.pid)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _command(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as handle:
            return handle.read()
    except OSError:
        return b""


@pytest.mark.parametrize(
    ("signalled", "status", "line"),
    [
        ("SIGTERM to the command", 143, "slam-env compare: terminated"),
        ("Ctrl-C to its process group", 130, "slam-env compare: interrupted"),
    ],
)
def test_a_signal_stops_the_command_and_its_workers(signalled, status, line):
    process, started = _started_compare()
    try:
        if signalled.startswith("SIGTERM"):
            process.send_signal(signal.SIGTERM)
        else:
            os.killpg(process.pid, signal.SIGINT)
        # generous: a loaded machine (or a cold numba cache) slows the unwinding, not a hang
        _out, err = process.communicate(timeout=90)
        assert process.returncode == status, err
        assert err.decode().splitlines() == [line]
        assert wait_for(lambda: not any(alive(pid) for pid in started), timeout=10), [
            pid for pid in started if alive(pid)
        ]
    finally:
        kill_all([process.pid, *started])


def test_workers_die_with_a_parent_killed_outright():
    process, started = _started_compare()
    try:
        process.kill()  # SIGKILL: no handler runs; the kernel tells the workers
        process.communicate(timeout=30)
        assert wait_for(lambda: not any(alive(pid) for pid in started), timeout=10)
    finally:
        kill_all([process.pid, *started])


def test_stop_pool_terminates_busy_workers_without_waiting_for_their_tasks():
    pool = process_pool(2)
    futures = [pool.submit(time.sleep, 60) for _ in range(6)]
    # running = handed to the call queue: one per worker and one extra
    assert wait_for(lambda: sum(f.running() for f in futures) >= 2, timeout=60)
    assert wait_for(lambda: len(pool._processes) == 2, timeout=60)
    workers = list(pool._processes.values())
    start = time.monotonic()
    stop_pool(pool)
    # the tasks sleep a minute: stopping must not wait for them
    assert time.monotonic() - start < 30
    assert wait_for(lambda: not any(worker.is_alive() for worker in workers), timeout=10)
    assert futures[-1].cancelled()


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
