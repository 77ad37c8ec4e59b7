"""``slam-env active compare``: head controllers of the active SLAM task compared on a scenario
over seeds (``slam_env.active.compare``), optionally exported to Minari."""

from __future__ import annotations

import argparse
from typing import Any

import estimators
from slam_env import files
from slam_env.active import compare as active_compare
from slam_env.active import controllers
from slam_env.cli.arguments import (
    REPLACED,
    add_settings_argument,
    declare_paths,
    positive_int,
    seed,
)
from slam_env.errors import ExperimentError
from slam_env.experiments.executors import executor_for
from slam_env.experiments.runs import json_number

DEFAULT_CONTROLLERS = "sweep,random,greedy,lookahead"
DEFAULT_SEEDS = 8


def register(subparsers: argparse._SubParsersAction) -> None:
    active = subparsers.add_parser(
        "active",
        help="the active SLAM task (slam_env/AiboActive-v0): compare head controllers",
        description="The active SLAM task: where the AIBO looks, with an estimator inside.",
    )
    verbs = active.add_subparsers(dest="active_verb", required=True, metavar="VERB")
    compare = verbs.add_parser(
        "compare",
        help="compare head controllers over seeds against the sweep",
        description="Run each head controller for whole episodes of a scenario on seeds "
        "FIRST..FIRST+N-1 with one estimator inside and print per controller the mean robot "
        "position error, the final landmark error (mm, map frame, mean +- std over seeds), "
        "detections per camera-second, the pose NEES, and the paired ratio of its robot and "
        "landmark errors to the sweep's with the number of seeds it beat the sweep on.",
    )
    compare.add_argument(
        "--scenario", required=True, metavar="NAME_OR_PATH", help="the scenario to simulate"
    )
    compare.add_argument(
        "--controllers",
        default=DEFAULT_CONTROLLERS,
        metavar="SPEC;SPEC",
        help=f"controllers separated by ';' (or ',' when no spec has arguments): "
        f"{', '.join(controllers.FACTORIES)} with optional arguments, e.g. "
        f"'greedy(entropy, 20)', 'lookahead(horizon_s=0.8)', or ppo:MODEL.zip "
        f"(default {DEFAULT_CONTROLLERS})",
    )
    compare.add_argument("--estimator", default="ekf", metavar="NAME", help="default ekf")
    add_settings_argument(
        compare,
        "--param",
        dest="params",
        help="an estimator parameter over the matched noise (repeatable)",
    )
    compare.add_argument(
        "--seeds",
        type=positive_int,
        default=DEFAULT_SEEDS,
        metavar="N",
        help=f"episodes per controller (default {DEFAULT_SEEDS})",
    )
    compare.add_argument(
        "--first-seed", type=seed, default=0, metavar="S", help="the first seed (default 0)"
    )
    compare.add_argument(
        "--max-steps", type=positive_int, metavar="N", help="only the first N motion steps"
    )
    compare.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="local worker processes (default: one per CPU; 1 = this process)",
    )
    compare.add_argument(
        "--json", metavar="FILE", help=f"also write the table as JSON ({REPLACED})"
    )
    compare.add_argument(
        "--minari",
        metavar="NAMESPACE",
        help="also export every controller's episodes as the Minari dataset "
        "NAMESPACE/SCENARIO-CONTROLLER-v0 (needs slam-env[minari]; MINARI_DATASETS_PATH "
        "says where)",
    )
    compare.set_defaults(func=_compare)
    declare_paths(compare, outputs=("json",), inputs=("scenario",))


def split_specs(text: str) -> list[str]:
    """Controller specs from ``--controllers``: split on ';', or on ',' outside parentheses."""
    if ";" in text:
        return [part.strip() for part in text.split(";") if part.strip()]
    specs, depth, current = [], 0, ""
    for character in text:
        depth += {"(": 1, ")": -1}.get(character, 0)
        if character == "," and depth == 0:
            specs.append(current.strip())
            current = ""
        else:
            current += character
    specs.append(current.strip())
    return [spec for spec in specs if spec]


def _compare(args: argparse.Namespace) -> int:
    specs = split_specs(args.controllers)
    if args.estimator not in estimators.names():
        raise ExperimentError(
            f"--estimator: expected one of {estimators.names()}, got {args.estimator!r}"
        )
    if args.minari:
        # deferred: Minari (and jax behind it) is the optional minari extra, slow to import
        from slam_env.active import minari_export

        minari_export.require_minari()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    with executor_for(workers=args.workers) as (executor, _slots):
        comparison = active_compare.compare(
            args.scenario,
            specs,
            seeds,
            estimator=args.estimator,
            estimator_params=dict(args.params),
            max_steps=args.max_steps,
            record=bool(args.minari),
            executor=executor,
        )
    print(comparison.table())
    if args.json:
        files.write_json(args.json, _json_safe(comparison.as_dict()))
    if args.minari:
        for spec, recordings in comparison.recordings.items():
            dataset_id = minari_export.dataset_id(args.minari, comparison.scenario, spec)
            minari_export.export(recordings, dataset_id, algorithm_name=spec)
            print(f"wrote Minari dataset {dataset_id} ({len(recordings)} episodes)")
    return 0


def _json_safe(value: Any) -> Any:
    """``value`` with every NaN or infinity (a figure an episode did not have) as null."""
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(item) for item in value]
    return json_number(value)
