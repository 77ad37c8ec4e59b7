"""``slam-env run``, ``compare``, ``sweep`` and ``reproduce``: estimators on scenarios and
datasets, evaluated against ground truth, as the thesis' tables and figures."""

from __future__ import annotations

import argparse
import math
import sys

from slam_env import files
from slam_env.cli.arguments import (
    REPLACED,
    add_settings_argument,
    declare_paths,
    parse_value,
    positive_int,
    print_and_log,
    seed,
    written,
)
from slam_env.errors import ExperimentError
from slam_env.evaluation import ALIGNMENTS, MATCHINGS
from slam_env.experiments import montecarlo, optimum, plots
from slam_env.experiments.montecarlo import Comparison, Sweep
from slam_env.experiments.optimum import Optimum
from slam_env.experiments.runs import EstimatorSpec, RunOptions, RunResult
from slam_env.experiments.sources import DatasetSource, ScenarioSource
from slam_env.experiments.thesis import report
from slam_env.viz.flags import add_rerun_args, rerun_requested

DEFAULT_ESTIMATORS = "ekf,fastslam1,fastslam2,dead_reckoning"
DEFAULT_SEEDS = 4


def register(subparsers: argparse._SubParsersAction) -> None:
    run = subparsers.add_parser(
        "run",
        help="run one estimator on a scenario or dataset and print its errors",
        description="Run one estimator on one seed of a scenario, or on a dataset file, and "
        "print its errors against ground truth (metres, degrees) and its runtime.",
    )
    run.add_argument("--estimator", required=True, metavar="NAME", help="estimator name")
    _add_param_argument(run)
    _add_source_arguments(run)
    run.add_argument(
        "--seed", type=seed, default=0, help="seed of the simulation and the estimator (default 0)"
    )
    _add_evaluation_arguments(run)
    _add_json_argument(run, "the result row")
    add_rerun_args(run)
    run.set_defaults(func=_run)
    declare_paths(run, outputs=("json", "save"), inputs=("scenario", "dataset"))

    compare = subparsers.add_parser(
        "compare",
        help="compare estimators over seeds: the thesis' results table",
        description="Run each estimator on the same data for every seed and print the mean and "
        "standard deviation over seeds of each run's mean robot position error and final mean "
        "landmark position error (the thesis' tables 5.2, in metres), with runtimes.",
    )
    _add_source_arguments(compare)
    _add_estimators_argument(compare)
    _add_param_argument(compare)
    _add_seeds_argument(compare)
    _add_execution_arguments(compare)
    _add_evaluation_arguments(compare)
    compare.add_argument(
        "--optimum",
        action="store_true",
        help="also run isam2 and smoother (the factor-graph optima, with the data's generating "
        "noise) on the same recordings and print every estimator's errors as ratios to the "
        "causal optimum (isam2) and the smoothed optimum (smoother); needs slam-env[gtsam]",
    )
    _add_json_argument(compare, "the table")
    add_rerun_args(compare)
    compare.set_defaults(func=_compare)
    declare_paths(compare, outputs=("json", "save"), inputs=("scenario", "dataset"))

    sweep = subparsers.add_parser(
        "sweep",
        help="sweep one estimator parameter over values",
        description="Run each estimator that takes PARAM once per value over seeds and print "
        "robot and landmark errors against the value (the thesis' figures 5.1-5.5).",
    )
    _add_source_arguments(sweep)
    sweep.add_argument(
        "--param",
        required=True,
        metavar="NAME",
        dest="parameter",
        help="the estimator parameter to sweep",
    )
    sweep.add_argument(
        "--values",
        required=True,
        metavar="V1,V2,...",
        help="comma-separated values (int, float, true/false or text)",
    )
    _add_estimators_argument(sweep, default="ekf,fastslam1,fastslam2")
    add_settings_argument(
        sweep, "--set", dest="params", help="another parameter held fixed (repeatable)"
    )
    _add_seeds_argument(sweep)
    _add_execution_arguments(sweep)
    _add_evaluation_arguments(sweep)
    sweep.add_argument(
        "--plot", metavar="FILE.png", help=f"draw error versus value (matplotlib; {REPLACED})"
    )
    _add_json_argument(sweep, "the table")
    sweep.set_defaults(func=_sweep)
    declare_paths(sweep, outputs=("plot", "json"), inputs=("scenario", "dataset"))

    rep = subparsers.add_parser(
        "reproduce",
        help="reproduce the thesis' chapter 5 as a Markdown report with figures",
        description="The five parameter experiments (figures 5.1-5.5), both results tables "
        "(5.2) and the error-over-time figures (5.6-5.9) on gutmann and thesis_synthetic, "
        "written to DIR/report.md with PNG figures, side by side with the thesis' numbers.",
    )
    rep.add_argument(
        "--output",
        required=True,
        metavar="DIR",
        help="report directory (created if missing; the files of an earlier report are replaced)",
    )
    rep.add_argument(
        "--seeds",
        type=positive_int,
        default=None,
        metavar="N",
        help=f"Monte Carlo runs per point (default {report.DEFAULT_SEEDS}, "
        f"--quick {report.QUICK_SEEDS})",
    )
    rep.add_argument(
        "--quick",
        action="store_true",
        help=f"a small smoke version: {report.QUICK_STEPS} motion steps per run, "
        "two values per parameter",
    )
    _add_execution_arguments(rep)
    rep.set_defaults(func=_reproduce)
    declare_paths(rep, output_directories=("output",))


# ------------------------------------------------------------------------------ arguments


def _add_source_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--scenario", metavar="NAME_OR_PATH", help="simulate this scenario (one recording per seed)"
    )
    group.add_argument(
        "--dataset",
        metavar="FILE",
        help="a dataset file (slam-env generate / import): the same data for every seed",
    )
    parser.add_argument(
        "--max-steps", type=positive_int, metavar="N", help="use only the first N motion steps"
    )


def _add_json_argument(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--json", metavar="FILE", help=f"also write {what} as JSON ({REPLACED})")


def _add_param_argument(parser: argparse.ArgumentParser) -> None:
    add_settings_argument(
        parser,
        "--param",
        dest="params",
        help="an estimator parameter on top of the data's tuned defaults (repeatable; VALUE is a "
        "number, true/false, another TOML value, or else the text itself)",
    )


def _add_estimators_argument(
    parser: argparse.ArgumentParser, default: str = DEFAULT_ESTIMATORS
) -> None:
    parser.add_argument(
        "--estimators",
        default=default,
        metavar="A,B,...",
        help=f"comma-separated estimator names (default {default})",
    )


def _add_seeds_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seeds",
        type=positive_int,
        default=DEFAULT_SEEDS,
        metavar="N",
        help=f"Monte Carlo runs: seeds 0..N-1 (default {DEFAULT_SEEDS})",
    )


def _add_execution_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask scheduler (tcp://host:8786) instead of local "
        "processes (needs slam-env[dask])",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="local worker processes (default: one per CPU; 1 = this process)",
    )


def _add_evaluation_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--align",
        choices=ALIGNMENTS,
        default="none",
        help="how ground truth enters the estimator's map frame: 'none' = the "
        "initial true pose (default; 'trajectory' is used and reported where "
        "that pose is unknown), or an SE(2) fit on the trajectory or final map",
    )
    parser.add_argument(
        "--matching",
        choices=("auto", *MATCHINGS),
        default="auto",
        help="landmark matching: 'auto' = by distance for association=unknown or jcbb (the "
        "estimator's own labels), else by identity",
    )


def _names(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise ExperimentError(f"--estimators {text!r}: expected comma-separated names")
    return names


def _source(args: argparse.Namespace) -> ScenarioSource | DatasetSource:
    if args.dataset:
        return DatasetSource(args.dataset)
    return ScenarioSource.load(args.scenario, max_steps=args.max_steps)


def _options(args: argparse.Namespace) -> RunOptions:
    return RunOptions(alignment=args.align, matching=args.matching, max_steps=args.max_steps)


# ------------------------------------------------------------------------------ verbs


def _run(args: argparse.Namespace) -> int:
    spec = EstimatorSpec(args.estimator, dict(args.params))
    comparison = montecarlo.monte_carlo(
        _source(args),
        [spec],
        [args.seed],
        options=_options(args),
        workers=1,
        histories=rerun_requested(args),
    )
    result, row = comparison.runs[0], comparison.rows[0]
    _show(args, comparison, format_run(result))
    if args.json:
        files.write_json(
            args.json, {**row.to_dict(), "scenario": result.source, "seed": result.seed}
        )
    return 0


def _compare(args: argparse.Namespace) -> int:
    source = _source(args)
    specs = [EstimatorSpec(name, dict(args.params)) for name in _names(args.estimators)]
    if args.optimum:
        specs = optimum.with_optima(specs, source)
    comparison = montecarlo.monte_carlo(
        source,
        specs,
        args.seeds,
        options=_options(args),
        scheduler=args.scheduler,
        workers=args.workers,
        histories=rerun_requested(args),
    )
    text = format_comparison(comparison)
    against = optimum.against_optimum(comparison) if args.optimum else None
    if against is not None:
        text += "\n\n" + format_optimum(against, len(comparison.seeds))
    _show(args, comparison, text)
    if args.json:
        document = comparison.to_dict()
        if against is not None:
            document["optimum"] = against.to_dict()
        files.write_json(args.json, document)
    return 0


def _show(args: argparse.Namespace, comparison: Comparison, text: str) -> None:
    """Print ``text``; with a Rerun flag, also log the first seed's dataset and every
    estimator's run on it, evaluated as the printed numbers were."""
    print_and_log(
        args,
        text,
        lambda viewer, recording: viewer.log_comparison(comparison, recording=recording),
    )


def _sweep(args: argparse.Namespace) -> int:
    values = [parse_value(v) for v in args.values.split(",") if v.strip()]
    specs = [EstimatorSpec(name, dict(args.params)) for name in _names(args.estimators)]
    if args.plot:
        plots.require_matplotlib()
    result = montecarlo.sweep(
        _source(args),
        args.parameter,
        values,
        specs,
        args.seeds,
        options=_options(args),
        scheduler=args.scheduler,
        workers=args.workers,
    )
    for name in result.skipped:
        print(f"note: {name} has no parameter {args.parameter!r}; left out", file=sys.stderr)
    print(format_sweep(result))
    if args.plot:
        plots.plot_sweep(result, args.plot)
        print(written(args, "plot"))
    if args.json:
        files.write_json(args.json, result.to_dict())
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    result = report.reproduce(
        args.output,
        seeds=args.seeds,
        quick=args.quick,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    print(result.summary())
    return 0


# ------------------------------------------------------------------------------ printing


def _number(value: float, digits: int = 3) -> str:
    """``value`` with ``digits`` decimals, "-" where it is undefined (NaN, None)."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def motion_steps(pairs: int) -> int:
    """The motion steps of a run over ``pairs`` ``(observation, info)`` pairs: all but the
    reset pair, as ``--max-steps`` counts them."""
    return max(0, pairs - 1)


def format_run(result: RunResult) -> str:
    metrics = result.metrics
    per_step = 1e3 * result.runtime_s / max(1, result.steps)
    lines = [
        f"{result.estimator} on {result.source}, seed {result.seed}: "
        f"{motion_steps(result.steps)} motion steps; {metrics['evaluated_steps']} of "
        f"{result.steps} poses with a true pose"
        + (f" (truth aligned: {metrics['alignment']})" if metrics["alignment"] != "none" else ""),
        f"  robot position error  mean {_number(metrics['robot_error_mean'])} m   "
        f"rmse {_number(metrics['robot_error_rmse'])} m   "
        f"final {_number(metrics['robot_error_final'])} m",
        f"  heading error         "
        f"mean {_number(math.degrees(metrics['heading_error_mean']), 2)} deg   "
        f"rmse {_number(math.degrees(metrics['heading_error_rmse']), 2)} deg",
        f"  landmark error (end)  mean {_number(metrics['landmark_error_mean'])} m   "
        f"rmse {_number(metrics['landmark_error_rmse'])} m   ({metrics['landmarks_matched']} "
        f"matched, {metrics['landmarks_missing']} missing, {metrics['landmarks_spurious']} "
        "spurious)",
        f"  pose NEES             mean {_number(metrics['nees_mean'], 2)}   (3 for a consistent "
        f"filter; 95% band of the mean {_number(metrics['nees_lower'], 2)}..."
        f"{_number(metrics['nees_upper'], 2)} if steps were independent)",
        f"  NIS                   mean {_number(metrics['nis_mean'], 2)}   "
        "(2 for a consistent filter)",
        f"  runtime               {result.runtime_s:.3f} s ({per_step:.3f} ms per step)",
    ]
    if "smoothed_robot_error_mean" in metrics:
        lines[-1:-1] = [
            f"  smoothed (all data)   robot mean {_number(metrics['smoothed_robot_error_mean'])} m"
            f"   rmse {_number(metrics['smoothed_robot_error_rmse'])} m   landmarks mean "
            f"{_number(metrics['smoothed_landmark_error_mean'])} m   pose NEES mean "
            f"{_number(metrics['smoothed_nees_mean'], 2)}"
        ]
    return "\n".join(lines)


def format_comparison(comparison: Comparison) -> str:
    rows = comparison.rows
    steps = motion_steps(rows[0].steps) if rows else 0
    header = (
        f"{comparison.source}: {len(comparison.seeds)} seed(s), {steps} motion steps per run, "
        f"{comparison.wall_s:.1f} s wall"
    )
    width = max(12, *(len(row.estimator) for row in rows))
    lines = [
        header,
        f"{'':{width}}  {'robot error [m]':>17}  {'landmark error [m]':>18}  {'runtime':>9}",
        f"{'estimator':{width}}  {'mean':>8} {'std':>8}  {'mean':>9} {'std':>8}  {'[s/run]':>9}",
    ]
    for row in rows:
        lines.append(
            f"{row.estimator:{width}}  "
            f"{_number(row.robot_error_mean):>8} {_number(row.robot_error_std):>8}  "
            f"{_number(row.landmark_error_mean):>9} {_number(row.landmark_error_std):>8}  "
            f"{_number(row.runtime_s, 2):>9}"
        )
    smoothed = [row for row in rows if row.smoothed]
    if smoothed:
        lines.append("smoothed trajectories (every pose given all the data):")
        for row in smoothed:
            lines.append(
                f"{row.estimator:{width}}  "
                f"{_number(row.smoothed['smoothed_robot_error_mean']):>8} "
                f"{_number(row.smoothed['smoothed_robot_error_std']):>8}  "
                f"{_number(row.smoothed['smoothed_landmark_error_mean']):>9} "
                f"{_number(row.smoothed['smoothed_landmark_error_std']):>8}"
            )
    notes = sorted({row.alignment for row in rows if row.alignment != "none"})
    if notes:
        lines.append(f"(ground truth aligned to the estimates: {', '.join(notes)})")
    return "\n".join(lines)


def _ratio(ratio: optimum.Ratio) -> str:
    """``mean (min-max)`` of a ratio over seeds."""
    if not math.isfinite(ratio.mean):
        return f"{'-':>17}"
    return f"{ratio.mean:5.2f} ({ratio.low:4.2f}-{ratio.high:4.2f})"


def format_optimum(against: Optimum, seeds: int) -> str:
    """Every estimator's robot and landmark error over the causal optimum (isam2's per-step
    estimates) and the smoothed optimum (smoother's smoothed trajectory): the mean of the
    per-seed ratios and their range."""
    width = max(21, *(len(row.estimator) + 11 for row in against.rows))
    lines = [
        f"against the optimum, {seeds} seed(s): error / optimum's error on the same recording, "
        "mean (min-max) over seeds",
        f"  causal optimum (isam2): robot {_number(against.causal['robot'])} m, landmarks "
        f"{_number(against.causal['landmark'])} m; smoothed optimum (smoother): robot "
        f"{_number(against.smoothed['robot'])} m, landmarks "
        f"{_number(against.smoothed['landmark'])} m",
        f"{'':{width}}  {'to the causal optimum':^37}  {'to the smoothed optimum':^37}",
        f"{'estimator':{width}}  {'robot':^17}   {'landmarks':^17}  {'robot':^17}   "
        f"{'landmarks':^17}",
    ]
    for row in against.rows:
        label = row.estimator + (" (smoothed)" if row.smoothed else "")
        lines.append(
            f"{label:{width}}  {_ratio(row.causal['robot'])}   "
            f"{_ratio(row.causal['landmark'])}  {_ratio(row.smoothed_optimum['robot'])}   "
            f"{_ratio(row.smoothed_optimum['landmark'])}"
        )
    return "\n".join(lines)


def format_sweep(result: Sweep) -> str:
    rows = [row for name in result.estimators for _value, row in result.rows_of(name)]
    steps = motion_steps(rows[0].steps) if rows else 0
    lines = [
        f"{result.source}: {result.parameter} swept, {len(result.seeds)} seed(s), "
        f"{steps} motion steps per run, {result.wall_s:.1f} s wall",
        f"{'estimator':<16} {result.parameter:>14}  {'robot mean':>10} {'std':>7}  "
        f"{'landmark mean':>13} {'std':>7}  {'s/run':>7}",
    ]
    for name in result.estimators:
        for value, row in result.rows_of(name):
            lines.append(
                f"{name:<16} {value!s:>14}  {_number(row.robot_error_mean):>10} "
                f"{_number(row.robot_error_std):>7}  {_number(row.landmark_error_mean):>13} "
                f"{_number(row.landmark_error_std):>7}  {_number(row.runtime_s, 2):>7}"
            )
    return "\n".join(lines)
