"""The yardstick: every estimator held against the optimum on the same recordings.

Two optima, from the factor-graph estimators (``estimators.isam2``, ``estimators.smoother``)
run beside the others on every seed's recording:

* the **causal optimum**: ``isam2``'s per-step estimates, the MAP of the data up to each step
  (what a filter tries to be);
* the **smoothed optimum**: ``smoother``'s smoothed trajectory, the MAP of the whole run given
  all the data (what no causal estimator can reach, the floor of the errors).

Both get the noise that generated the data where it is known: on simulated data (a scenario,
or a dataset recorded from one) the scenario's own sensor and odometry model
(``scenarios.noise.matched_noise``), on other data its ``[estimators.isam2]`` /
``[estimators.smoother]`` defaults, else its EKF's (an importer's noise). These are the
yardstick's own parameters (the top layer of ``slam_env.experiments.parameters``): the user's
``--noise``, parameters file and ``--param NAME`` values cannot change its noise (a ``--param
NAME`` it takes otherwise, such as ``association``, applies to it as to every estimator).

Each estimator's robot error (mean position error over the run) and landmark error (at the
end) are divided, seed by seed, by the optimum's on the same recording; a table row is the
mean of those per-seed ratios with their smallest and largest (the spread over seeds).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

import estimators
from scenarios.noise import matched_noise
from slam_env.errors import ExperimentError
from slam_env.experiments.montecarlo import Comparison
from slam_env.experiments.parameters import EstimatorSpec, data_defaults, generating_scenario
from slam_env.experiments.runs import RunResult, json_number
from slam_env.experiments.sources import Source

CAUSAL = "isam2"
SMOOTHED = "smoother"
OPTIMA = (CAUSAL, SMOOTHED)
ERRORS = ("robot", "landmark")


def optimum_parameters(source: Source, name: str) -> dict[str, Any]:
    """The parameters of optimum estimator ``name`` on ``source`` (see the module docstring):
    the generating noise where it is known, those of its parameters the estimator takes."""
    scenario = generating_scenario(source)
    if scenario is None:
        return data_defaults(source.estimator_defaults(), EstimatorSpec(name))
    taken = estimators.parameters(name)
    return {key: value for key, value in matched_noise(scenario).items() if key in taken}


def with_optima(specs: Sequence[EstimatorSpec], source: Source) -> list[EstimatorSpec]:
    """``specs`` and, where they are not among them, ``isam2`` and ``smoother`` with the
    yardstick's parameters (:func:`optimum_parameters`)."""
    names = {spec.title for spec in specs}
    added = [
        EstimatorSpec(name, optimum_parameters(source, name))
        for name in OPTIMA
        if name not in names
    ]
    return [*specs, *added]


@dataclasses.dataclass(frozen=True)
class Ratio:
    """An error over the optimum's on the same recordings: the mean of the per-seed ratios,
    the smallest and the largest, and the seeds that had both (NaN where none had)."""

    mean: float
    low: float
    high: float
    seeds: int

    @classmethod
    def of(cls, errors: np.ndarray, optimum: np.ndarray) -> Ratio:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = errors / optimum
        ratios = ratios[np.isfinite(ratios)]
        if not ratios.size:
            return cls(math.nan, math.nan, math.nan, 0)
        return cls(float(ratios.mean()), float(ratios.min()), float(ratios.max()), ratios.size)

    def to_dict(self) -> dict[str, Any]:
        return {
            "mean": json_number(self.mean),
            "min": json_number(self.low),
            "max": json_number(self.high),
            "seeds": self.seeds,
        }


@dataclasses.dataclass(frozen=True)
class OptimumRow:
    """One estimator against both optima.

    Attributes:
        estimator: its label; ``smoothed`` whether these are the figures of its smoothed
            trajectory (``smoothed_*``) rather than of its per-step estimates.
        causal: per error (``robot``, ``landmark``), the :class:`Ratio` to the causal optimum.
        smoothed_optimum: per error, the :class:`Ratio` to the smoothed optimum.
    """

    estimator: str
    smoothed: bool
    causal: Mapping[str, Ratio]
    smoothed_optimum: Mapping[str, Ratio]

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimator": self.estimator,
            "smoothed": self.smoothed,
            "to_causal_optimum": {key: ratio.to_dict() for key, ratio in self.causal.items()},
            "to_smoothed_optimum": {
                key: ratio.to_dict() for key, ratio in self.smoothed_optimum.items()
            },
        }


@dataclasses.dataclass(frozen=True)
class Optimum:
    """Every estimator of a comparison held against the optima (:func:`against_optimum`).

    Attributes:
        causal, smoothed: per error (``robot``, ``landmark``), the optima's mean over seeds [m].
        rows: one :class:`OptimumRow` per estimator's per-step figures (not the smoother's,
            which are dead reckoning between its solves), then one per estimator's smoothed
            figures (those with ``smoothed()``).
    """

    causal: Mapping[str, float]
    smoothed: Mapping[str, float]
    rows: tuple[OptimumRow, ...]

    def to_dict(self) -> dict[str, Any]:
        """The ``"optimum"`` entry of ``compare --json``."""
        return {
            "causal_optimum": {
                "estimator": CAUSAL,
                **{f"{key}_error_mean": json_number(v) for key, v in self.causal.items()},
            },
            "smoothed_optimum": {
                "estimator": SMOOTHED,
                **{f"{key}_error_mean": json_number(v) for key, v in self.smoothed.items()},
            },
            "rows": [row.to_dict() for row in self.rows],
        }


def _per_seed(runs: Sequence[RunResult], key: str, seeds: Sequence[int]) -> np.ndarray:
    by_seed = {run.seed: run.metrics.get(key, math.nan) for run in runs}
    return np.array([by_seed.get(seed, math.nan) for seed in seeds], dtype=np.float64)


def against_optimum(comparison: Comparison, labels: Sequence[str] | None = None) -> Optimum:
    """The ratios of every estimator of ``comparison`` (which ran ``isam2`` and ``smoother``
    beside them, :func:`with_optima`), or of the configurations ``labels`` and the optima, to
    the causal and the smoothed optimum."""
    runs: dict[str, list[RunResult]] = {}
    for run in comparison.runs:
        if labels is None or run.estimator in labels or run.estimator in OPTIMA:
            runs.setdefault(run.estimator, []).append(run)
    missing = [name for name in OPTIMA if name not in runs]
    if missing:
        raise ExperimentError(f"the optimum needs runs of {missing} beside the others")
    seeds = list(comparison.seeds)
    causal = {e: _per_seed(runs[CAUSAL], f"{e}_error_mean", seeds) for e in ERRORS}
    smoothed = {e: _per_seed(runs[SMOOTHED], f"smoothed_{e}_error_mean", seeds) for e in ERRORS}
    rows = []
    for prefix in ("", "smoothed_"):
        for label, mine in runs.items():
            if f"{prefix}robot_error_mean" not in mine[0].metrics:
                continue
            if label == SMOOTHED and not prefix:
                continue  # between solves the smoother's estimate is only dead reckoning
            errors = {e: _per_seed(mine, f"{prefix}{e}_error_mean", seeds) for e in ERRORS}
            rows.append(
                OptimumRow(
                    label,
                    bool(prefix),
                    {e: Ratio.of(errors[e], causal[e]) for e in ERRORS},
                    {e: Ratio.of(errors[e], smoothed[e]) for e in ERRORS},
                )
            )
    return Optimum(
        {e: _nanmean(causal[e]) for e in ERRORS},
        {e: _nanmean(smoothed[e]) for e in ERRORS},
        tuple(rows),
    )


def _nanmean(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan
