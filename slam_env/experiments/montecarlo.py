"""Monte Carlo over seeds and parameter sweeps, run in parallel on an executor.

Work is cut into tasks of one seed and several estimator configurations: the task records (or
loads) the seed's dataset once and replays it through each configuration. When there are fewer
than ``TASKS_PER_SLOT`` (4) seeds per parallel slot, a seed's configurations are split over
several tasks to balance the load, into at most one task per ``MIN_CONFIGS_PER_TASK`` (8)
configurations, except that with fewer seeds than slots they go into enough tasks that every
slot has work (see :func:`plan`); each task then builds the dataset itself (deterministic, so the
numbers do not change).

Thesis-style numbers: each run contributes its mean robot position error over the evaluated
steps and its mean landmark position error at the end; a table row is the mean and standard
deviation over the seeds of those per-run numbers (sample standard deviation, ddof = 1; 0 for a
single run), in metres.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import contextlib
import dataclasses
import functools
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slam_env.dataset import Dataset
from slam_env.errors import ExperimentError, UnknownParameterError
from slam_env.evaluation import Evaluation, History, finite_mean
from slam_env.experiments.executors import InProcessExecutor, executor_for, local_slots
from slam_env.experiments.runs import (
    DEFAULT_OPTIONS,
    EstimatorSpec,
    RunOptions,
    RunResult,
    as_spec,
    json_number,
    replay_of,
    require_run_memory,
    run_on_dataset,
)
from slam_env.experiments.sources import Source, as_source
from slam_env.progress import progress_bar


@dataclasses.dataclass(frozen=True, eq=False)
class Row:
    """One configuration's statistics over its runs (a row of the thesis' tables): of the
    per-step estimates, and in ``smoothed`` (empty for an estimator without ``smoothed()``)
    the same statistics of the smoothed trajectories, keyed ``smoothed_robot_error_mean``,
    ``smoothed_robot_error_std``, ``smoothed_landmark_error_mean``,
    ``smoothed_landmark_error_std``, ``smoothed_heading_error_mean``, ``smoothed_nees_mean``."""

    estimator: str
    name: str
    params: dict[str, Any]
    runs: int
    robot_error_mean: float
    robot_error_std: float
    landmark_error_mean: float
    landmark_error_std: float
    heading_error_mean: float
    runtime_s: float
    steps: int
    nees_mean: float
    nis_mean: float
    landmarks_missing: float
    landmarks_spurious: float
    alignment: str
    smoothed: dict[str, float] = dataclasses.field(default_factory=dict)

    @classmethod
    def from_runs(cls, runs: Sequence[RunResult]) -> Row:
        if not runs:
            raise ExperimentError("a table row needs at least one run")
        first = runs[0]

        def stat(key: str) -> np.ndarray:
            return np.array([run.metrics[key] for run in runs], dtype=np.float64)

        alignments = sorted({str(run.metrics["alignment"]) for run in runs})
        smoothed = {}
        if all("smoothed_robot_error_mean" in run.metrics for run in runs):
            for key in ("robot_error", "landmark_error"):
                values = stat(f"smoothed_{key}_mean")
                smoothed[f"smoothed_{key}_mean"] = finite_mean(values)
                smoothed[f"smoothed_{key}_std"] = _std(values)
            for key in ("heading_error_mean", "nees_mean"):
                smoothed[f"smoothed_{key}"] = finite_mean(stat(f"smoothed_{key}"))
        return cls(
            estimator=first.estimator,
            name=first.name,
            params=dict(first.params),
            runs=len(runs),
            robot_error_mean=finite_mean(stat("robot_error_mean")),
            robot_error_std=_std(stat("robot_error_mean")),
            landmark_error_mean=finite_mean(stat("landmark_error_mean")),
            landmark_error_std=_std(stat("landmark_error_mean")),
            heading_error_mean=finite_mean(stat("heading_error_mean")),
            runtime_s=finite_mean(np.array([run.runtime_s for run in runs])),
            steps=first.steps,
            nees_mean=finite_mean(stat("nees_mean")),
            nis_mean=finite_mean(stat("nis_mean")),
            landmarks_missing=finite_mean(stat("landmarks_missing")),
            landmarks_spurious=finite_mean(stat("landmarks_spurious")),
            alignment=",".join(alignments),
            smoothed=smoothed,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every statistic, the smoothed ones (where there are any) beside the
        others."""
        data = {
            field.name: json_number(getattr(self, field.name))
            for field in dataclasses.fields(self)
            if field.name != "smoothed"
        }
        data["params"] = dict(self.params)
        return data | {key: json_number(value) for key, value in self.smoothed.items()}


@dataclasses.dataclass(frozen=True, eq=False)
class Comparison:
    """Estimators compared on one data source over seeds.

    Attributes:
        source: the data source's label.
        seeds: the seeds, in order.
        runs: every run, grouped by configuration in the order given, then by seed.
        rows: one :class:`Row` per configuration.
        wall_s: wall-clock seconds of the whole comparison.
        histories: per configuration label, the :class:`History` of the first seed's run
            (only if asked for, for the viewer).
        evaluations: per configuration label, the :class:`Evaluation` of that history (as
            the run was evaluated; only with ``histories``).
        dataset: the first seed's dataset (only with ``histories``).
    """

    source: str
    seeds: tuple[int, ...]
    runs: tuple[RunResult, ...]
    rows: tuple[Row, ...]
    wall_s: float
    histories: Mapping[str, History] = dataclasses.field(default_factory=dict)
    evaluations: Mapping[str, Evaluation] = dataclasses.field(default_factory=dict)
    dataset: Dataset | None = None

    def to_dict(self) -> dict[str, Any]:
        """The ``compare --json`` document: ``{"scenario", "seeds", "results": [rows], ...}``
        (``runs`` without their per-step series)."""
        return {
            "scenario": self.source,
            "seeds": len(self.seeds),
            "seed_values": list(self.seeds),
            "wall_s": self.wall_s,
            "results": [row.to_dict() for row in self.rows],
            "runs": [run.to_dict(series=False) for run in self.runs],
        }

    def series_mean(self, label: str, key: str) -> np.ndarray:
        """(T,) the mean over seeds of per-step series ``key`` of configuration ``label``."""
        runs = [run for run in self.runs if run.estimator == label]
        if not runs or any(key not in run.series for run in runs):
            raise ExperimentError(f"no {key!r} series kept for {label!r}")
        values = np.array([run.series[key] for run in runs])
        with np.errstate(invalid="ignore"):
            return np.nansum(values, axis=0) / np.isfinite(values).sum(axis=0)


@dataclasses.dataclass(frozen=True, eq=False)
class Sweep:
    """A parameter swept over values, per estimator."""

    source: str
    parameter: str
    values: tuple[Any, ...]
    seeds: tuple[int, ...]
    rows: tuple[tuple[Any, Row], ...]
    skipped: tuple[str, ...]
    wall_s: float

    def rows_of(self, estimator: str) -> list[tuple[Any, Row]]:
        return [(value, row) for value, row in self.rows if row.name == estimator]

    @property
    def estimators(self) -> list[str]:
        return list(dict.fromkeys(row.name for _value, row in self.rows))

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.source,
            "parameter": self.parameter,
            "values": list(self.values),
            "seeds": len(self.seeds),
            "seed_values": list(self.seeds),
            "skipped": list(self.skipped),
            "wall_s": self.wall_s,
            "results": [{**row.to_dict(), "value": value} for value, row in self.rows],
        }


def resolve_specs(
    specs: Sequence[EstimatorSpec],
    source: Source,
    *,
    max_steps: int | None = None,
    parallel: int = 1,
    max_particles: int = 0,
) -> list[tuple[EstimatorSpec, dict[str, Any]]]:
    """Each spec with its parameters resolved against the source's defaults, its memory
    estimated (:func:`~slam_env.experiments.runs.require_run_memory`, ``parallel`` runs at a
    time) and built once here, so that an unknown estimator, parameter, impossible value or
    a run too large for the machine fails before any work starts."""
    defaults = source.estimator_defaults()
    resolved = [(spec, spec.resolve(defaults)) for spec in specs]
    require_run_memory(
        source, resolved, max_steps=max_steps, parallel=parallel, max_particles=max_particles
    )
    for spec, params in resolved:
        spec.build(params)
    labels = [spec.title for spec in specs]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise ExperimentError(f"estimators: each needs its own label; repeated: {duplicates}")
    return resolved


def monte_carlo(
    source: Source | Dataset | str | Path,
    estimators: Sequence[str | EstimatorSpec],
    seeds: int | Sequence[int] = 10,
    *,
    options: RunOptions = DEFAULT_OPTIONS,
    scheduler: str | None = None,
    workers: int | None = None,
    executor: concurrent.futures.Executor | None = None,
    histories: bool = False,
    max_particles: int = 200,
    progress: bool | None = None,
    description: str = "runs",
) -> Comparison:
    """Every estimator on ``source`` for each seed, in parallel.

    Args:
        source: a scenario name or path, a dataset file, a ``Dataset`` or a source.
        estimators: registered names or :class:`EstimatorSpec`s.
        seeds: a number N (seeds 0..N-1) or the seeds themselves.
        scheduler: a Dask scheduler address; else ``workers`` local processes (default: one
            per CPU; 1 = this process). ``executor``: an executor of your own instead (with
            its number of slots taken to be ``workers`` or 1).
        histories: also return the first seed's histories and dataset (for the viewer),
            with up to ``max_particles`` particles per step.
        progress: a progress bar on stderr (default: only when it is a terminal).
    """
    source = as_source(source, max_steps=options.max_steps)
    seeds = _seed_list(seeds)
    specs = [as_spec(estimator) for estimator in estimators]
    if not specs:
        raise ExperimentError("estimators: expected at least one")
    local = 1 if executor is not None else local_slots(scheduler, workers)
    resolved = resolve_specs(
        specs,
        source,
        max_steps=options.max_steps,
        parallel=min(local, len(seeds) * len(specs)),
        max_particles=max_particles if histories else 0,
    )
    start = time.perf_counter()
    if executor is not None:
        context = contextlib.nullcontext((executor, workers or 1))
    else:
        context = executor_for(scheduler, workers)
    with context as (pool, slots):
        tasks = [
            (seed, [resolved[i] for i in configs])
            for seed, configs in plan(seeds, len(resolved), slots)
        ]
        run_task = functools.partial(
            run_group, source, options=options, max_particles=max_particles
        )
        kept_seed = seeds[0] if histories else None
        outputs = _execute(pool, tasks, run_task, kept_seed, progress, description)
    # Outputs come in task order, seed-major, so each configuration's runs are in seed order.
    runs_by_config: dict[str, list[RunResult]] = {spec.title: [] for spec, _ in resolved}
    kept: dict[str, History] = {}
    kept_evaluations: dict[str, Evaluation] = {}
    dataset = None
    for results, task_histories, task_evaluations, task_dataset in outputs:
        for result in results:
            runs_by_config[result.estimator].append(result)
        kept.update(task_histories)
        kept_evaluations.update(task_evaluations)
        dataset = task_dataset if task_dataset is not None else dataset
    ordered = [run for runs in runs_by_config.values() for run in runs]
    return Comparison(
        source=source.label,
        seeds=tuple(seeds),
        runs=tuple(ordered),
        rows=tuple(Row.from_runs(runs) for runs in runs_by_config.values()),
        wall_s=time.perf_counter() - start,
        histories=kept,
        evaluations=kept_evaluations,
        dataset=dataset,
    )


def sweep(
    source: Source | Any,
    parameter: str,
    values: Sequence[Any],
    estimators: Sequence[str | EstimatorSpec],
    seeds: int | Sequence[int] = 10,
    **kwargs: Any,
) -> Sweep:
    """Each estimator that takes ``parameter``, once per value, on the same datasets.

    Estimators that do not take ``parameter`` are left out (and listed in ``skipped``); if none
    takes it, :class:`~slam_env.errors.UnknownParameterError` is raised before any work. Other
    keyword arguments are those of :func:`monte_carlo`.
    """
    if not values:
        raise ExperimentError(f"sweep over {parameter!r}: expected at least one value")
    base_specs = [as_spec(estimator) for estimator in estimators]
    taking, skipped = [], []
    for spec in base_specs:
        (taking if spec.takes(parameter) else skipped).append(spec)
    if not taking:
        listing = "; ".join(
            f"{spec.name}: {', '.join(sorted(spec.accepted_parameters()))}" for spec in base_specs
        )
        raise UnknownParameterError(
            f"no estimator of {[s.name for s in base_specs]} has a parameter {parameter!r}; "
            f"their parameters are: {listing}"
        )
    specs, keys = [], []
    for spec in taking:
        for value in values:
            label = f"{spec.title}[{parameter}={value}]"
            specs.append(
                dataclasses.replace(spec, params={**spec.params, parameter: value}, label=label)
            )
            keys.append(value)
    comparison = monte_carlo(source, specs, seeds, **kwargs)
    return Sweep(
        source=comparison.source,
        parameter=parameter,
        values=tuple(values),
        seeds=comparison.seeds,
        rows=tuple(zip(keys, comparison.rows, strict=True)),
        skipped=tuple(spec.title for spec in skipped),
        wall_s=comparison.wall_s,
    )


def run_group(
    source: Source,
    seed: int,
    configs: Sequence[tuple[EstimatorSpec, dict[str, Any]]],
    *,
    options: RunOptions,
    keep: bool,
    max_particles: int,
) -> tuple[list[RunResult], dict[str, History], dict[str, Evaluation], Dataset | None]:
    """One task: the seed's dataset through each configuration (runs in a worker); with
    ``keep``, also each run's history and evaluation, and the dataset."""
    dataset = source.dataset(seed)
    replay = replay_of(dataset, options)
    results, histories, evaluations = [], {}, {}
    for spec, params in configs:
        result, history, evaluation = run_on_dataset(
            spec,
            params,
            dataset,
            seed,
            options,
            source_label=source.label,
            max_particles=max_particles if keep else 0,
            replay=replay,
        )
        results.append(result)
        if keep:
            histories[spec.title] = history
            evaluations[spec.title] = evaluation
    return results, histories, evaluations, dataset if keep else None


TASKS_PER_SLOT = 4
"""Enough tasks per parallel slot that the pool stays busy to the end."""
MIN_CONFIGS_PER_TASK = 8
"""A seed is split for balance into at most ceil(configurations / this) tasks, so one with at most
this many configurations is not (each task records or loads its seed's dataset, once per worker
process)."""


def plan(seeds: Sequence[int], configs: int, slots: int) -> list[tuple[int, tuple[int, ...]]]:
    """Tasks as (seed, configuration indices), seed-major.

    One task per seed when there are at least ``TASKS_PER_SLOT`` seeds per slot. With fewer,
    each seed's configurations are dealt round-robin (so heavy and light configurations mix)
    into ceil(``TASKS_PER_SLOT`` x slots / seeds) parts, but no more than
    ceil(configs / ``MIN_CONFIGS_PER_TASK``) (a part may then hold fewer than
    ``MIN_CONFIGS_PER_TASK``: 9 configurations split in two give parts of 5 and 4); when there
    are fewer seeds than slots, into at least ceil(slots / seeds) parts, so that every slot has
    work. Never more parts than configurations.
    """
    count = max(1, len(seeds))
    parts = 1
    if count < TASKS_PER_SLOT * slots:
        parts = min(
            math.ceil(TASKS_PER_SLOT * slots / count), math.ceil(configs / MIN_CONFIGS_PER_TASK)
        )
    if count < slots:
        parts = max(parts, math.ceil(slots / count))
    parts = max(1, min(parts, configs))
    return [(seed, tuple(range(part, configs, parts))) for seed in seeds for part in range(parts)]


def _execute(
    executor: concurrent.futures.Executor,
    tasks: Sequence[tuple[int, list[tuple[EstimatorSpec, dict[str, Any]]]]],
    run_task: Callable[..., Any],
    kept_seed: int | None,
    progress: bool | None,
    description: str,
) -> list[Any]:
    """``run_task(seed, configs, keep)`` for each task (seed, configs), outputs in task order;
    ``keep`` (histories and dataset) for the tasks of ``kept_seed``."""
    # The kept seed's tasks run here: their histories and dataset need not travel back, and
    # this process would only be waiting otherwise.
    kept = [seed == kept_seed for seed, _configs in tasks]
    here = InProcessExecutor()
    outputs: list[Any] = [None] * len(tasks)
    total = sum(len(configs) for _seed, configs in tasks)
    with progress_bar(total, description, "run", progress) as bar:
        futures = {}
        for index in sorted(range(len(tasks)), key=lambda i: kept[i]):
            seed, configs = tasks[index]
            future = (here if kept[index] else executor).submit(
                run_task, seed, configs, keep=kept[index]
            )
            futures[future] = index
        for future in concurrent.futures.as_completed(futures):
            index = futures[future]
            try:
                outputs[index] = future.result()
            except concurrent.futures.process.BrokenProcessPool:
                raise ExperimentError(
                    f"a worker process died abruptly (seed {tasks[index][0]}); run again with "
                    "--workers 1 to see the failure in this process"
                ) from None
            bar.update(len(tasks[index][1]))
    return outputs


def seed_count(count: object) -> int:
    """``count`` as a number of seeds (0..count-1); ExperimentError unless an integer >= 1."""
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise ExperimentError(f"--seeds: expected an integer >= 1, got {count!r}")
    return int(count)


def _seed_list(seeds: int | Sequence[int]) -> list[int]:
    if isinstance(seeds, bool | int | np.integer):
        return list(range(seed_count(seeds)))
    seeds = [int(seed) for seed in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ExperimentError(f"seeds: expected distinct integers, got {seeds}")
    return seeds


def _std(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return math.nan
    return float(finite.std(ddof=1)) if finite.size > 1 else 0.0
