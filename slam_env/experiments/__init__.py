"""Experiments: the driving loop, the estimators' parameters (data defaults, noise profiles,
parameters files, the user's values), single runs, Monte Carlo over seeds, parameter sweeps,
and the executors that run them in parallel (local processes or a Dask cluster). ``plots``
draws their figures (the only matplotlib importer); ``thesis`` reproduces the thesis' chapter
5 (``slam-env reproduce``)."""

from slam_env.evaluation import History, HistoryRecorder
from slam_env.experiments.executors import InProcessExecutor, executor_for
from slam_env.experiments.loop import Replay, collect, drive
from slam_env.experiments.montecarlo import Comparison, Row, Sweep, monte_carlo, plan, sweep
from slam_env.experiments.parameters import (
    EstimatorSpec,
    ParameterSettings,
    read_parameters_file,
    resolve_parameters,
)
from slam_env.experiments.runs import RunOptions, RunResult, run
from slam_env.experiments.sources import DatasetSource, InMemorySource, ScenarioSource, as_source

__all__ = [
    "Comparison",
    "DatasetSource",
    "EstimatorSpec",
    "History",
    "HistoryRecorder",
    "InMemorySource",
    "InProcessExecutor",
    "ParameterSettings",
    "Replay",
    "Row",
    "RunOptions",
    "RunResult",
    "ScenarioSource",
    "Sweep",
    "as_source",
    "collect",
    "drive",
    "executor_for",
    "monte_carlo",
    "plan",
    "read_parameters_file",
    "resolve_parameters",
    "run",
    "sweep",
]
