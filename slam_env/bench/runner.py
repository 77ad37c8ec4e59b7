"""``slam-env bench runner``: the Monte Carlo runner's parallel speed-up.

20 Monte Carlo runs (each: record one seed of ``thesis_synthetic``, then FastSLAM 2.0 with the
scenario's parameters over its 4,000 steps, then evaluation) on a pool of 1 worker process and
on a pool of 2. Both pools are warmed up first (interpreter start, imports, numba's cached
kernels), so the figures are the runner's own: wall time per configuration and the speed-up.
Target: at least 1.7x on 2 workers. ``--quick`` does 4 runs of 500 steps.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

from slam_env.bench import Figure
from slam_env.experiments import RunOptions, ScenarioSource, monte_carlo
from slam_env.experiments.executors import process_pool

SCENARIO = "thesis_synthetic"
ESTIMATOR = "fastslam2"


def _warm_up(pause: float) -> None:
    """Import and compile what a run needs, then hold the worker briefly so that each of the
    pool's warm-up tasks lands on a different worker."""
    monte_carlo(
        ScenarioSource.load(SCENARIO, max_steps=20), [ESTIMATOR], [0], workers=1, progress=False
    )
    time.sleep(pause)


def _timed(workers: int, runs: int, max_steps: int | None) -> float:
    pool = process_pool(workers)
    try:
        for future in [pool.submit(_warm_up, 1.0) for _ in range(workers)]:
            future.result()
        source = ScenarioSource.load(SCENARIO, max_steps=max_steps)
        start = time.perf_counter()
        monte_carlo(
            source,
            [ESTIMATOR],
            runs,
            options=RunOptions(max_steps=max_steps, series=False),
            executor=pool,
            workers=workers,
            progress=False,
        )
        return time.perf_counter() - start
    finally:
        pool.shutdown(wait=True)


def run(quick: bool = False) -> Iterator[Figure]:
    runs, max_steps = (4, 500) if quick else (20, None)
    label = f"runner {runs} runs ({ESTIMATOR} on {SCENARIO})"
    one = _timed(1, runs, max_steps)
    yield Figure(f"{label}, 1 worker", one, "s")
    two = _timed(2, runs, max_steps)
    yield Figure(f"{label}, 2 workers", two, "s")
    yield Figure(f"{label}, speed-up 2 vs 1 workers (target >= 1.7)", one / two, "x")
