"""``slam-env bench runner``: the Monte Carlo runner's parallel speed-up, and FastSLAM's
parallel kernels beside other work.

* 20 Monte Carlo runs (each: record one seed of ``thesis_synthetic``, then FastSLAM 2.0 with
  the scenario's parameters over its 4,000 steps, then evaluation) on a pool of 1 worker
  process and on a pool of 2. Both pools are warmed up first (interpreter start, imports,
  numba's cached kernels), so the figures are the runner's own: wall time per configuration
  and the speed-up. Target: at least 1.7x on 2 workers.
* The same at M = 4,096 particles (where the kernels go parallel) over 1,000 steps, 4 runs:
  each worker runs numba on its share of the CPUs, so 2 workers are no slower than 1 (with
  numba's default of one thread per CPU in every worker, a run took 3.5 times as long).
* One run at M = 4,096 (1,000 steps) in this process while one other CPU-bound process per
  core keeps the cores busy, on all of numba's threads and on one. Target: on all threads at
  most 1.5x the time on one (spinning OpenMP threads made it 40x).

``--quick`` does 4 runs of 500 steps, the M = 4,096 runs over 300 steps, and the one beside
busy cores over 100 steps, once.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import time
from collections.abc import Iterator

import numba

from slam_env.bench import Figure
from slam_env.experiments import EstimatorSpec, RunOptions, ScenarioSource, monte_carlo
from slam_env.experiments.executors import default_workers, process_pool

SCENARIO = "thesis_synthetic"
ESTIMATOR = "fastslam2"
LARGE_M = 4096
LARGE_STEPS = 1000
LARGE_RUNS = 4
BUSY_REPEATS = 2


def _warm_up(pause: float, spec: EstimatorSpec | str) -> None:
    """Import and compile what a run needs, then hold the worker briefly so that each of the
    pool's warm-up tasks lands on a different worker."""
    monte_carlo(ScenarioSource.load(SCENARIO, max_steps=20), [spec], [0], workers=1, progress=False)
    time.sleep(pause)


def _timed(
    workers: int, runs: int, max_steps: int | None, spec: EstimatorSpec | str = ESTIMATOR
) -> float:
    pool = process_pool(workers)
    try:
        for future in [pool.submit(_warm_up, 1.0, spec) for _ in range(workers)]:
            future.result()
        source = ScenarioSource.load(SCENARIO, max_steps=max_steps)
        start = time.perf_counter()
        monte_carlo(
            source,
            [spec],
            runs,
            options=RunOptions(max_steps=max_steps, series=False),
            executor=pool,
            workers=workers,
            progress=False,
        )
        return time.perf_counter() - start
    finally:
        pool.shutdown(wait=True)


def _busy() -> None:
    """A CPU-bound process that never ends (it is terminated)."""
    while True:
        pass


@contextlib.contextmanager
def _busy_cores() -> Iterator[None]:
    """One CPU-bound process per CPU of this process, for the duration."""
    context = multiprocessing.get_context("spawn")
    burners = [context.Process(target=_busy, daemon=True) for _ in range(default_workers())]
    for burner in burners:
        burner.start()
    try:
        time.sleep(1.0)  # let them start
        yield
    finally:
        for burner in burners:
            burner.terminate()
        for burner in burners:
            burner.join()


def _one_run(spec: EstimatorSpec, steps: int, threads: int, repeats: int) -> float:
    """Seconds of one run in this process on ``threads`` numba threads (best of
    ``repeats``)."""
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        source = ScenarioSource.load(SCENARIO, max_steps=steps)
        options = RunOptions(max_steps=steps, series=False)
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            monte_carlo(source, [spec], [0], options=options, workers=1, progress=False)
            best = min(best, time.perf_counter() - start)
        return best
    finally:
        numba.set_num_threads(previous)


def run(quick: bool = False) -> Iterator[Figure]:
    runs, max_steps = (4, 500) if quick else (20, None)
    label = f"runner {runs} runs ({ESTIMATOR} on {SCENARIO})"
    one = _timed(1, runs, max_steps)
    yield Figure(f"{label}, 1 worker", one, "s")
    two = _timed(2, runs, max_steps)
    yield Figure(f"{label}, 2 workers", two, "s")
    yield Figure(f"{label}, speed-up 2 vs 1 workers (target >= 1.7)", one / two, "x")

    steps = 300 if quick else LARGE_STEPS
    large = EstimatorSpec(ESTIMATOR, {"n_particles": LARGE_M})
    label = f"runner {LARGE_RUNS} runs ({ESTIMATOR} M={LARGE_M}, {steps} steps on {SCENARIO})"
    one = _timed(1, LARGE_RUNS, steps, large)
    yield Figure(f"{label}, 1 worker", one / LARGE_RUNS, "s/run")
    two = _timed(2, LARGE_RUNS, steps, large)
    yield Figure(f"{label}, 2 workers", two / LARGE_RUNS, "s/run")
    yield Figure(f"{label}, speed-up 2 vs 1 workers (target >= 1)", one / two, "x")

    steps, repeats = (100, 1) if quick else (LARGE_STEPS, BUSY_REPEATS)
    label = f"runner {ESTIMATOR} M={LARGE_M}, {steps} steps, one busy process per core"
    _one_run(large, 20, numba.get_num_threads(), 1)  # imports, numba caches
    with _busy_cores():
        single = _one_run(large, steps, 1, repeats)
        every = _one_run(large, steps, numba.get_num_threads(), repeats)
    yield Figure(f"{label}: 1 thread", single, "s")
    yield Figure(f"{label}: {numba.get_num_threads()} threads", every, "s")
    yield Figure(f"{label}: all threads / 1 thread (target <= 1.5)", every / single, "x")
