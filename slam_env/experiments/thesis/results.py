"""What a reproduction of the thesis' chapter 5 measured (:class:`Report`), from which the
figures, the Markdown report and ``results.json`` are made."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from slam_env.experiments.montecarlo import Comparison, Row
from slam_env.experiments.optimum import Optimum
from slam_env.experiments.thesis.chapter5 import (
    DATASETS,
    SLAM_ESTIMATORS,
    TITLES,
    ParameterExperiment,
    ThesisDataset,
)
from slam_env.experiments.thesis.mapping import ExperimentPoint, Layout


@dataclasses.dataclass(frozen=True)
class Report:
    """What ``reproduce`` wrote and measured.

    Attributes:
        output: the report's directory.
        wall_s: wall-clock seconds of all runs.
        seeds: the Monte Carlo runs per configuration (seeds 0..seeds-1).
        comparisons: per dataset key (:class:`ThesisDataset`.key), every configuration's
            runs and rows.
        layouts: per dataset key, each parameter experiment's points.
        step_lengths: per dataset key, [m] the thesis' setup's step d.
        optima: per dataset key, the final tables' configurations against the causal and the
            smoothed optimum (``slam_env.experiments.optimum``).
        quick: whether this was the quick smoke version.
    """

    output: Path
    wall_s: float
    seeds: int
    comparisons: Mapping[str, Comparison]
    layouts: Mapping[str, Layout]
    step_lengths: Mapping[str, float]
    optima: Mapping[str, Optimum]
    quick: bool = False

    def rows(self, dataset: ThesisDataset) -> dict[str, Row]:
        """The rows of ``dataset``'s comparison by configuration label."""
        return {row.estimator: row for row in self.comparisons[dataset.key].rows}

    def points(
        self, dataset: ThesisDataset, experiment: ParameterExperiment, estimator: str
    ) -> list[ExperimentPoint]:
        """``estimator``'s points of ``experiment`` on ``dataset``, in the thesis' order."""
        return [
            point
            for point in self.layouts[dataset.key][experiment.slug]
            if point.estimator == estimator
        ]

    def summary(self) -> str:
        """A few lines for the terminal: where the report is, and ours beside the thesis'
        errors of the final tables [mm]."""
        lines = [f"report: {self.output / 'report.md'} ({self.wall_s:.0f} s, {self.seeds} seeds)"]
        for dataset in DATASETS:
            rows = self.rows(dataset)
            lines.append(f"{dataset.title} ({dataset.scenario}), mm: ours vs thesis")
            for name in SLAM_ESTIMATORS:
                row, thesis = rows[name], dataset.table[name]
                lines.append(
                    f"  {TITLES[name]:<13} robot {millimetres(row.robot_error_mean):>5} vs "
                    f"{thesis[0]:>4}   landmarks {millimetres(row.landmark_error_mean):>5} vs "
                    f"{thesis[2]:>4}"
                )
            optimum = self.optima[dataset.key]
            lines.append(
                f"  {'optimum':<13} robot {millimetres(optimum.causal['robot']):>5} causal, "
                f"{millimetres(optimum.smoothed['robot']):>5} smoothed; landmarks "
                f"{millimetres(optimum.causal['landmark'])} causal, "
                f"{millimetres(optimum.smoothed['landmark'])} smoothed"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """The ``results.json`` document: every number, with the thesis' tables."""
        return {
            "quick": self.quick,
            "seeds": self.seeds,
            "wall_s": self.wall_s,
            "thesis": {
                d.key: {name: list(values) for name, values in d.table.items()} for d in DATASETS
            },
            "datasets": {key: comparison.to_dict() for key, comparison in self.comparisons.items()},
            "optimum": {key: optimum.to_dict() for key, optimum in self.optima.items()},
            "experiments": {
                key: {
                    slug: [
                        {
                            "estimator": point.estimator,
                            "thesis_value": point.thesis_value,
                            "label": point.label,
                        }
                        for point in points
                    ]
                    for slug, points in layout.items()
                }
                for key, layout in self.layouts.items()
            },
        }


def millimetres(value: float | None) -> str:
    """``value`` [m] in whole mm, "n.a." where it is undefined (None, NaN)."""
    return "n.a." if value is None or not math.isfinite(value) else f"{1e3 * value:.0f}"
