"""``slam-env calibrate``: the estimators' noise parameters fitted from datasets with ground
truth, printed as a report and written as a parameters file (docs/calibration.md)."""

from __future__ import annotations

import argparse
import shlex
import sys

from scenarios.toml_text import format_document
from slam_env import calibration, dataset, files
from slam_env.calibration import simulator
from slam_env.cli.arguments import declare_paths, written
from slam_env.experiments import plots


def register(subparsers: argparse._SubParsersAction) -> None:
    calibrate = subparsers.add_parser(
        "calibrate",
        help="fit the estimators' noise parameters to datasets with ground truth",
        description="Fit the estimators' odometry and measurement noise to datasets with dense "
        "ground truth (simulated, or real logs such as MRCLAM), robustly, over windows of 1 to "
        "300 steps and 1 to 100 detections; report the odometry's scale per motion "
        "kind, its lag, the motion across gaps in the records, the range's dependence on the "
        "bearing, its bias per landmark and the outliers; write the estimator table that "
        "run, compare and the importers read (--params-file).",
    )
    calibrate.add_argument(
        "--dataset",
        required=True,
        nargs="+",
        metavar="FILE",
        help="dataset files (slam-env generate / import), pooled; one step length",
    )
    calibrate.add_argument(
        "--output", metavar="FILE.toml", help="write the [estimators.<name>] tables here"
    )
    calibrate.add_argument(
        "--scenario-tables",
        metavar="FILE.toml",
        help="also fit the simulator's camera and error models (field of view, range limits, "
        "frame rate, detection fall-off, clutter, outliers, range bias, odometry scale per "
        "motion kind, correlation time, gaps) and write them as scenario tables",
    )
    calibrate.add_argument("--json", metavar="FILE", help="also write every fit as JSON")
    calibrate.add_argument("--plot", metavar="FILE.png", help="draw the residuals (matplotlib)")
    calibrate.set_defaults(func=_calibrate)
    declare_paths(calibrate, outputs=("output", "scenario_tables", "json", "plot"))


def _calibrate(args: argparse.Namespace) -> int:
    if args.plot:
        plots.require_matplotlib()
    datasets = [dataset.load(path) for path in args.dataset]
    result = calibration.calibrate(datasets)
    print(calibration.format_report(result))
    command = "slam-env " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    if args.scenario_tables:
        fit = simulator.fit_simulator(datasets, result)
        print(simulator.format_fit(fit))
        tables: dict = {}
        for name, table in simulator.scenario_tables(fit, result).items():
            node = tables
            for part in name.split("."):
                node = node.setdefault(part, {})
            node.update(table)
        header = f"# The simulator's tables fitted by: {command}\n" if command else ""
        files.write_text(args.scenario_tables, header + format_document(tables))
        print(f"scenario tables: {written(args, 'scenario_tables')}")
    if args.output:
        files.write_text(args.output, calibration.format_tables(result, command))
        print(f"estimator table: {written(args, 'output')}")
    if args.json:
        files.write_json(
            args.json,
            {
                "calibration": calibration.as_plain(result),
                "noise": result.noise(),
                "estimators": result.estimator_tables(),
                "importer_model": result.importer_model(),
            },
        )
    if args.plot:
        plots.plot_calibration(result, args.plot)
        print(f"plot: {written(args, 'plot')}")
    return 0
