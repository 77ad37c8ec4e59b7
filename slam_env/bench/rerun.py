"""``slam-env bench rerun``: what logging a whole ``compare`` run to Rerun costs.

The run: ``ekf``, ``fastslam1`` and ``fastslam2`` with the scenario's parameters over one
recorded seed of ``thesis_synthetic`` (4,000 steps), evaluated, in this process (``compare
--seeds 1 --workers 1``). The dataset is recorded beforehand, so the run's time is the
estimators' and the evaluation's only, which makes the ratio below a strict one. Logging it,
as ``compare --save FILE.rrd`` does: the extra time the run takes to keep its histories (up to
200 particles per step), plus :func:`slam_env.viz.recorded.log_comparison` into an ``.rrd``
file until it is flushed. Each figure is the best of a few repeats, since the machine may be shared.
Target: logging at most half the run's own time. ``--quick`` uses 500 steps.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from slam_env.bench import Figure
from slam_env.dataset import Dataset, record
from slam_env.experiments import Comparison, RunOptions, monte_carlo
from slam_env.viz.recorded import log_comparison
from slam_env.viz.session import file_recording

SCENARIO = "thesis_synthetic"
ESTIMATORS = ("ekf", "fastslam1", "fastslam2")
REPEATS = 3


def _compare(dataset: Dataset, options: RunOptions, *, histories: bool) -> tuple[float, Comparison]:
    start = time.perf_counter()
    comparison = monte_carlo(
        dataset,
        list(ESTIMATORS),
        [0],
        options=options,
        workers=1,
        histories=histories,
        progress=False,
    )
    return time.perf_counter() - start, comparison


def _log(comparison: Comparison, path: Path) -> float:
    with file_recording(path) as recording:
        start = time.perf_counter()
        log_comparison(comparison, recording=recording)
        recording.flush()
        return time.perf_counter() - start


def run(quick: bool = False) -> Iterator[Figure]:
    options = RunOptions(max_steps=500 if quick else None)
    dataset = record(SCENARIO, 0)
    steps = len(dataset) - 1 if options.max_steps is None else options.max_steps
    label = f"rerun {len(ESTIMATORS)}-estimator compare, {steps} steps:"
    _compare(dataset, RunOptions(max_steps=20), histories=True)  # imports, numba caches
    run_s = min(_compare(dataset, options, histories=False)[0] for _ in range(REPEATS))
    yield Figure(f"{label} the run", run_s, "s")
    keeping = []
    for _ in range(REPEATS):
        seconds, comparison = _compare(dataset, options, histories=True)
        keeping.append(seconds)
    keep_s = max(0.0, min(keeping) - run_s)
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "compare.rrd"
        log_s = min(_log(comparison, path) for _ in range(REPEATS))
        size = path.stat().st_size
    yield Figure(f"{label} keeping histories", keep_s, "s")
    yield Figure(f"{label} logging to .rrd", log_s, "s")
    yield Figure(f"{label} logging / run (target <= 0.5)", (keep_s + log_s) / run_s, "x")
    yield Figure(f"{label} recording size", size / 1e6, "MB")
