"""The Monte Carlo pose-consistency check of estimators on simulated data: over N independent
runs (one seed each) the pose NEES averaged per step is chi-square(3N) / N for a consistent
filter, so at each step it must lie in that distribution's 95% band; a consistent filter
leaves it on about 95% of the steps (successive steps are correlated, so the fraction varies
more from batch to batch than independent steps would).

``examples/pose_consistency.py`` runs it with the issue's figures (100 seeds x 400 motion steps,
matched noise, M = 100) and prints the table.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from slam_env.evaluation import average_nees, chi2_band
from slam_env.experiments.montecarlo import monte_carlo
from slam_env.experiments.parameters import EstimatorSpec
from slam_env.experiments.runs import RunOptions
from slam_env.experiments.sources import Source

CONFIDENCE = 0.95
"""The band's two-sided probability at each step."""


@dataclasses.dataclass(frozen=True, eq=False)
class PoseConsistency:
    """One estimator's Monte Carlo pose NEES on one data source.

    Attributes:
        estimator: the configuration's label.
        source: the data source's label.
        noise: the noise profile its parameters came from.
        seeds: N, the runs averaged.
        nees: (T,) the average over the runs of the pose NEES at motion steps 1..T (the reset
            pose is known exactly and has none); NaN where no run had one.
        band: the 95% band of an average of N chi-square(3) variables.
    """

    estimator: str
    source: str
    noise: str | None
    seeds: int
    nees: np.ndarray
    band: tuple[float, float]

    @property
    def inside(self) -> float:
        """The fraction of the steps whose average NEES lies inside the band (NaN counts as
        outside)."""
        low, high = self.band
        with np.errstate(invalid="ignore"):
            return float(np.mean((self.nees >= low) & (self.nees <= high)))

    @property
    def mean(self) -> float:
        """The average NEES over the steps and runs."""
        return float(np.nanmean(self.nees))


def pose_consistency(
    source: Source | str,
    estimators: Sequence[str | EstimatorSpec],
    seeds: int | Sequence[int] = 100,
    steps: int = 400,
    *,
    params: Mapping[str, Any] | None = None,
    noise: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> list[PoseConsistency]:
    """Each estimator's :class:`PoseConsistency` over ``seeds`` runs (a count from seed 0, or
    the seeds) of ``steps`` motion steps on ``source`` (a scenario name or a source), with the
    parameter layers of
    :func:`~slam_env.experiments.monte_carlo` (``params``, ``noise``: default ``matched`` on
    simulated data)."""
    comparison = monte_carlo(
        source,
        estimators,
        seeds,
        params=params,
        noise=noise,
        options=RunOptions(max_steps=steps),
        workers=workers,
        progress=progress,
        description="consistency",
    )
    band = chi2_band(3, len(comparison.seeds), CONFIDENCE)
    checks = []
    for row in comparison.rows:
        runs = [run for run in comparison.runs if run.estimator == row.estimator]
        mean, _lower, _upper = average_nees(np.array([run.series["nees"][1:] for run in runs]))
        checks.append(
            PoseConsistency(row.estimator, comparison.source, row.noise, len(runs), mean, band)
        )
    return checks
