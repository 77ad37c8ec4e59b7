"""One run (estimator x data source x seed) and its result, a plain object that survives a JSON
round trip.

What a run does: build the estimator with its parameters resolved against the data
(:func:`~slam_env.experiments.parameters.resolve_parameters`: the data's defaults, the noise
profile, a parameters file, the user's values), drive it over the seed's dataset
(:func:`~slam_env.experiments.drive`), evaluate it against the dataset's ground truth
(:func:`slam_env.evaluation.evaluate`) and keep the summary numbers and the per-step error
series.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import estimators
from estimators.association import LABELLING_MODES
from slam_env import resources
from slam_env.errors import ExperimentError
from slam_env.evaluation import Evaluation, GroundTruth, History, evaluate, smoothed_summary
from slam_env.experiments.loop import Replay, collect, warm_up
from slam_env.experiments.parameters import (
    EstimatorSpec,
    ParameterSettings,
    ParameterTables,
    as_spec,
    resolve_parameters,
)
from slam_env.experiments.sources import DataSize, Source, as_source

RUN_STEP_BYTES = 3300
"""[bytes] peak per step of a run beyond its estimator and dataset: the prepared inputs, the
history and the evaluation (measured with tracemalloc on gutmann: 2.2-3.3 kB)."""
LANDMARK_STEP_BYTES = 2 * (2 + 4) * 8
"""[bytes] per step and landmark of the history's map (means and covariances, twice while
collected)."""
PARTICLE_STEP_BYTES = 48
"""[bytes] per step and particle kept for the viewer (pose and weight, and their collection)."""

SERIES = ("robot_error", "heading_error", "landmark_error", "nees")
"""Per-step series a result keeps: robot position error [m], signed heading error [rad], mean
landmark position error over the matched landmarks [m], pose NEES; NaN where undefined."""
SMOOTHED_SERIES = "smoothed_robot_error"
"""The series a result of an estimator with ``smoothed()`` also keeps: the robot position error
[m] of its smoothed trajectory at each step."""


def run_memory_bytes(
    spec: EstimatorSpec, params: Mapping[str, Any], size: DataSize, max_particles: int
) -> int:
    """Estimated peak bytes of one run of ``spec`` with ``params`` on data of ``size``,
    keeping up to ``max_particles`` particles per step: the estimator's own estimate
    (``estimators.registry.memory_estimate``; 0 where it has none) and the per-step record."""
    build = spec.factory or estimators.registry.factory(spec.name)
    state = estimators.registry.memory_estimate(build, params, size.landmarks) or 0
    per_step = RUN_STEP_BYTES + LANDMARK_STEP_BYTES * 2 * size.landmarks
    per_step += PARTICLE_STEP_BYTES * max_particles
    return state + (size.steps + 1) * per_step


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """The outcome of one run. Errors in metres and radians.

    Attributes:
        estimator: the estimator's label.
        name: its registered name.
        params: the parameters it ran with (resolved: ``slam_env.experiments.parameters``).
        source: the data source's label (scenario or dataset name).
        seed: the run's seed (dataset recording and ``estimator.reset``).
        steps: number of ``(observation, info)`` pairs.
        runtime_s: seconds the estimator spent in predict, update and estimate (and in its
            final ``smoothed()``, where it has one).
        metrics: :meth:`slam_env.evaluation.Evaluation.summary` of the run's per-step
            estimates, plus for an estimator with ``smoothed()`` the ``smoothed_*`` numbers of
            its smoothed trajectory (:func:`slam_env.evaluation.smoothed_summary`).
        series: per-step arrays named in :data:`SERIES` (and :data:`SMOOTHED_SERIES`),
            (steps,) each; may be empty.
        noise: the noise profile its parameters came from (``thesis``, ``matched`` or
            ``importer``, the data's own defaults), or None where unknown.
    """

    estimator: str
    name: str
    params: dict[str, Any]
    source: str
    seed: int | None
    steps: int
    runtime_s: float
    metrics: dict[str, Any]
    series: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    noise: str | None = None

    @property
    def robot_error(self) -> float:
        """The thesis' robot number: mean robot position error over the evaluated steps [m]."""
        return self.metrics["robot_error_mean"]

    @property
    def landmark_error(self) -> float:
        """The thesis' landmark number: mean landmark position error at the end [m]."""
        return self.metrics["landmark_error_mean"]

    def to_dict(self, *, series: bool = True) -> dict[str, Any]:
        """A JSON-ready dict (NaN as None); ``series=False`` leaves the per-step series out."""
        data = {
            "estimator": self.estimator,
            "name": self.name,
            "params": dict(self.params),
            "noise": self.noise,
            "source": self.source,
            "seed": self.seed,
            "steps": self.steps,
            "runtime_s": json_number(self.runtime_s),
            "metrics": {key: json_number(value) for key, value in self.metrics.items()},
        }
        if series:
            data["series"] = {
                key: [json_number(v) for v in values.tolist()]
                for key, values in self.series.items()
            }
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunResult:
        try:
            return cls(
                estimator=data["estimator"],
                name=data["name"],
                params=dict(data["params"]),
                source=data["source"],
                seed=data["seed"],
                steps=int(data["steps"]),
                runtime_s=_fromjson_number(data["runtime_s"]),
                metrics={k: _fromjson_number(v) for k, v in data["metrics"].items()},
                series={
                    key: np.array(values, dtype=np.float64).reshape(-1)
                    for key, values in data.get("series", {}).items()
                },
                noise=data.get("noise"),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise ExperimentError(f"not a run result: {error!r}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RunResult):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How runs are evaluated and what they keep.

    Attributes:
        alignment: ``slam_env.evaluation.ALIGNMENTS``; ``none`` = truth in the frame of the
            initial true pose (automatically ``trajectory`` where that pose is unknown).
        matching: ``auto`` (``assignment`` for ``association="unknown"`` or ``"jcbb"``, whose
            landmark ids are the estimator's own labels, else ``identity``),
            ``identity`` or ``assignment``.
        gate: the assignment gate [m].
        series: keep the per-step error series.
        max_steps: evaluate only the first ``max_steps`` motion steps, or None.
    """

    alignment: str = "none"
    matching: str = "auto"
    gate: float = 1.0
    series: bool = True
    max_steps: int | None = None


DEFAULT_OPTIONS = RunOptions()


def matching_for(params: Mapping[str, Any], matching: str) -> str:
    if matching != "auto":
        return matching
    return "assignment" if params.get("association") in LABELLING_MODES else "identity"


def replay_of(dataset: Any, options: RunOptions = DEFAULT_OPTIONS) -> Replay:
    """The dataset's pairs a run uses (the first ``options.max_steps`` + 1), prepared."""
    steps = len(dataset) if options.max_steps is None else min(len(dataset), options.max_steps + 1)
    return Replay(itertools.islice(dataset.steps(), steps))


def run_on_dataset(
    spec: EstimatorSpec,
    params: Mapping[str, Any],
    dataset: Any,
    seed: int | None,
    options: RunOptions = DEFAULT_OPTIONS,
    *,
    source_label: str | None = None,
    max_particles: int = 0,
    replay: Replay | None = None,
) -> tuple[RunResult, History, Evaluation]:
    """Run ``spec`` with the resolved ``params`` on ``dataset`` and evaluate it; ``replay``:
    :func:`replay_of` the dataset, when several runs share it. Returns the run's result, its
    history and the history's evaluation (which the viewer draws as it is)."""
    if replay is None:
        replay = replay_of(dataset, options)
    steps = len(replay)
    warm_up(spec.factory or spec.name, lambda: spec.build(params), replay)
    history = collect(spec.build(params), replay, seed=seed, max_particles=max_particles)
    truth = GroundTruth.from_dataset(dataset, steps)
    matching = matching_for(params, options.matching)
    evaluation = evaluate(
        history, truth, alignment=options.alignment, matching=matching, gate=options.gate
    )
    metrics = evaluation.summary()
    series = {}
    if options.series:
        values = (
            evaluation.position_error,
            evaluation.heading_error,
            evaluation.landmark_error_per_step,
            evaluation.nees,
        )
        series = dict(zip(SERIES, values, strict=True))
    smoothed = history.smoothed_history()
    if smoothed is not None:  # scored as the per-step estimates are, beside them
        smoothed_evaluation = evaluate(
            smoothed, truth, alignment=options.alignment, matching=matching, gate=options.gate
        )
        metrics.update(smoothed_summary(smoothed_evaluation))
        if options.series:
            series[SMOOTHED_SERIES] = smoothed_evaluation.position_error
    result = RunResult(
        estimator=spec.title,
        name=spec.name,
        params=_plain(params),
        source=source_label or str(getattr(dataset, "name", "dataset")),
        seed=seed,
        steps=steps,
        runtime_s=history.total_seconds,
        metrics=metrics,
        series=series,
        noise=spec.noise,
    )
    return result, history, evaluation


def require_run_memory(
    source: Source,
    configs: Sequence[tuple[EstimatorSpec, Mapping[str, Any]]],
    *,
    max_steps: int | None = None,
    parallel: int = 1,
    max_particles: int = 0,
) -> None:
    """Refuse, before any estimator is built, runs whose estimated memory does not fit
    (:func:`slam_env.resources.require`): ``parallel`` tasks at a time, each a dataset of the
    source and its heaviest configuration. Sources without ``size()`` are not estimated."""
    measure = getattr(source, "size", None)
    size = measure() if callable(measure) else None
    if size is None or not configs:
        return
    if max_steps is not None and max_steps < size.steps:
        size = dataclasses.replace(size, steps=max_steps)
    costs = [run_memory_bytes(spec, params, size, max_particles) for spec, params in configs]
    heaviest = max(range(len(configs)), key=costs.__getitem__)
    spec = configs[heaviest][0]
    shown = ", ".join(f"{key}={value}" for key, value in sorted(spec.params.items()))
    at_once = f", {parallel} at a time" if parallel > 1 else ""
    resources.require(
        parallel * (size.peak_bytes + costs[heaviest]),
        f"running {spec.title}{f' ({shown})' if shown else ''} on {source.label} "
        f"({size.steps:,} steps{at_once})",
        advice="use fewer particles, steps or workers",
    )


def run(
    estimator: str | EstimatorSpec,
    source: Source | Any,
    seed: int = 0,
    *,
    params: Mapping[str, Any] | None = None,
    noise: str | None = None,
    params_file: str | Path | ParameterTables | None = None,
    options: RunOptions = DEFAULT_OPTIONS,
) -> RunResult:
    """One run in this process: ``estimator`` (a registered name or an :class:`EstimatorSpec`)
    on ``source`` (a scenario name or path, a dataset file, a ``Dataset`` or a source) with
    ``seed``, its parameters resolved from the data's defaults, the ``noise`` profile
    (``thesis``, ``matched``; default ``matched`` on simulated data), ``params_file`` (a
    parameters file's path or tables) and ``params`` (``NAME`` or ``EST.NAME`` keys), in that
    order (``slam_env.experiments.parameters``)."""
    source = as_source(source)
    settings = ParameterSettings.of(noise=noise, params_file=params_file, params=params)
    [(spec, resolved)] = resolve_parameters([as_spec(estimator)], source, settings)
    require_run_memory(source, [(spec, resolved)], max_steps=options.max_steps)
    result, _history, _evaluation = run_on_dataset(
        spec, resolved, source.dataset(seed), seed, options, source_label=source.label
    )
    return result


def _plain(params: Mapping[str, Any]) -> dict[str, Any]:
    """Parameters as JSON scalars (numpy scalars to Python ones)."""
    return {
        key: value.item() if isinstance(value, np.generic) else value
        for key, value in params.items()
    }


def json_number(value: Any) -> Any:
    """A number as JSON holds it: a Python scalar, None for NaN and infinities."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _fromjson_number(value: Any) -> Any:
    return math.nan if value is None else value
