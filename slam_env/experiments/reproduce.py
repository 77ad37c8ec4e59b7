"""``slam-env reproduce``: the thesis' chapter 5 on our simulator, as a Markdown report with
figures, side by side with the thesis' own numbers (de Bos 2011, tables and figures 5.1-5.9).

The thesis' parameters mapped to ours:

* range noise (sigma_r^2 "15% of r") and bearing noise (sigma_phi^2 0.18) are taken literally as
  our ``range_noise`` (a fraction of the range) and ``bearing_noise`` [rad], read as the
  scenario's ``noise_reading`` says (standard deviations by default: "15% of r" and "0.1 to 0.3
  radians" only make sense as such);
* the number of particles M and the threshold N_min (a fraction of M) are ours directly
  (``n_particles``, ``resample_threshold``);
* motion noise: the thesis' sigma_x^2 = sigma_y^2 belong to its move-forward model without
  controls, in units it does not state (4.8 and 1.5 for the two datasets). Ours is the odometry
  model's ``motion_noise``. We identify the thesis' tuned value (table 5.2: 7.5 synthetic, 2.0
  Gutmann) with our scenario's tuned ``motion_noise`` and scale it with the square root of the
  thesis' ratio (its values are variances, ours a standard deviation), so a sweep covers the
  same relative range around the tuned value as the thesis' did.

The parameter experiments start from the thesis' fixed set (5.1) mapped this way and change one
parameter; the final tables and the error-over-time figures use the scenario's tuned values
(its ``[estimators.<name>]`` tables, the thesis' 5.2). Every configuration of one dataset runs
in one Monte Carlo batch, so each seed's recording is shared by all of them.
"""

from __future__ import annotations

import dataclasses
import datetime
import math
import platform
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slam_env import files
from slam_env._about import __version__
from slam_env.errors import ExperimentError
from slam_env.experiments.montecarlo import Comparison, Row, Sweep, monte_carlo, seed_count
from slam_env.experiments.runs import EstimatorSpec, RunOptions
from slam_env.experiments.sources import ScenarioSource

DEFAULT_SEEDS = 5
QUICK_SEEDS = 2
QUICK_STEPS = 100
SLAM_ESTIMATORS = ("ekf", "fastslam1", "fastslam2")
PARTICLE_FILTERS = ("fastslam1", "fastslam2")
BASELINE = "dead_reckoning"
TITLES = {
    "ekf": "EKF-SLAM",
    "fastslam1": "FastSLAM 1.0",
    "fastslam2": "FastSLAM 2.0",
    "dead_reckoning": "dead reckoning",
}


@dataclasses.dataclass(frozen=True)
class ThesisDataset:
    """One of the thesis' datasets, its values and results, and our scenario for it.

    ``table``: per estimator, (robot mean, robot std, landmark mean, landmark std) of the
    thesis' tables 5.2 in mm (std None where the thesis has n.a.). ``final``: per estimator,
    the thesis' selected parameters (5.2) as they stand there: motion noise sigma^2, range noise
    (fraction of r), bearing noise, M, N_min.
    """

    key: str
    title: str
    scenario: str
    motion_noise_base: float
    motion_noise_tuned: float
    motion_noise_values: tuple[float, ...]
    particle_values: tuple[int, ...]
    table: Mapping[str, tuple[float, float | None, float, float | None]]
    figures: tuple[str, str]
    final: Mapping[str, Mapping[str, float]]


SYNTHETIC = ThesisDataset(
    key="synthetic",
    title="synthetic",
    scenario="thesis_synthetic",
    motion_noise_base=4.8,
    motion_noise_tuned=7.5,
    motion_noise_values=(1.0, 3.0, 5.0, 7.0, 9.0),
    particle_values=(1, 10, 100, 500),
    table={
        "ekf": (246, None, 204, None),
        "fastslam1": (712, 130, 633, 331),
        "fastslam2": (425, 40, 474, 115),
    },
    figures=("5.8", "5.9"),
    final={
        "ekf": {"motion_noise": 7.5, "range_noise": 0.15, "bearing_noise": 0.20},
        "fastslam1": {
            "motion_noise": 7.5,
            "range_noise": 0.10,
            "bearing_noise": 0.20,
            "n_particles": 100,
            "resample_threshold": 0.50,
        },
        "fastslam2": {
            "motion_noise": 7.5,
            "range_noise": 0.10,
            "bearing_noise": 0.15,
            "n_particles": 100,
            "resample_threshold": 0.25,
        },
    },
)
GUTMANN = ThesisDataset(
    key="gutmann",
    title="Gutmann",
    scenario="gutmann",
    motion_noise_base=1.5,
    motion_noise_tuned=2.0,
    motion_noise_values=(0.5, 1.0, 1.5, 2.0, 2.5),
    particle_values=(1, 10, 100, 200, 500),
    table={
        "ekf": (116, None, 132, None),
        "fastslam1": (810, 94, 476, 60),
        "fastslam2": (268, 6, 199, 16),
    },
    figures=("5.6", "5.7"),
    final={
        "ekf": {"motion_noise": 2.0, "range_noise": 0.20, "bearing_noise": 0.20},
        "fastslam1": {
            "motion_noise": 2.0,
            "range_noise": 0.30,
            "bearing_noise": 0.20,
            "n_particles": 100,
            "resample_threshold": 0.50,
        },
        "fastslam2": {
            "motion_noise": 2.0,
            "range_noise": 0.10,
            "bearing_noise": 0.15,
            "n_particles": 10,
            "resample_threshold": 0.25,
        },
    },
)
DATASETS = (SYNTHETIC, GUTMANN)

THESIS_BASE = {"range_noise": 0.15, "bearing_noise": 0.18}
THESIS_PARTICLE_BASE = {"n_particles": 100, "resample_threshold": 0.75}


@dataclasses.dataclass(frozen=True)
class ParameterExperiment:
    """One of the thesis' parameter experiments (5.1.1-5.1.4)."""

    figure: str
    slug: str
    title: str
    parameter: str
    thesis_label: str
    estimators: tuple[str, ...]
    values: tuple[float, ...] | None
    thesis_finding: str
    log_x: bool = False

    def thesis_values(self, dataset: ThesisDataset) -> tuple[float, ...]:
        if self.parameter == "motion_noise":
            return dataset.motion_noise_values
        if self.parameter == "n_particles":
            return dataset.particle_values
        return self.values or ()


EXPERIMENTS = (
    ParameterExperiment(
        "5.1",
        "motion_noise",
        "Motion noise",
        "motion_noise",
        "sigma_x^2 = sigma_y^2 (thesis units)",
        SLAM_ESTIMATORS,
        None,
        "EKF-SLAM and FastSLAM 1.0 roughly the same for all values (clearly on Gutmann; an "
        "unexplained EKF landmark peak on synthetic); FastSLAM 2.0 better with more motion "
        "noise.",
    ),
    ParameterExperiment(
        "5.2",
        "range_noise",
        "Relative range noise",
        "range_noise",
        "sigma_r^2 (fraction of r)",
        SLAM_ESTIMATORS,
        (0.10, 0.15, 0.20, 0.25, 0.30),
        "Gutmann: EKF-SLAM unaffected; FastSLAM 1.0 better with more range noise (at 30% its "
        "landmarks almost match FastSLAM 2.0); FastSLAM 2.0 slightly worse with more.",
    ),
    ParameterExperiment(
        "5.3",
        "bearing_noise",
        "Absolute bearing noise",
        "bearing_noise",
        "sigma_phi^2 [rad]",
        SLAM_ESTIMATORS,
        (0.10, 0.15, 0.20, 0.25, 0.30),
        "Little or no impact on any method (apart from EKF-SLAM's odd landmark curve on "
        "synthetic).",
    ),
    ParameterExperiment(
        "5.4",
        "resample_threshold",
        "Sampling strategies",
        "resample_threshold",
        "N_min (fraction of M)",
        PARTICLE_FILTERS,
        (0.0, 0.25, 0.5, 0.75, 1.0),
        "FastSLAM 1.0 best at 50%, worst without resampling, on both datasets; FastSLAM 2.0 "
        "likewise but flatter on synthetic, and independent of N_min on Gutmann.",
    ),
    ParameterExperiment(
        "5.5",
        "n_particles",
        "Number of particles",
        "n_particles",
        "M",
        PARTICLE_FILTERS,
        None,
        "Both improve with more particles, FastSLAM 1.0 worst at 1 and 10 and flat from 100; "
        "FastSLAM 2.0 on Gutmann hardly depends on M (only M = 1 is worse for landmarks).",
        log_x=True,
    ),
)


# ------------------------------------------------------------------------------ mapping


def tuned(defaults: Mapping[str, Mapping[str, Any]], name: str, parameter: str) -> Any:
    """The scenario's tuned value of ``parameter`` for estimator ``name`` (its
    ``[estimators.<name>]`` table, else the estimator's own default)."""
    import estimators

    if parameter in defaults.get(name, {}):
        return defaults[name][parameter]
    return estimators.parameters(name)[parameter]


def thesis_motion_noise(
    value: float, dataset: ThesisDataset, defaults: Mapping[str, Mapping[str, Any]], name: str
) -> float:
    """Our ``motion_noise`` for the thesis' sigma_x^2 = ``value`` on ``dataset`` (see the module
    docstring): the tuned value scaled by sqrt(value / thesis tuned value), or linearly where
    the estimator reads its noise parameters as variances."""
    ratio = value / dataset.motion_noise_tuned
    reading = tuned(defaults, name, "noise_reading")
    factor = ratio if reading == "variance" else math.sqrt(ratio)
    return float(tuned(defaults, name, "motion_noise")) * factor


def to_ours(
    parameter: str,
    value: float,
    dataset: ThesisDataset,
    defaults: Mapping[str, Mapping[str, Any]],
    name: str,
) -> Any:
    if parameter == "motion_noise":
        return thesis_motion_noise(value, dataset, defaults, name)
    if parameter == "n_particles":
        return int(value)
    return float(value)


def thesis_base(
    dataset: ThesisDataset, defaults: Mapping[str, Mapping[str, Any]], name: str
) -> dict[str, Any]:
    """The thesis' fixed parameter set (5.1) for ``name`` in our parameters."""
    params = dict(THESIS_BASE)
    params["motion_noise"] = thesis_motion_noise(dataset.motion_noise_base, dataset, defaults, name)
    if name in PARTICLE_FILTERS:
        params.update(THESIS_PARTICLE_BASE)
    return params


THESIS_HEADING_NOISE = 0.05
"""[rad] per step: the move-forward model's sigma_theta, which the thesis does not give."""


def thesis_setup(dataset: ThesisDataset, name: str, step_length: float) -> dict[str, Any]:
    """The thesis' own final setup (5.2) for ``name``: its move-forward model without controls
    (a constant step ``step_length`` [m] along the heading) and its selected values taken
    literally, sigma_x^2 = sigma_y^2 read as mm^2 (sigma in m = sqrt(value) / 1000), with
    ``THESIS_HEADING_NOISE`` as sigma_theta and standard-deviation readings throughout."""
    values = dataset.final[name]
    params: dict[str, Any] = {
        "motion_model": "move_forward",
        "step_length": step_length,
        "motion_noise": math.sqrt(values["motion_noise"]) / 1000.0,
        "heading_noise": THESIS_HEADING_NOISE,
        "range_noise": values["range_noise"],
        "bearing_noise": values["bearing_noise"],
        "noise_reading": "std",
    }
    for key in ("n_particles", "resample_threshold"):
        if key in values:
            params[key] = values[key]
    return params


def mean_odometry_step(dataset: Any) -> float:
    """[m] the mean distance per motion step the robot's odometry reports: the thesis' d."""
    odometry = np.asarray(dataset.observations["odometry"])[1:, :2]
    return float(np.hypot(odometry[:, 0], odometry[:, 1]).mean())


def experiment_specs(
    dataset: ThesisDataset,
    defaults: Mapping[str, Mapping[str, Any]],
    quick: bool,
    step_length: float,
) -> tuple[list[EstimatorSpec], dict[str, list[tuple[str, float, str]]]]:
    """Every configuration of ``dataset``: the final tables' (labels = estimator names), the
    thesis' own setup (labels ``<name>[thesis]``) and each parameter experiment's, with, per
    experiment slug, (estimator, thesis value, label)."""
    specs = [EstimatorSpec(name) for name in (*SLAM_ESTIMATORS, BASELINE)]
    specs += [
        EstimatorSpec(name, thesis_setup(dataset, name, step_length), f"{name}[thesis]")
        for name in SLAM_ESTIMATORS
    ]
    layout: dict[str, list[tuple[str, float, str]]] = {}
    for experiment in EXPERIMENTS:
        values = experiment.thesis_values(dataset)
        if quick:
            values = (values[0], values[-1])
            if experiment.parameter == "n_particles":
                values = (1, 10)
        entries = []
        for name in experiment.estimators:
            base = thesis_base(dataset, defaults, name)
            for value in values:
                label = f"{name}[{experiment.slug}={value:g}]"
                ours = to_ours(experiment.parameter, value, dataset, defaults, name)
                specs.append(EstimatorSpec(name, {**base, experiment.parameter: ours}, label))
                entries.append((name, value, label))
        layout[experiment.slug] = entries
    return specs, layout


# ------------------------------------------------------------------------------ the report


@dataclasses.dataclass(frozen=True)
class Report:
    """What ``reproduce`` wrote and measured."""

    output: Path
    wall_s: float
    seeds: int
    comparisons: Mapping[str, Comparison]
    layouts: Mapping[str, Mapping[str, list[tuple[str, float, str]]]]
    step_lengths: Mapping[str, float]

    def summary(self) -> str:
        lines = [f"report: {self.output / 'report.md'} ({self.wall_s:.0f} s, {self.seeds} seeds)"]
        for dataset in DATASETS:
            comparison = self.comparisons[dataset.key]
            rows = {row.estimator: row for row in comparison.rows}
            lines.append(f"{dataset.title} ({dataset.scenario}), mm: ours vs thesis")
            for name in SLAM_ESTIMATORS:
                row, thesis = rows[name], dataset.table[name]
                lines.append(
                    f"  {TITLES[name]:<13} robot {_mm(row.robot_error_mean):>5} vs "
                    f"{thesis[0]:>4}   landmarks {_mm(row.landmark_error_mean):>5} vs "
                    f"{thesis[2]:>4}"
                )
        return "\n".join(lines)


def require_matplotlib() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend, or a clear error."""
    try:
        import matplotlib
    except ImportError:
        raise ExperimentError("figures need matplotlib: pip install 'slam-env[plot]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def reproduce(
    output: str | Path,
    *,
    seeds: int | None = None,
    quick: bool = False,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> Report:
    """Run the thesis' chapter 5 and write ``output``/report.md with its figures and
    ``output``/results.json with every number (``output`` is created if missing).

    Raises:
        OutputPathError: before any run, if ``output`` is not a directory that can be
            created or written in, or one of the files of :func:`output_names` in it cannot
            be written.
        ExperimentError: before any run, if ``seeds`` is not an integer >= 1.
    """
    seeds = seed_count((QUICK_SEEDS if quick else DEFAULT_SEEDS) if seeds is None else seeds)
    output = files.check_output_directory(output)
    for name in output_names():
        files.check_output_file(output / name)
    plt = require_matplotlib()
    start = time.perf_counter()
    comparisons: dict[str, Comparison] = {}
    layouts: dict[str, dict[str, list[tuple[str, float, str]]]] = {}
    step_lengths: dict[str, float] = {}
    options = RunOptions(max_steps=QUICK_STEPS if quick else None)
    for dataset in DATASETS:
        source = ScenarioSource.load(dataset.scenario, max_steps=options.max_steps)
        step_length = step_lengths[dataset.key] = mean_odometry_step(source.dataset(0))
        specs, layout = experiment_specs(dataset, source.estimator_defaults(), quick, step_length)
        comparisons[dataset.key] = monte_carlo(
            source,
            specs,
            seeds,
            options=options,
            scheduler=scheduler,
            workers=workers,
            progress=progress,
            description=dataset.scenario,
        )
        layouts[dataset.key] = layout
    wall_s = time.perf_counter() - start
    report = Report(output, wall_s, seeds, comparisons, layouts, step_lengths)
    figures = _draw_figures(plt, report)
    files.write_json(output / "results.json", _results_document(report, quick))
    files.write_text(output / "report.md", _markdown(report, figures, quick))
    return report


def output_names() -> list[str]:
    """The files :func:`reproduce` writes into its output directory."""
    numbers = [experiment.figure for experiment in EXPERIMENTS]
    numbers += [number for dataset in DATASETS for number in dataset.figures]
    return ["report.md", "results.json", *(_figure_file(number) for number in numbers)]


# ------------------------------------------------------------------------------ figures


def _figure_file(number: str) -> str:
    return f"figure_{number.replace('.', '_')}.png"


def plot_sweep(result: Sweep, path: str | Path) -> None:
    """Robot and landmark error versus the swept value, one line per estimator (mean, with
    the standard deviation over seeds as error bars)."""
    plt = require_matplotlib()
    figure, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for name in result.estimators:
        rows = result.rows_of(name)
        values = [value for value, _row in rows]
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        x = values if numeric else list(range(len(values)))
        for axis, key in zip(axes, ("robot_error", "landmark_error"), strict=True):
            mean = [getattr(row, f"{key}_mean") for _value, row in rows]
            std = [getattr(row, f"{key}_std") for _value, row in rows]
            axis.errorbar(x, mean, yerr=std, marker="o", capsize=3, label=name)
            if not numeric:
                axis.set_xticks(x, [str(v) for v in values])
    for axis, title in zip(axes, ("robot position error", "landmark position error"), strict=True):
        axis.set_xlabel(result.parameter)
        axis.set_ylabel(f"{title} [m]")
        axis.grid(alpha=0.3)
        axis.legend()
    figure.suptitle(f"{result.source}: {len(result.seeds)} seed(s)")
    _save(plt, figure, path)


def _draw_figures(plt, report: Report) -> dict[str, str]:
    names = {}
    for experiment in EXPERIMENTS:
        figure, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
        for row_axes, dataset in zip(axes, DATASETS, strict=True):
            rows = _rows(report, dataset)
            for name in experiment.estimators:
                entries = [e for e in report.layouts[dataset.key][experiment.slug] if e[0] == name]
                x = [value for _name, value, _label in entries]
                for axis, key in zip(row_axes, ("robot_error", "landmark_error"), strict=True):
                    mean = [1e3 * getattr(rows[label], f"{key}_mean") for *_, label in entries]
                    std = [1e3 * getattr(rows[label], f"{key}_std") for *_, label in entries]
                    axis.errorbar(x, mean, yerr=std, marker="o", capsize=3, label=TITLES[name])
            for axis, what in zip(row_axes, ("robot", "landmark"), strict=True):
                axis.set_title(f"{dataset.title}: {what} position error")
                axis.set_xlabel(f"thesis {experiment.thesis_label}")
                axis.set_ylabel("mean error [mm]")
                axis.grid(alpha=0.3)
                if experiment.log_x:
                    axis.set_xscale("log")
                axis.legend(fontsize="small")
        figure.suptitle(f"Figure {experiment.figure}: {experiment.title}")
        names[experiment.figure] = _figure_file(experiment.figure)
        _save(plt, figure, report.output / names[experiment.figure])
    for dataset in DATASETS:
        comparison = report.comparisons[dataset.key]
        for figure_number, key, what in zip(
            dataset.figures, ("robot_error", "landmark_error"), ("robot", "landmarks"), strict=True
        ):
            figure, axis = plt.subplots(figsize=(9, 4), constrained_layout=True)
            lines = [(name, TITLES[name], "-") for name in (*SLAM_ESTIMATORS, BASELINE)]
            lines += [
                (f"{name}[thesis]", f"{TITLES[name]}, thesis' setup", "--")
                for name in SLAM_ESTIMATORS
            ]
            for index, (label, title, style) in enumerate(lines):
                series = 1e3 * comparison.series_mean(label, key)
                steps = np.arange(series.size)
                finite = np.isfinite(series)
                axis.plot(
                    steps[finite],
                    series[finite],
                    style,
                    color=f"C{index % 4}",
                    label=title,
                    linewidth=1,
                )
            axis.set_yscale("log")
            axis.set_title(
                f"Figure {figure_number}: SLAM {dataset.title} {what}: mean error over "
                f"{len(comparison.seeds)} seed(s)"
            )
            axis.set_xlabel("step")
            axis.set_ylabel("position error [mm]")
            axis.grid(alpha=0.3)
            axis.legend(fontsize="small")
            names[figure_number] = _figure_file(figure_number)
            _save(plt, figure, report.output / names[figure_number])
    return names


def _save(plt, figure, path: str | Path) -> None:
    with files.atomic_path(path, suffix=".png") as temporary:
        figure.savefig(temporary, dpi=110, format="png")
    plt.close(figure)


# ------------------------------------------------------------------------------ text


def _rows(report: Report, dataset: ThesisDataset) -> dict[str, Row]:
    return {row.estimator: row for row in report.comparisons[dataset.key].rows}


def _mm(value: float | None) -> str:
    return "n.a." if value is None or not math.isfinite(value) else f"{1e3 * value:.0f}"


def _thesis_number(value: float | None) -> str:
    """A number of the thesis' tables as printed there, "n.a." where it has none."""
    return "n.a." if value is None else f"{value:g}"


def _final_table(report: Report, dataset: ThesisDataset) -> list[str]:
    """Ours (the scenario's tuned setup, and the thesis' own setup) beside the thesis' table."""
    rows = _rows(report, dataset)
    lines = [
        "| method | setup | robot mean | robot std | robot mean (thesis) | robot std (thesis) "
        "| landmarks mean | landmarks std | landmarks mean (thesis) | landmarks std (thesis) "
        "| ours / thesis (robot, landmarks) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    entries = [(name, name, "ours (odometry)") for name in (*SLAM_ESTIMATORS, BASELINE)]
    entries += [(name, f"{name}[thesis]", "thesis' (move-forward)") for name in SLAM_ESTIMATORS]
    for name, label, setup in entries:
        row = rows[label]
        thesis = dataset.table.get(name)
        if thesis:
            ratio = (
                f"{1e3 * row.robot_error_mean / thesis[0]:.2f}, "
                f"{1e3 * row.landmark_error_mean / thesis[2]:.2f}"
            )
            cells = [_thesis_number(value) for value in thesis]
        else:
            ratio, cells = "", ["", "", "", ""]
        lines.append(
            f"| {TITLES[name]} | {setup} | {_mm(row.robot_error_mean)} | "
            f"{_mm(row.robot_error_std)} | {cells[0]} | {cells[1]} | "
            f"{_mm(row.landmark_error_mean)} | {_mm(row.landmark_error_std)} | {cells[2]} | "
            f"{cells[3]} | {ratio} |"
        )
    return lines


def _experiment_table(report: Report, dataset: ThesisDataset, experiment) -> list[str]:
    rows = _rows(report, dataset)
    entries = report.layouts[dataset.key][experiment.slug]
    lines = [
        f"| method | thesis {experiment.thesis_label} | ours ({experiment.parameter}) | "
        "robot [mm] | landmarks [mm] |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, value, label in entries:
        row = rows[label]
        ours = row.params[experiment.parameter]
        lines.append(
            f"| {TITLES[name]} | {value:g} | {ours:.4g} | {_mm(row.robot_error_mean)} ± "
            f"{_mm(row.robot_error_std)} | {_mm(row.landmark_error_mean)} ± "
            f"{_mm(row.landmark_error_std)} |"
        )
    return lines


def _best(report: Report, dataset: ThesisDataset, experiment) -> str:
    rows = _rows(report, dataset)
    findings = []
    for name in experiment.estimators:
        entries = [e for e in report.layouts[dataset.key][experiment.slug] if e[0] == name]
        robot = [rows[label].robot_error_mean for *_, label in entries]
        landmarks = [rows[label].landmark_error_mean for *_, label in entries]
        if not all(math.isfinite(v) for v in robot + landmarks):
            continue
        best_robot = entries[int(np.argmin(robot))][1]
        best_landmarks = entries[int(np.argmin(landmarks))][1]
        spread = (max(robot) - min(robot)) / max(min(robot), 1e-12)
        findings.append(
            f"{TITLES[name]}: best robot error at {best_robot:g}, best landmarks at "
            f"{best_landmarks:g}; robot error varies by {100 * spread:.0f}% over the range"
        )
    return "; ".join(findings) + "." if findings else "(no finite errors)"


def _markdown(report: Report, figures: Mapping[str, str], quick: bool) -> str:
    today = datetime.date.today().isoformat()
    first = report.comparisons[DATASETS[0].key]
    steps = {d.key: _rows(report, d)["ekf"].steps - 1 for d in DATASETS}  # less the reset pair
    lines = [
        "# de Bos (2011), chapter 5, reproduced with slam-env",
        "",
        f"Generated by `slam-env reproduce{' --quick' if quick else ''} --seeds {report.seeds}` "
        f"on {today} (slam-env {__version__}, Python {platform.python_version()}): "
        f"{report.wall_s:.0f} s wall clock. Each number is the mean over {report.seeds} seeds "
        "(one simulated recording per seed, shared by every configuration) of each run's mean "
        "robot position error over its steps, or of its mean landmark position error at the "
        "end; ± is the standard deviation over seeds. Errors are in mm here, to sit beside the "
        "thesis' tables.",
        "",
    ]
    if quick:
        lines += [
            f"**Quick smoke version**: {QUICK_STEPS} motion steps per run and two values per "
            "parameter; the numbers mean nothing beyond showing that the pipeline works.",
            "",
        ]
    lines += [
        "## How the thesis' parameters map to ours",
        "",
        "| thesis | ours | mapping |",
        "|---|---|---|",
        "| motion noise sigma_x^2 = sigma_y^2 (move-forward model, no controls) | "
        "`motion_noise` (odometry model, std per metre moved) | the thesis' tuned value "
        f"({SYNTHETIC.motion_noise_tuned:g} synthetic, {GUTMANN.motion_noise_tuned:g} Gutmann) "
        "= the scenario's tuned `motion_noise`; other values scale it by "
        "sqrt(value / tuned) |",
        "| range noise sigma_r^2, % of r | `range_noise` | the same number (a fraction of the "
        "range, read as the scenario's `noise_reading`: std by default) |",
        "| bearing noise sigma_phi^2 | `bearing_noise` [rad] | the same number |",
        "| # particles M | `n_particles` | the same |",
        "| N_min, % of M | `resample_threshold` | the same fraction |",
        "",
        "The parameter experiments start from the thesis' fixed set (5.1: motion noise "
        f"{SYNTHETIC.motion_noise_base:g} / {GUTMANN.motion_noise_base:g}, range 15% of r, "
        "bearing 0.18, M = 100, N_min = 75%) mapped as above and vary one parameter; all other "
        "parameters come from the scenario. The final tables use the scenario's tuned values "
        "(its `[estimators.*]` tables, standing for the thesis' 5.2 tables).",
        "",
        f"Our datasets: `thesis_synthetic` ({steps['synthetic']} motion steps per run) and "
        f"`gutmann` ({steps['gutmann']} motion steps): simulations of the thesis' synthetic "
        "dataset and of the Gutmann recording (the original log is not available), with ground "
        "truth at every step.",
        "",
        "## Final results (thesis 5.2)",
        "",
        "Two setups per method. *Ours (odometry)*: the scenario's tuned parameters with the "
        "odometry motion model, how slam-env is meant to be used. *Thesis' (move-forward)*: the "
        "thesis' own setup as far as it can be rebuilt: no controls, the move-forward model "
        "with a constant step d (the mean step of the robot's odometry, "
        + ", ".join(f"{1e3 * report.step_lengths[d.key]:.1f} mm on {d.title}" for d in DATASETS)
        + "), the thesis' selected values of its 5.2 tables taken literally with sigma_x^2 "
        "read as mm^2, and sigma_theta = "
        f"{THESIS_HEADING_NOISE:g} rad per step (the thesis gives none).",
        "",
    ]
    for dataset in DATASETS:
        lines += [f"### Position error on the {dataset.title} dataset [mm]", ""]
        lines += _final_table(report, dataset)
        lines.append("")
    lines += _differences(report)
    for dataset in DATASETS:
        for figure_number in dataset.figures:
            lines += [f"![Figure {figure_number}]({figures[figure_number]})", ""]
    lines += ["## Parameter experiments (thesis 5.1)", ""]
    for experiment in EXPERIMENTS:
        lines += [
            f"### Figure {experiment.figure}: {experiment.title} (`{experiment.parameter}`)",
            "",
            f"![Figure {experiment.figure}]({figures[experiment.figure]})",
            "",
            f"The thesis found: {experiment.thesis_finding}",
            "",
        ]
        for dataset in DATASETS:
            lines += [
                f"Ours, {dataset.title}: {_best(report, dataset, experiment)}",
                "",
            ]
            lines += _experiment_table(report, dataset, experiment)
            lines.append("")
    runs = sum(len(comparison.runs) for comparison in report.comparisons.values())
    lines += [
        "## Runtime",
        "",
        f"{report.wall_s:.0f} s wall clock for {runs} runs; mean estimator time per run on "
        f"{first.source}: "
        + ", ".join(
            f"{TITLES[row.estimator]} {row.runtime_s:.2f} s"
            for row in first.rows
            if row.estimator in TITLES
        )
        + ". `docs/experiments.md` says how to run it on a Dask cluster.",
        "",
    ]
    return "\n".join(lines)


def _ratios(report: Report, suffix: str) -> list[float]:
    """Our robot and landmark errors over the thesis', for every method and dataset."""
    ratios = []
    for dataset in DATASETS:
        rows = _rows(report, dataset)
        for name in SLAM_ESTIMATORS:
            thesis, row = dataset.table[name], rows[name + suffix]
            ratios += [
                1e3 * row.robot_error_mean / thesis[0],
                1e3 * row.landmark_error_mean / thesis[2],
            ]
    return [ratio for ratio in ratios if math.isfinite(ratio)]


def _span(ratios: list[float]) -> str:
    return f"{min(ratios):.2f} to {max(ratios):.2f}" if ratios else "(undefined)"


def _controls(report: Report) -> str:
    """What the thesis' move-forward setup changes, measured: the geometric mean over methods,
    datasets and the two errors of (thesis' setup / our setup)."""
    factors = []
    for dataset in DATASETS:
        rows = _rows(report, dataset)
        for name in SLAM_ESTIMATORS:
            for key in ("robot_error_mean", "landmark_error_mean"):
                ours = getattr(rows[name], key)
                theirs = getattr(rows[f"{name}[thesis]"], key)
                if ours > 0 and math.isfinite(ours) and math.isfinite(theirs):
                    factors.append(theirs / ours)
    if not factors:
        return "(no finite errors to compare)."
    factor = math.exp(float(np.mean(np.log(factors))))
    if factor > 1.0:
        return (
            f"without controls the errors are {factor:.1f} times larger (geometric mean over "
            "methods, datasets, robot and landmarks), which moves them towards the thesis' scale."
        )
    return (
        f"without controls the errors change by a factor {factor:.2f} (geometric mean), so on "
        "this data the missing controls do not explain the gap."
    )


def _differences(report: Report) -> list[str]:
    """Why our numbers differ from the thesis': the structural reasons, with the measured
    ratios."""
    order = {
        (d.key, suffix): sorted(
            SLAM_ESTIMATORS, key=lambda n, d=d, s=suffix: _rows(report, d)[n + s].robot_error_mean
        )
        for d in DATASETS
        for suffix in ("", "[thesis]")
    }

    def ranking(suffix: str) -> str:
        return "; ".join(
            f"{d.title} {' < '.join(TITLES[n] for n in order[d.key, suffix])}" for d in DATASETS
        )

    ours, theirs = _ratios(report, ""), _ratios(report, "[thesis]")
    return [
        "### Where and why our numbers differ",
        "",
        f"With our setup, our errors (robot and landmarks) are {_span(ours)} times the "
        f"thesis'; with the thesis' setup they are {_span(theirs)} times the thesis'. Ranking "
        f"by robot error, our setup: {ranking('')}; the thesis' setup: {ranking('[thesis]')}; "
        "the thesis: EKF-SLAM < FastSLAM 2.0 < FastSLAM 1.0 on both. The reasons:",
        "",
        "- **Controls.** The thesis ran without control data: its move-forward model advances a "
        "constant step along the heading and leaves every turn to the measurements, so the "
        "prediction is poor and its motion noise large. Ours uses the odometry the robot "
        "measured, the standard choice. The two setups above isolate this: " + _controls(report),
        "- **Data.** Our `gutmann` is a simulation of the recording (same field, route, step "
        "count and observation count; noise from the scenario), not the log itself, which is "
        "not available; its truth is known at every step, while the thesis could only score "
        "the marked points. Our synthetic loop follows the thesis' description, not its "
        "(unavailable) figure 4.4. The simulated sensor noise is the scenario's, not the "
        "AIBO's, so absolute errors depend on that choice.",
        "- **Spread.** Our standard deviations are over seeds that draw a new recording each "
        "time as well as new estimator randomness; the thesis varied only the estimators' "
        "randomness on one fixed dataset (hence EKF-SLAM's n.a.). Ours include the variation "
        "of the data and are not comparable one to one; for EKF-SLAM (deterministic given the "
        "data) they are all data.",
        "- **Implementation.** The thesis' motion and measurement models have sign errors and "
        "use arctan instead of atan2 (DESIGN.md, errata); ours are the corrected forms, checked "
        "against finite differences. Its FastSLAM details are not fully specified; ours follow "
        "Montemerlo et al. with N_eff-triggered stratified resampling and a validation gate "
        "against the mirror-twin misidentifications.",
        "- **Units and readings.** The thesis states no units; its tables are read as mm (the "
        "only reading consistent with a 3 m x 2 m field), its variances of range and bearing "
        'noise as standard deviations ("15% of r" and "0.1 to 0.3 radians" only make '
        "sense so), its motion noise as mm^2 in the thesis' setup.",
        "",
    ]


def _results_document(report: Report, quick: bool) -> dict[str, Any]:
    return {
        "quick": quick,
        "seeds": report.seeds,
        "wall_s": report.wall_s,
        "thesis": {
            d.key: {name: list(values) for name, values in d.table.items()} for d in DATASETS
        },
        "datasets": {key: comparison.to_dict() for key, comparison in report.comparisons.items()},
        "experiments": {
            key: {
                slug: [
                    {"estimator": name, "thesis_value": value, "label": label}
                    for name, value, label in entries
                ]
                for slug, entries in layout.items()
            }
            for key, layout in report.layouts.items()
        },
    }
