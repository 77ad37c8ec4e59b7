"""One run (estimator x data source x seed) and its result, a plain object that survives a JSON
round trip.

What a run does: build the estimator from the source's thesis-tuned defaults updated with the
user's parameters, drive it over the seed's dataset (:func:`~slam_env.experiments.drive`),
evaluate it against the dataset's ground truth (:func:`slam_env.evaluation.evaluate`) and keep
the summary numbers and the per-step error series.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

import estimators
from estimators.association import LABELLING_MODES
from slam_env import resources
from slam_env.errors import ExperimentError, UnknownParameterError
from slam_env.evaluation import Evaluation, GroundTruth, History, evaluate, smoothed_summary
from slam_env.experiments.loop import Replay, collect, warm_up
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


@dataclasses.dataclass(frozen=True)
class EstimatorSpec:
    """Which estimator to run with which parameters.

    Attributes:
        name: a registered estimator name (``estimators.names()``).
        params: parameter values on top of the data source's defaults for ``name``.
        label: how results call it (default: ``name``).
        factory: instead of the registry, a picklable callable (for example a user's class
            defined at module level) called with the parameters; ``name`` then only labels it.
    """

    name: str
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    label: str | None = None
    factory: Callable[..., Any] | None = None

    @property
    def title(self) -> str:
        return self.label or self.name

    @property
    def estimator(self) -> str | Callable[..., Any]:
        """What the registry checks: the factory, or the registered name."""
        return self.factory or self.name

    def accepted_parameters(self) -> dict[str, Any]:
        """The estimator's named keyword parameters and their defaults."""
        return estimators.parameters(self.estimator)

    def takes(self, parameter: str) -> bool:
        """Whether the estimator takes the keyword ``parameter`` (any, for ``**kwargs``)."""
        return estimators.registry.takes_parameter(self.estimator, parameter)

    def resolve(self, defaults: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
        """The parameters a run uses: ``defaults[name]`` updated with ``params``.

        Raises:
            UnknownParameterError: a user parameter the estimator does not take (named, with
                the parameters it does take).
        """
        try:
            estimators.registry.check_parameters(
                self.estimator, self.params, name=self.name, values=False
            )
        except estimators.ParameterError as error:
            raise UnknownParameterError(str(error)) from None
        return {**dict(defaults.get(self.name, {})), **dict(self.params)}

    def build(self, params: Mapping[str, Any]) -> Any:
        if self.factory is not None:
            return self.factory(**params)
        return estimators.make(self.name, **params)

    def memory_bytes(self, params: Mapping[str, Any], size: DataSize, max_particles: int) -> int:
        """Estimated peak bytes of one run with ``params`` on data of ``size``, keeping up to
        ``max_particles`` particles per step: the estimator's own estimate
        (``estimators.registry.memory_estimate``; 0 where it has none) and the per-step
        record."""
        build = self.factory or estimators.registry.factory(self.name)
        state = estimators.registry.memory_estimate(build, params, size.landmarks) or 0
        per_step = RUN_STEP_BYTES + LANDMARK_STEP_BYTES * 2 * size.landmarks
        per_step += PARTICLE_STEP_BYTES * max_particles
        return state + (size.steps + 1) * per_step


def as_spec(estimator: str | EstimatorSpec, params: Mapping[str, Any] | None = None):
    if isinstance(estimator, EstimatorSpec):
        if params:
            return dataclasses.replace(estimator, params={**estimator.params, **params})
        return estimator
    if isinstance(estimator, str):
        return EstimatorSpec(estimator, dict(params or {}))
    raise ExperimentError(
        f"estimator: expected a registered name or an EstimatorSpec, got {estimator!r}"
    )


@dataclasses.dataclass(frozen=True, eq=False)
class RunResult:
    """The outcome of one run. Errors in metres and radians.

    Attributes:
        estimator: the estimator's label.
        name: its registered name.
        params: the parameters it ran with (source defaults updated with the user's).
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
    costs = [spec.memory_bytes(params, size, max_particles) for spec, params in configs]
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
    options: RunOptions = DEFAULT_OPTIONS,
) -> RunResult:
    """One run in this process: ``estimator`` (a registered name or an :class:`EstimatorSpec`)
    with ``params`` on ``source`` (a scenario name or path, a dataset file, a ``Dataset`` or a
    source) with ``seed``."""
    source = as_source(source)
    spec = as_spec(estimator, params)
    resolved = spec.resolve(source.estimator_defaults())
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
