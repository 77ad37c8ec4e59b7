"""The transfer test (``slam-env transfer``, docs/transfer.md): does the calibrated simulation
predict what the estimators do on the real logs? For each real log: every estimator on the log,
and on N simulations of it (the scenario in the log's arena with its landmarks, driven by its
commands, seeds 0..N-1: :class:`~slam_env.experiments.sources.ReplaySource`), all with one set
of parameters (the scenario's ``[estimators.<name>]`` tables), evaluated alike (trajectory
alignment): real against simulated mean robot error, final landmark error, median pose NEES and
mean NIS, and their ratios; and whether the simulations rank two estimators as the real log does
where the real errors differ by more than the simulations' spread over the seeds.

:func:`without_model` switches one error model off, for the table of what each contributes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import scenarios
from scenarios.error_models import ERROR_MODEL_TABLES
from slam_env.errors import ExperimentError
from slam_env.evaluation import finite_mean
from slam_env.experiments.montecarlo import monte_carlo
from slam_env.experiments.parameters import ParameterSettings, resolve_parameters
from slam_env.experiments.runs import EstimatorSpec, RunOptions, RunResult, json_number
from slam_env.experiments.sources import DatasetSource, ReplaySource

DEFAULT_ESTIMATORS = ("ekf", "fastslam1", "fastslam2", "dead_reckoning")
QUANTITIES = ("robot_error", "landmark_error", "nees_median", "nis_mean")
"""What is compared: mean robot position error over the run [m] and final landmark error [m]
(both trajectory-aligned), the median of the pose NEES over the steps, the mean NIS."""
AGREEMENT_FACTOR = 1.3
"""The transfer targets' bound on simulated over real (and on real over simulated)."""
PROFILE = "thesis"  # the scenario's tables, for the real and the simulated runs alike
ERROR_MODELS = ERROR_MODEL_TABLES
"""The error models that :func:`without_model` can switch off, by table name."""


@dataclasses.dataclass(frozen=True)
class TransferRow:
    """One estimator on one log: the real figures and each simulation's (``draws``, one value
    per seed), keyed by :data:`QUANTITIES`."""

    log: str
    estimator: str
    real: dict[str, float]
    draws: dict[str, tuple[float, ...]]

    @property
    def simulated(self) -> dict[str, float]:
        """The simulations' mean over the seeds (of the finite values)."""
        return {q: finite_mean(np.asarray(v, dtype=np.float64)) for q, v in self.draws.items()}

    @property
    def spread(self) -> dict[str, float]:
        """The simulations' sample standard deviation over the seeds (NaN below two finite)."""
        return {q: _spread(np.asarray(v, dtype=np.float64)) for q, v in self.draws.items()}

    def ratio(self, quantity: str) -> float:
        """Simulated over real (NaN where either is undefined or the real one is 0)."""
        return _ratio(self.simulated[quantity], self.real[quantity])

    def self_agreement(self, quantity: str, factor: float) -> float:
        """The share of the simulations whose ``quantity`` lies within ``factor`` of the mean
        of the other simulations (simulated over real as in :meth:`ratio`, each simulation in
        turn in the real log's place); NaN below three finite draws.

        What a simulator that reproduced the real robot exactly would score on this row: the
        real log is one draw of its own, so the 1.3x test is as noisy as one draw is."""
        draws = np.asarray(self.draws[quantity], dtype=np.float64)
        draws = draws[np.isfinite(draws)]
        if draws.size < 3:
            return math.nan
        others = (draws.sum() - draws) / (draws.size - 1)
        inside = [1 / factor <= _ratio(o, d) <= factor for o, d in zip(others, draws, strict=True)]
        return float(np.mean(inside))

    def to_dict(self) -> dict[str, Any]:
        return {
            "log": self.log,
            "estimator": self.estimator,
            "real": {k: json_number(v) for k, v in self.real.items()},
            "simulated": {k: json_number(v) for k, v in self.simulated.items()},
            "spread": {k: json_number(v) for k, v in self.spread.items()},
            "ratio": {k: json_number(self.ratio(k)) for k in QUANTITIES},
            "draws": {k: [json_number(x) for x in v] for k, v in self.draws.items()},
        }


@dataclasses.dataclass(frozen=True)
class Ranking:
    """Two estimators on one log whose real robot errors differ by more than the simulations'
    spread: ``agrees`` where the simulations order them the same."""

    log: str
    better: str
    worse: str
    agrees: bool


@dataclasses.dataclass(frozen=True)
class Transfer:
    """The transfer test's rows (log-major, estimators in the order given) and rankings."""

    scenario: str
    seeds: int
    rows: tuple[TransferRow, ...]
    rankings: tuple[Ranking, ...]

    def within(self, quantity: str, factor: float) -> tuple[int, int]:
        """How many rows have ``quantity``'s ratio within [1 / factor, factor], of those with
        a ratio."""
        ratios = [row.ratio(quantity) for row in self.rows]
        defined = [r for r in ratios if math.isfinite(r)]
        return sum(1 / factor <= r <= factor for r in defined), len(defined)

    def expected_within(self, quantity: str, factor: float) -> tuple[float, int]:
        """How many rows a simulator identical to the real robot would be expected to have
        within ``factor`` (the sum of :meth:`TransferRow.self_agreement`), of those rows with
        a ratio and at least three simulations."""
        shares = [row.self_agreement(quantity, factor) for row in self.rows]
        shares = [
            share
            for share, row in zip(shares, self.rows, strict=True)
            if math.isfinite(share) and math.isfinite(row.ratio(quantity))
        ]
        return float(sum(shares)), len(shares)

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "seeds": self.seeds,
            "rows": [row.to_dict() for row in self.rows],
            "rankings": [dataclasses.asdict(r) for r in self.rankings],
            "expected_within": {"factor": AGREEMENT_FACTOR}
            | {q: json_number(self.expected_within(q, AGREEMENT_FACTOR)[0]) for q in QUANTITIES},
        }


def without_model(scenario: scenarios.Scenario, model: str) -> scenarios.Scenario:
    """``scenario`` with the error model ``model`` (one of :data:`ERROR_MODELS`) off."""
    if model not in ERROR_MODELS:
        raise ExperimentError(f"error model {model!r}: expected one of {', '.join(ERROR_MODELS)}")
    return scenario.without_error_models(model)


def has_model(scenario: scenarios.Scenario, model: str) -> bool:
    """Whether the error model ``model`` (one of :data:`ERROR_MODELS`) is on."""
    section, key = model.split(".")
    return getattr(getattr(scenario, section), key) is not None


def transfer(
    logs: Sequence[str | Path],
    scenario: str | scenarios.Scenario = "mrclam",
    seeds: int = 3,
    estimators: Sequence[str] = DEFAULT_ESTIMATORS,
    *,
    max_steps: int | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> Transfer:
    """The transfer test (module docstring) of ``logs`` (dataset files with dense truth and
    recorded commands) against ``scenario``, ``seeds`` simulations of each; ``max_steps``: the
    first steps of each log only."""
    chosen = scenarios.resolve(scenario, error=ExperimentError)
    text = scenarios.dumps(chosen)
    specs = [
        EstimatorSpec(name, params=dict(chosen.estimators.get(name, {}))) for name in estimators
    ]
    options = RunOptions(alignment="trajectory", max_steps=max_steps)
    run_options = dict(
        noise=PROFILE, scheduler=scheduler, workers=workers, progress=progress, options=options
    )
    rows: list[TransferRow] = []
    rankings: list[Ranking] = []
    for path in logs:
        log = DatasetSource(str(path))
        simulations = ReplaySource(text, chosen.source, log.path, max_steps)
        _check_same_parameters(specs, log, simulations)
        name = Path(log.path).name
        real = monte_carlo(log, specs, [0], description=f"real {name}", **run_options)
        simulated = monte_carlo(
            simulations, specs, seeds, description=f"simulated {name}", **run_options
        )
        log_rows = []
        for spec in specs:
            real_runs = [r for r in real.runs if r.estimator == spec.title]
            sim_runs = [r for r in simulated.runs if r.estimator == spec.title]
            values = np.array([_figures(r) for r in sim_runs]).reshape(-1, len(QUANTITIES))
            log_rows.append(
                TransferRow(
                    log=name,
                    estimator=spec.title,
                    real=dict(zip(QUANTITIES, _figures(real_runs[0]), strict=True)),
                    draws={
                        q: tuple(column.tolist())
                        for q, column in zip(QUANTITIES, values.T, strict=True)
                    },
                )
            )
        rows += log_rows
        rankings += _rankings(log_rows)
    return Transfer(chosen.name, int(seeds), tuple(rows), tuple(rankings))


def _check_same_parameters(
    specs: Sequence[EstimatorSpec], log: DatasetSource, simulations: ReplaySource
) -> None:
    """The real runs take the log's estimator defaults updated with the scenario's tables; the
    simulations the tables alone. Refuse a log whose defaults set a parameter the tables do
    not: real and simulated runs would then differ in more than their data."""
    settings = ParameterSettings(noise=PROFILE)
    real = resolve_parameters(specs, log, settings)
    simulated = resolve_parameters(specs, simulations, settings)
    scenario = simulations.scenario
    for (spec, real_params), (_, simulated_params) in zip(real, simulated, strict=True):
        if real_params != simulated_params:
            extra = sorted(
                key for key in real_params if real_params[key] != simulated_params.get(key)
            )
            raise ExperimentError(
                f"{log.path}: its estimator defaults for {spec.title} set {', '.join(extra)}, "
                f"which scenario {scenario.name!r}'s [estimators.{spec.name}] table does not: "
                "the real and simulated runs would not share one set of parameters"
            )


def _figures(run: RunResult) -> list[float]:
    nees = np.asarray(run.series.get("nees", []), dtype=np.float64)
    nees = nees[np.isfinite(nees)]
    return [
        float(run.metrics["robot_error_mean"]),
        float(run.metrics["landmark_error_mean"]),
        float(np.median(nees)) if nees.size else math.nan,
        float(run.metrics["nis_mean"]),
    ]


def _spread(values: np.ndarray) -> float:
    """The sample standard deviation of the finite ``values`` (NaN below two)."""
    finite = values[np.isfinite(values)]
    return float(np.std(finite, ddof=1)) if finite.size >= 2 else math.nan


def _ratio(simulated: float, real: float) -> float:
    """Simulated over real (NaN where either is undefined or the real one is 0)."""
    if not (math.isfinite(real) and math.isfinite(simulated)) or real == 0.0:
        return math.nan
    return simulated / real


def _rankings(rows: Sequence[TransferRow]) -> list[Ranking]:
    """Pairs whose real robot errors differ by more than the larger of their simulations'
    spreads over the seeds."""
    found = []
    for i, first in enumerate(rows):
        for second in rows[i + 1 :]:
            real_gap = first.real["robot_error"] - second.real["robot_error"]
            spread = max(first.spread["robot_error"], second.spread["robot_error"])
            if not math.isfinite(real_gap) or not abs(real_gap) > spread:
                continue
            better, worse = (first, second) if real_gap < 0 else (second, first)
            agrees = better.simulated["robot_error"] < worse.simulated["robot_error"]
            found.append(Ranking(first.log, better.estimator, worse.estimator, bool(agrees)))
    return found


def format_transfer(result: Transfer, factor: float = AGREEMENT_FACTOR) -> str:
    """The printed table: per log and estimator, real / simulated (± spread) / ratio of each
    quantity; then the rankings and how many ratios lie within ``factor``."""
    header = f"{'log':<10} {'estimator':<15}" + "".join(
        f" {q + ' real / sim (ratio)':>34}" for q in QUANTITIES
    )
    lines = [
        f"transfer: {result.scenario}, {result.seeds} simulations per log, trajectory-aligned",
        header,
    ]
    for row in result.rows:
        cells = "".join(
            f" {row.real[q]:>9.3f} / {row.simulated[q]:>7.3f}±{row.spread[q]:<6.3f} "
            f"({row.ratio(q):5.2f})"
            for q in QUANTITIES
        )
        lines.append(f"{Path(row.log).stem:<10} {row.estimator:<15}{cells}")
    for quantity in ("robot_error", "nees_median"):
        inside, total = result.within(quantity, factor)
        expected, rows = result.expected_within(quantity, factor)
        reference = (
            f"; a simulation in the real log's place: {expected:.1f} of {rows} expected"
            if rows
            else ""
        )
        lines.append(
            f"{quantity} within {factor}x of the real log's: {inside} of {total} (target: all)"
            + reference
        )
    if result.rankings:
        agree = sum(r.agrees for r in result.rankings)
        lines.append(
            f"rankings where the real robot errors differ by more than the seed spread: "
            f"{agree} of {len(result.rankings)} agree (target: all)"
        )
        lines += [
            f"  {Path(r.log).stem}: {r.better} < {r.worse} {'agrees' if r.agrees else 'DISAGREES'}"
            for r in result.rankings
        ]
    return "\n".join(lines)


def format_ablation(full: Transfer, ablations: dict[str, Transfer]) -> str:
    """Per error model switched off: the simulated mean robot error and median NEES over all
    rows (logs x estimators), against the full model's, and their ratios to the real ones."""

    def summary(result: Transfer, quantity: str) -> tuple[float, float]:
        simulated = np.array([row.simulated[quantity] for row in result.rows])
        ratios = np.array([row.ratio(quantity) for row in result.rows])
        ratios = ratios[np.isfinite(ratios)]
        return finite_mean(simulated), float(np.median(ratios)) if ratios.size else math.nan

    lines = [
        "error models switched off one at a time (mean over logs and estimators; ratio: "
        "median of simulated / real)",
        f"{'model off':<26} {'robot error [m]':>16} {'ratio':>7} {'NEES median':>12} {'ratio':>7}",
    ]
    for name, result in [("(none: all on)", full), *ablations.items()]:
        error, error_ratio = summary(result, "robot_error")
        nees, nees_ratio = summary(result, "nees_median")
        lines.append(
            f"{name:<26} {error:>16.3f} {error_ratio:>7.2f} {nees:>12.2f} {nees_ratio:>7.2f}"
        )
    return "\n".join(lines)
