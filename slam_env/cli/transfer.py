"""``slam-env transfer``: does the calibrated simulation predict the estimators' errors on real
logs? Each log against simulations of it driven by its own commands (docs/transfer.md)."""

from __future__ import annotations

import argparse

import scenarios
from slam_env import files
from slam_env.cli.arguments import REPLACED, declare_paths, positive_int, written
from slam_env.experiments import transfer as experiment

DEFAULT_SEEDS = 3


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "transfer",
        help="real logs against calibrated simulations of them (sim-to-real)",
        description="For each real log (an imported dataset with ground truth and recorded "
        "commands): every estimator on the log and on N simulations of it (the scenario in "
        "the log's arena with its landmarks, driven by its commands), with the scenario's "
        "estimator tables for both; prints real against simulated trajectory-aligned robot "
        "error, landmark error, median pose NEES and mean NIS with their ratios, and where the "
        "simulations rank the estimators as the real logs do. --without switches error models "
        "off (one at a time with --ablation) to show what each contributes.",
    )
    parser.add_argument(
        "--dataset", required=True, nargs="+", metavar="FILE", help="the real logs (.npz)"
    )
    parser.add_argument(
        "--scenario", default="mrclam", metavar="NAME_OR_PATH", help="default mrclam"
    )
    parser.add_argument(
        "--seeds",
        type=positive_int,
        default=DEFAULT_SEEDS,
        metavar="N",
        help=f"simulations per log: seeds 0..N-1 (default {DEFAULT_SEEDS})",
    )
    parser.add_argument(
        "--estimators",
        default=",".join(experiment.DEFAULT_ESTIMATORS),
        metavar="A,B,...",
        help=f"comma-separated estimator names (default {','.join(experiment.DEFAULT_ESTIMATORS)})",
    )
    parser.add_argument(
        "--max-steps", type=positive_int, metavar="N", help="only the first N steps of each log"
    )
    parser.add_argument(
        "--without",
        action="append",
        default=[],
        choices=tuple(experiment.ERROR_MODELS),
        metavar="MODEL",
        help=f"switch this error model off (repeatable): {', '.join(experiment.ERROR_MODELS)}",
    )
    parser.add_argument(
        "--ablation",
        action="store_true",
        help="also rerun the simulations with each error model off in turn and print the "
        "change of the simulated robot error and median NEES",
    )
    parser.add_argument(
        "--json", metavar="FILE", help=f"also write the results as JSON ({REPLACED})"
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on this Dask scheduler (tcp://host:8786) instead of local processes",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="local worker processes (default: one per CPU; 1 = this process)",
    )
    parser.set_defaults(func=_transfer)
    declare_paths(parser, outputs=("json",), inputs=("scenario",))


def _transfer(args: argparse.Namespace) -> int:
    scenario = scenarios.load(args.scenario)
    for model in args.without:
        scenario = experiment.without_model(scenario, model)
    names = [name.strip() for name in args.estimators.split(",") if name.strip()]
    run = dict(
        seeds=args.seeds,
        estimators=names,
        max_steps=args.max_steps,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    result = experiment.transfer(args.dataset, scenario, **run)
    print(experiment.format_transfer(result))
    record = {"transfer": result.to_dict()}
    if args.ablation:
        ablations = {}
        for model in experiment.ERROR_MODELS:
            if experiment.has_model(scenario, model):
                reduced = experiment.without_model(scenario, model)
                ablations[model] = experiment.transfer(args.dataset, reduced, **run)
        print(experiment.format_ablation(result, ablations))
        record["ablation"] = {model: value.to_dict() for model, value in ablations.items()}
    if args.json:
        files.write_json(args.json, record)
        print(f"json: {written(args, 'json')}")
    return 0
