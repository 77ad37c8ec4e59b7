"""The thesis' figures 5.1-5.9 from a reproduction's numbers, drawn through
``slam_env.experiments.plots``: one figure per parameter experiment (5.1-5.5: both datasets,
robot and landmark error against the thesis' values) and the error over time of every method
(5.6-5.9: per dataset, robot and landmarks)."""

from __future__ import annotations

from pathlib import Path

from slam_env.experiments import plots
from slam_env.experiments.thesis.chapter5 import (
    BASELINE,
    DATASETS,
    EXPERIMENTS,
    SLAM_ESTIMATORS,
    TITLES,
    ParameterExperiment,
    ThesisDataset,
)
from slam_env.experiments.thesis.mapping import THESIS_SETUP
from slam_env.experiments.thesis.results import Report

PARAMETER_FIGURE_SIZE = (10, 7)
"""[inch] a parameter experiment: a row per dataset, robot and landmark error side by side."""
OVER_TIME_FIGURE_SIZE = (9, 4)
"""[inch] an error-over-time figure."""
LINE_COLOURS = 4
"""Colours of the error-over-time lines: each method keeps its colour in both setups."""


def figure_file(number: str) -> str:
    """The file name of the thesis' figure ``number`` ("5.1" -> "figure_5_1.png")."""
    return f"figure_{number.replace('.', '_')}.png"


def figure_numbers() -> list[str]:
    """The numbers of every figure :func:`draw_figures` draws."""
    numbers = [experiment.figure for experiment in EXPERIMENTS]
    return numbers + [number for dataset in DATASETS for number in dataset.figures]


def draw_figures(report: Report) -> dict[str, str]:
    """Every figure of :func:`figure_numbers`, written into ``report.output``; returns the
    file name of each by figure number."""
    names = {}
    for experiment in EXPERIMENTS:
        names[experiment.figure] = figure_file(experiment.figure)
        _parameter_figure(report, experiment, report.output / names[experiment.figure])
    for dataset in DATASETS:
        for number, key, what in zip(
            dataset.figures, ("robot_error", "landmark_error"), ("robot", "landmarks"), strict=True
        ):
            names[number] = figure_file(number)
            _over_time_figure(report, dataset, number, key, what, report.output / names[number])
    return names


def _parameter_figure(report: Report, experiment: ParameterExperiment, path: Path) -> None:
    """Figure 5.1-5.5: the mean error [mm] over seeds against the thesis' values, per method."""
    figure, axes = plots.new_figure(PARAMETER_FIGURE_SIZE, 2, 2)
    for row_axes, dataset in zip(axes, DATASETS, strict=True):
        rows = report.rows(dataset)
        for name in experiment.estimators:
            points = report.points(dataset, experiment, name)
            x = [point.thesis_value for point in points]
            for axis, key in zip(row_axes, ("robot_error", "landmark_error"), strict=True):
                mean = [1e3 * getattr(rows[point.label], f"{key}_mean") for point in points]
                std = [1e3 * getattr(rows[point.label], f"{key}_std") for point in points]
                plots.error_bars(axis, x, mean, std, TITLES[name])
        for axis, what in zip(row_axes, ("robot", "landmark"), strict=True):
            plots.finish_axis(
                axis,
                title=f"{dataset.title}: {what} position error",
                xlabel=f"thesis {experiment.thesis_label}",
                ylabel="mean error [mm]",
                log_x=experiment.log_x,
                legend_size="small",
            )
    figure.suptitle(f"Figure {experiment.figure}: {experiment.title}")
    plots.save(figure, path)


def _over_time_figure(
    report: Report, dataset: ThesisDataset, number: str, key: str, what: str, path: Path
) -> None:
    """Figure 5.6-5.9: per step, the mean over seeds of the error ``key`` [mm] (log scale) of
    every method, in our setup (solid) and in the thesis' (dashed)."""
    comparison = report.comparisons[dataset.key]
    figure, axis = plots.new_figure(OVER_TIME_FIGURE_SIZE)
    lines = [(name, TITLES[name], "-") for name in (*SLAM_ESTIMATORS, BASELINE)]
    lines += [
        (name + THESIS_SETUP, f"{TITLES[name]}, thesis' setup", "--") for name in SLAM_ESTIMATORS
    ]
    for index, (label, title, style) in enumerate(lines):
        series = 1e3 * comparison.series_mean(label, key)
        plots.line_over_steps(axis, series, style, f"C{index % LINE_COLOURS}", title)
    plots.finish_axis(
        axis,
        title=f"Figure {number}: SLAM {dataset.title} {what}: mean error over "
        f"{len(comparison.seeds)} seed(s)",
        xlabel="step",
        ylabel="position error [mm]",
        log_y=True,
        legend_size="small",
    )
    plots.save(figure, path)
