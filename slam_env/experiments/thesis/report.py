"""``slam-env reproduce``: the thesis' chapter 5 on our simulator, as a Markdown report with
figures, side by side with the thesis' own numbers (de Bos 2011, tables and figures 5.1-5.9).

Every configuration of one dataset (:func:`~slam_env.experiments.thesis.mapping.experiment_specs`)
runs in one Monte Carlo batch, so each seed's recording is shared by all of them. The report
says how the thesis' parameters map to ours, puts our final tables beside the thesis' and says
where and why the numbers differ.
"""

from __future__ import annotations

import datetime
import math
import platform
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

import estimators
from slam_env import files
from slam_env._about import __version__
from slam_env.experiments import optimum, plots
from slam_env.experiments.montecarlo import Comparison, monte_carlo, seed_count
from slam_env.experiments.runs import RunOptions
from slam_env.experiments.sources import ScenarioSource
from slam_env.experiments.thesis.chapter5 import (
    BASELINE,
    DATASETS,
    EXPERIMENTS,
    GUTMANN,
    SLAM_ESTIMATORS,
    SYNTHETIC,
    TITLES,
    ParameterExperiment,
    ThesisDataset,
)
from slam_env.experiments.thesis.figures import draw_figures, figure_file, figure_numbers
from slam_env.experiments.thesis.mapping import (
    THESIS_HEADING_NOISE,
    THESIS_SETUP,
    Layout,
    experiment_specs,
    mean_odometry_step,
)
from slam_env.experiments.thesis.results import Report, millimetres

DEFAULT_SEEDS = 5
"""Monte Carlo runs per configuration (seeds 0..4)."""
QUICK_SEEDS = 2
"""Monte Carlo runs per configuration of the quick smoke version."""
QUICK_STEPS = 100
"""Motion steps per run of the quick smoke version."""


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
        ExperimentError: before any run, if ``seeds`` is not an integer >= 1, or if
            matplotlib is missing.
    """
    seeds = seed_count((QUICK_SEEDS if quick else DEFAULT_SEEDS) if seeds is None else seeds)
    output = files.check_output_directory(output)
    for name in output_names():
        files.check_output_file(output / name)
    plots.require_matplotlib()
    start = time.perf_counter()
    comparisons: dict[str, Comparison] = {}
    optima: dict[str, optimum.Optimum] = {}
    layouts: dict[str, Layout] = {}
    step_lengths: dict[str, float] = {}
    options = RunOptions(max_steps=QUICK_STEPS if quick else None)
    for dataset in DATASETS:
        source = ScenarioSource.load(dataset.scenario, max_steps=options.max_steps)
        step_length = step_lengths[dataset.key] = mean_odometry_step(source.dataset(0))
        specs, layout = experiment_specs(dataset, source.estimator_defaults(), quick, step_length)
        comparison = comparisons[dataset.key] = monte_carlo(
            source,
            optimum.with_optima(specs, source),
            seeds,
            options=options,
            scheduler=scheduler,
            workers=workers,
            progress=progress,
            description=dataset.scenario,
        )
        optima[dataset.key] = optimum.against_optimum(comparison, final_labels())
        layouts[dataset.key] = layout
    wall_s = time.perf_counter() - start
    report = Report(output, wall_s, seeds, comparisons, layouts, step_lengths, optima, quick)
    figures = draw_figures(report)
    files.write_json(output / "results.json", report.to_dict())
    files.write_text(output / "report.md", markdown(report, figures))
    return report


def final_labels() -> list[str]:
    """The configurations of the final tables: ours and the thesis' setup of each method, and
    the baseline."""
    return [*SLAM_ESTIMATORS, BASELINE, *(name + THESIS_SETUP for name in SLAM_ESTIMATORS)]


def output_names() -> list[str]:
    """The files :func:`reproduce` writes into its output directory."""
    return ["report.md", "results.json", *(figure_file(number) for number in figure_numbers())]


# ------------------------------------------------------------------------------ the report


def markdown(report: Report, figures: Mapping[str, str]) -> str:
    """The text of report.md, with ``figures`` (file name by figure number) linked."""
    today = datetime.date.today().isoformat()
    first = report.comparisons[DATASETS[0].key]
    steps = {d.key: report.rows(d)["ekf"].steps - 1 for d in DATASETS}  # less the reset pair
    lines = [
        "# de Bos (2011), chapter 5, reproduced with slam-env",
        "",
        f"Generated by `slam-env reproduce{' --quick' if report.quick else ''} --seeds "
        f"{report.seeds}` on {today} (slam-env {__version__}, Python "
        f"{platform.python_version()}): {report.wall_s:.0f} s wall clock. Each number is the "
        f"mean over {report.seeds} seeds (one simulated recording per seed, shared by every "
        "configuration) of each run's mean robot position error over its steps, or of its mean "
        "landmark position error at the end; ± is the standard deviation over seeds. Errors are "
        "in mm here, to sit beside the thesis' tables.",
        "",
    ]
    if report.quick:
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
    lines += _optimum_section(report)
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


def _thesis_number(value: float | None) -> str:
    """A number of the thesis' tables as printed there, "n.a." where it has none."""
    return "n.a." if value is None else f"{value:g}"


def _final_table(report: Report, dataset: ThesisDataset) -> list[str]:
    """Ours (the scenario's tuned setup, and the thesis' own setup) beside the thesis' table."""
    rows = report.rows(dataset)
    lines = [
        "| method | setup | robot mean | robot std | robot mean (thesis) | robot std (thesis) "
        "| landmarks mean | landmarks std | landmarks mean (thesis) | landmarks std (thesis) "
        "| ours / thesis (robot, landmarks) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    entries = [(name, name, "ours (odometry)") for name in (*SLAM_ESTIMATORS, BASELINE)]
    entries += [(name, name + THESIS_SETUP, "thesis' (move-forward)") for name in SLAM_ESTIMATORS]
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
            f"| {TITLES[name]} | {setup} | {millimetres(row.robot_error_mean)} | "
            f"{millimetres(row.robot_error_std)} | {cells[0]} | {cells[1]} | "
            f"{millimetres(row.landmark_error_mean)} | {millimetres(row.landmark_error_std)} | "
            f"{cells[2]} | {cells[3]} | {ratio} |"
        )
    rows_by_label = {row.estimator: row for row in report.comparisons[dataset.key].rows}
    causal, smoothed = rows_by_label[optimum.CAUSAL], rows_by_label[optimum.SMOOTHED]
    lines += [
        f"| optimum, causal (iSAM2) | generating noise | {millimetres(causal.robot_error_mean)} | "
        f"{millimetres(causal.robot_error_std)} |  |  | "
        f"{millimetres(causal.landmark_error_mean)} | {millimetres(causal.landmark_error_std)} "
        "|  |  |  |",
        "| optimum, smoothed (batch MAP) | generating noise | "
        f"{millimetres(smoothed.smoothed['smoothed_robot_error_mean'])} | "
        f"{millimetres(smoothed.smoothed['smoothed_robot_error_std'])} |  |  | "
        f"{millimetres(smoothed.smoothed['smoothed_landmark_error_mean'])} | "
        f"{millimetres(smoothed.smoothed['smoothed_landmark_error_std'])} |  |  |  |",
    ]
    return lines


def _optimum_section(report: Report) -> list[str]:
    """Each final-table configuration's errors over the two optima, and what they mean."""
    lines = [
        "### Against the optimum",
        "",
        "The *optimum* rows above are the factor-graph estimators on the same recordings, "
        "given the noise that generated the data (the scenario's own sensor and odometry "
        "model): iSAM2's estimate at each step is the maximum a posteriori (MAP) estimate of "
        "the data up to that step (solved every "
        f"{estimators_parameter('isam2', 'update_every')} steps, composed with the odometry "
        "in between), the *causal optimum* a filter tries to reach; the batch smoother's is "
        "the MAP of the whole run given all the data, the *smoothed optimum*, below which no "
        "estimator of the same model can go. Below, each method's robot error (the mean over "
        "the run) and landmark error (at the end) divided, seed by seed, by the optimum's on "
        "the same recording: the mean of those ratios and, in brackets, the smallest and the "
        "largest. A ratio of 1.2 to the causal optimum means the method leaves 20% on the "
        "table that the same data and model allowed a causal estimator; the gap between the "
        "two optima is what smoothing adds; a ratio below 1 says the method's own noise "
        "settings suit the data better than the generating model does (a sign that the "
        "simulated data departs from the model, for instance through bumps and the motion "
        "compensation of detections).",
        "",
    ]
    for dataset in DATASETS:
        against = report.optima[dataset.key]
        lines += [
            f"**{dataset.title}** ({report.seeds} seeds):",
            "",
            "| method | setup | robot / causal optimum | landmarks / causal optimum "
            "| robot / smoothed optimum | landmarks / smoothed optimum |",
            "|---|---|---:|---:|---:|---:|",
        ]
        for row in against.rows:
            if row.smoothed or row.estimator in optimum.OPTIMA:
                continue
            name = row.estimator.removesuffix(THESIS_SETUP)
            setup = "thesis' (move-forward)" if row.estimator.endswith(THESIS_SETUP) else "ours"
            cells = [
                _ratio_cell(ratio)
                for ratio in (
                    row.causal["robot"],
                    row.causal["landmark"],
                    row.smoothed_optimum["robot"],
                    row.smoothed_optimum["landmark"],
                )
            ]
            lines.append(f"| {TITLES[name]} | {setup} | {' | '.join(cells)} |")
        lines.append("")
    return lines


def _ratio_cell(ratio: optimum.Ratio) -> str:
    if not math.isfinite(ratio.mean):
        return "n.a."
    return f"{ratio.mean:.2f} ({ratio.low:.2f}-{ratio.high:.2f})"


def estimators_parameter(name: str, parameter: str) -> object:
    """The default of an estimator's parameter, for the report's text."""
    return estimators.parameters(name)[parameter]


def _experiment_table(
    report: Report, dataset: ThesisDataset, experiment: ParameterExperiment
) -> list[str]:
    """Each point of ``experiment`` on ``dataset``: the thesis' value, ours, the errors [mm]."""
    rows = report.rows(dataset)
    lines = [
        f"| method | thesis {experiment.thesis_label} | ours ({experiment.parameter}) | "
        "robot [mm] | landmarks [mm] |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, value, label in report.layouts[dataset.key][experiment.slug]:
        row = rows[label]
        ours = row.params[experiment.parameter]
        lines.append(
            f"| {TITLES[name]} | {value:g} | {ours:.4g} | {millimetres(row.robot_error_mean)} ± "
            f"{millimetres(row.robot_error_std)} | {millimetres(row.landmark_error_mean)} ± "
            f"{millimetres(row.landmark_error_std)} |"
        )
    return lines


def _best(report: Report, dataset: ThesisDataset, experiment: ParameterExperiment) -> str:
    """Per method, where ``experiment`` on ``dataset`` gave its best errors and by how much the
    robot error varies over the values."""
    rows = report.rows(dataset)
    findings = []
    for name in experiment.estimators:
        points = report.points(dataset, experiment, name)
        robot = [rows[point.label].robot_error_mean for point in points]
        landmarks = [rows[point.label].landmark_error_mean for point in points]
        if not all(math.isfinite(v) for v in robot + landmarks):
            continue
        best_robot = points[int(np.argmin(robot))].thesis_value
        best_landmarks = points[int(np.argmin(landmarks))].thesis_value
        spread = (max(robot) - min(robot)) / max(min(robot), 1e-12)
        findings.append(
            f"{TITLES[name]}: best robot error at {best_robot:g}, best landmarks at "
            f"{best_landmarks:g}; robot error varies by {100 * spread:.0f}% over the range"
        )
    return "; ".join(findings) + "." if findings else "(no finite errors)"


def _ratios(report: Report, suffix: str) -> list[float]:
    """Our robot and landmark errors over the thesis', for every method and dataset, in the
    setup of the labels ending in ``suffix``."""
    ratios = []
    for dataset in DATASETS:
        rows = report.rows(dataset)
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
        rows = report.rows(dataset)
        for name in SLAM_ESTIMATORS:
            for key in ("robot_error_mean", "landmark_error_mean"):
                ours = getattr(rows[name], key)
                theirs = getattr(rows[name + THESIS_SETUP], key)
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
            SLAM_ESTIMATORS, key=lambda n, d=d, s=suffix: report.rows(d)[n + s].robot_error_mean
        )
        for d in DATASETS
        for suffix in ("", THESIS_SETUP)
    }

    def ranking(suffix: str) -> str:
        return "; ".join(
            f"{d.title} {' < '.join(TITLES[n] for n in order[d.key, suffix])}" for d in DATASETS
        )

    ours, theirs = _ratios(report, ""), _ratios(report, THESIS_SETUP)
    return [
        "### Where and why our numbers differ",
        "",
        f"With our setup, our errors (robot and landmarks) are {_span(ours)} times the "
        f"thesis'; with the thesis' setup they are {_span(theirs)} times the thesis'. Ranking "
        f"by robot error, our setup: {ranking('')}; the thesis' setup: "
        f"{ranking(THESIS_SETUP)}; the thesis: EKF-SLAM < FastSLAM 2.0 < FastSLAM 1.0 on both. "
        "The reasons:",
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
        "use arctan instead of atan2 (docs/errata.md); ours are the corrected forms, checked "
        "against finite differences. Its FastSLAM details are not fully specified; ours follow "
        "Montemerlo et al. with N_eff-triggered stratified resampling and a validation gate "
        "against the mirror-twin misidentifications.",
        "- **Units and readings.** The thesis states no units; its tables are read as mm (the "
        "only reading consistent with a 3 m x 2 m field), its variances of range and bearing "
        'noise as standard deviations ("15% of r" and "0.1 to 0.3 radians" only make '
        "sense so), its motion noise as mm^2 in the thesis' setup.",
        "",
    ]
